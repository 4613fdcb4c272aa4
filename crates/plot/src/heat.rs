//! Heat maps: a table over two axes drawn as an image in a chart with labelled axes, and the
//! colour bar that reads it (viridis; linear or logarithmic).

use crate::layout::{self, font, FRAME};
use crate::lobe::ValueAxis;
use crate::render::{draw_error, Raster};
use crate::request::Scale;
use crate::PlotError;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Colour of cells without a finite value.
const MISSING: RGBColor = RGBColor(215, 215, 215);

/// Values over a grid of cells: `values[iy * x.len() + ix]`, at cell centres `x`, `y`.
pub struct HeatData {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub values: Vec<f64>,
}

/// One axis of cells: centres in ascending order (with their original indices) and the edges
/// between them (midpoints; the outer cells as wide as their neighbour's half-gap).
struct Cells {
    order: Vec<usize>,
    edges: Vec<f64>,
}

impl Cells {
    fn new(centres: &[f64]) -> Cells {
        let mut order: Vec<usize> = (0..centres.len()).collect();
        order.sort_by(|a, b| centres[*a].total_cmp(&centres[*b]));
        let c: Vec<f64> = order.iter().map(|&i| centres[i]).collect();
        let n = c.len();
        let mut edges = Vec::with_capacity(n + 1);
        if n == 1 {
            edges.extend([c[0] - 0.5, c[0] + 0.5]);
        } else {
            edges.push(c[0] - (c[1] - c[0]) / 2.0);
            for k in 1..n {
                edges.push((c[k - 1] + c[k]) / 2.0);
            }
            edges.push(c[n - 1] + (c[n - 1] - c[n - 2]) / 2.0);
        }
        Cells { order, edges }
    }

    fn range(&self) -> (f64, f64) {
        (self.edges[0], self.edges[self.edges.len() - 1])
    }

    /// The original index of the cell holding `v`.
    fn at(&self, v: f64) -> usize {
        let k = self.edges.partition_point(|e| *e <= v);
        self.order[k.clamp(1, self.order.len()) - 1]
    }
}

/// The colour of a value on `axis` (viridis from lo to hi).
pub fn colour(axis: &ValueAxis, v: f64) -> RGBColor {
    if !v.is_finite() {
        return MISSING;
    }
    let (lo, hi) = (axis.map(axis.lo), axis.map(axis.hi));
    let t = ((axis.map(v) - lo) / (hi - lo)).clamp(0.0, 1.0);
    ViridisRGB.get_color(t as f32)
}

/// The pixel size of a plotting area; an empty one means the picture is too small for its
/// axes (validation keeps panels large enough, so this is a defect, reported as such).
fn pixel_size(
    px: &std::ops::Range<i32>,
    py: &std::ops::Range<i32>,
) -> Result<(u32, u32), PlotError> {
    let (w, h) = (px.end - px.start, py.end - py.start);
    if w <= 0 || h <= 0 {
        return Err(PlotError::Draw(format!(
            "no room for a heat map ({w} × {h} px)"
        )));
    }
    Ok((w as u32, h as u32))
}

/// Axis text of a heat map.
pub struct HeatAxes<'a> {
    pub x_desc: &'a str,
    pub y_desc: &'a str,
}

/// Draws `data` in `area`: the raster first, then the axes on top.
pub fn heat_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    data: &HeatData,
    axis: &ValueAxis,
    text: &HeatAxes<'_>,
    raster: &mut Raster,
) -> Result<(), PlotError> {
    let (xc, yc) = (Cells::new(&data.x), Cells::new(&data.y));
    let ((x0, x1), (y0, y1)) = (xc.range(), yc.range());
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .margin_right(16)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(draw_error)?;
    let (px, py) = chart.plotting_area().get_pixel_range();
    let (w, h) = pixel_size(&px, &py)?;
    let mut rgb = vec![0u8; 3 * w as usize * h as usize];
    let nx = data.x.len();
    let columns: Vec<usize> = (0..w)
        .map(|c| xc.at(x0 + (c as f64 + 0.5) / w as f64 * (x1 - x0)))
        .collect();
    for r in 0..h {
        let iy = yc.at(y1 - (r as f64 + 0.5) / h as f64 * (y1 - y0));
        for (c, &ix) in columns.iter().enumerate() {
            let RGBColor(red, green, blue) = colour(axis, data.values[iy * nx + ix]);
            let k = 3 * (r as usize * w as usize + c);
            rgb[k..k + 3].copy_from_slice(&[red, green, blue]);
        }
    }
    raster.put(area, (px.start, py.start), (w, h), rgb)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(6)
        .y_labels(6)
        .x_label_formatter(&|v| crate::text::number(*v, 3))
        .y_label_formatter(&|v| crate::text::number(*v, 3))
        .x_desc(text.x_desc)
        .y_desc(text.y_desc)
        .axis_style(FRAME)
        .label_style(font(layout::TICK_SIZE))
        .axis_desc_style(font(layout::LABEL_SIZE))
        .draw()
        .map_err(draw_error)
}

/// A vertical colour bar for `axis`, its ticks on the right, described by `desc`.
pub fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    axis: &ValueAxis,
    desc: &str,
    raster: &mut Raster,
) -> Result<(), PlotError> {
    let (lo, hi) = (axis.map(axis.lo), axis.map(axis.hi));
    let log = axis.scale == Scale::Log;
    let mut chart = ChartBuilder::on(area)
        .margin_top(10)
        .margin_bottom(58)
        .margin_right(4)
        .right_y_label_area_size(64)
        .build_cartesian_2d(0.0f64..1.0f64, lo..hi)
        .map_err(draw_error)?;
    let (px, py) = chart.plotting_area().get_pixel_range();
    let (w, h) = pixel_size(&px, &py)?;
    let mut rgb = Vec::with_capacity(3 * w as usize * h as usize);
    for r in 0..h {
        let t = hi - (r as f64 + 0.5) / h as f64 * (hi - lo);
        let v = if log { axis.lo * 10f64.powf(t) } else { t };
        let RGBColor(red, green, blue) = colour(axis, v);
        for _ in 0..w {
            rgb.extend_from_slice(&[red, green, blue]);
        }
    }
    raster.put(area, (px.start, py.start), (w, h), rgb)?;
    let labels = if log {
        ((hi - lo).round() as usize + 1).max(2)
    } else {
        6
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(labels)
        .y_label_formatter(&|t| {
            let v = if log { axis.lo * 10f64.powf(*t) } else { *t };
            ValueAxis::label(v)
        })
        .y_desc(desc)
        .axis_style(FRAME)
        .label_style(font(layout::TICK_SIZE))
        .axis_desc_style(font(layout::LABEL_SIZE))
        .draw()
        .map_err(draw_error)
}
