//! Shared pieces of every picture: panel grids, caption lines, fonts and colours.

use crate::render::draw_error;
use crate::text::FONT_FAMILY;
use crate::PlotError;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Ten distinct line colours (the Tableau 10 palette); layer or angle k uses `PALETTE[k % 10]`.
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Grid lines and rings.
pub const GRID: RGBColor = RGBColor(200, 200, 200);
/// The frame of a polar plot (its outer ring and baseline).
pub const FRAME: RGBColor = RGBColor(90, 90, 90);

pub const TITLE_SIZE: f64 = 20.0;
pub const SUBTITLE_SIZE: f64 = 15.0;
pub const LABEL_SIZE: f64 = 15.0;
pub const TICK_SIZE: f64 = 13.0;

pub fn font(size: f64) -> TextStyle<'static> {
    (FONT_FAMILY, size).into_font().color(&BLACK)
}

/// Columns and rows for `n` panels: at most five columns.
pub fn grid(n: usize) -> (usize, usize) {
    let n = n.max(1);
    let cols = match n {
        1..=3 => n,
        4 => 2,
        5..=6 => 3,
        _ => 5,
    };
    (cols, n.div_ceil(cols))
}

/// A caption line: text and font size.
pub type Line = (String, f64);

/// Draws `lines` centred at the top of `area` and returns the area below them. Captions take
/// at most 40 % of the area's height: lines that do not fit are left out and the last line
/// drawn ends in "…", so a small picture keeps room for its plot.
pub fn captioned<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lines: &[Line],
) -> Result<DrawingArea<DB, Shift>, PlotError> {
    let (w, h) = area.dim_in_pixel();
    let step = |size: f64| (size * 1.05).ceil() as i32 + 2;
    let budget = (h as f64 * 0.4) as i32;
    let mut fit = 0;
    let mut used = 6;
    for (_, size) in lines {
        if used + step(*size) > budget && fit > 0 {
            break;
        }
        used += step(*size);
        fit += 1;
    }
    let mut y = 6i32;
    for (k, (text, size)) in lines.iter().take(fit).enumerate() {
        let style = font(*size).pos(Pos::new(HPos::Center, VPos::Top));
        if text.is_empty() {
            // Padding, so that panels side by side start their plots at the same height.
            y += step(*size);
            continue;
        }
        let shown = if k + 1 == fit && fit < lines.len() {
            format!("{text} …")
        } else {
            text.clone()
        };
        area.draw_text(&shown, &style, (w as i32 / 2, y))
            .map_err(draw_error)?;
        y += step(*size);
    }
    let (_, below) = area.split_vertically(y + 4);
    Ok(below)
}

/// About how many characters of `size` fit in `width` pixels (DejaVu Sans averages a little
/// over half an em per character).
pub fn chars_in(width: u32, size: f64) -> usize {
    ((width as f64) / (size * 0.5)).max(10.0) as usize
}

/// Pads every caption to the most lines any of them has (empty lines are not drawn), so
/// panels in a row keep their plots level.
pub fn pad_captions(captions: &mut [Vec<Line>]) {
    let most = captions.iter().map(Vec::len).max().unwrap_or(0);
    for c in captions.iter_mut() {
        let size = c.last().map_or(SUBTITLE_SIZE, |l| l.1);
        c.resize(most, (String::new(), size));
    }
}
