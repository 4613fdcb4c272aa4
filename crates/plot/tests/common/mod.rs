//! Helpers shared by the picture tests.
#![allow(dead_code)] // each test file uses its own subset

use std::sync::atomic::AtomicBool;

pub fn job(json: &str) -> plot::PlotJob {
    let request: plot::PlotRequest = serde_json::from_str(json).expect("request parses");
    match request.validate() {
        Ok(job) => job,
        Err(errors) => panic!("request refused: {errors:?}"),
    }
}

pub fn render(json: &str, format: plot::ImageFormat) -> Vec<u8> {
    job(json)
        .render(format, &AtomicBool::new(false))
        .expect("renders")
}

pub fn svg(json: &str) -> String {
    String::from_utf8(render(json, plot::ImageFormat::Svg)).expect("SVG is UTF-8")
}

/// The text content of every `<text>` element, trimmed.
pub fn texts(doc: &roxmltree::Document<'_>) -> Vec<String> {
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| {
            n.descendants()
                .filter(|d| d.is_text())
                .filter_map(|d| d.text())
                .collect::<String>()
                .trim()
                .to_string()
        })
        .collect()
}

/// `#RRGGBB` of a palette colour, as the SVG backend writes it (compared case-insensitively).
pub fn hex(c: plotters::style::RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

/// The points of every `<polyline>` drawn in `colour` with stroke width `width`.
pub fn polylines(doc: &roxmltree::Document<'_>, colour: &str, width: &str) -> Vec<Vec<(f64, f64)>> {
    doc.descendants()
        .filter(|n| n.has_tag_name("polyline"))
        .filter(|n| {
            n.attribute("stroke")
                .is_some_and(|s| s.eq_ignore_ascii_case(colour))
                && n.attribute("stroke-width") == Some(width)
        })
        .map(|n| {
            n.attribute("points")
                .unwrap_or("")
                .split_whitespace()
                .map(|p| {
                    let (x, y) = p.split_once(',').expect("x,y");
                    (x.parse().expect("x"), y.parse().expect("y"))
                })
                .collect()
        })
        .collect()
}
