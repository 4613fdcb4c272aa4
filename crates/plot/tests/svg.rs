//! The SVG as a person (and a browser) reads it: well-formed XML holding the title, axis
//! labels and legend entries, the same bytes for the same request, and curves drawn where
//! the BRDF's closed form puts them.

mod common;

use common::{hex, polylines, svg, texts};
use std::f64::consts::PI;

fn has(texts: &[String], wanted: &str) -> bool {
    texts.iter().any(|t| t.contains(wanted))
}

fn assert_texts(svg: &str, wanted: &[&str]) {
    let doc = roxmltree::Document::parse(svg).expect("the SVG is well-formed XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let texts = texts(&doc);
    for w in wanted {
        assert!(has(&texts, w), "no text containing {w:?} in {texts:?}");
    }
}

const LOBE: &str = r#"{"view": "lobe", "model": "cook_torrance", "params": {"roughness": 0.2},
    "theta_i": [0.0, 0.7853981633974483, 1.3089969389957472], "scale": "log"}"#;

#[test]
fn polar_lobe_has_title_axes_and_legend() {
    assert_texts(
        &svg(LOBE),
        &[
            "cook_torrance: lobes in the plane of incidence",
            "roughness = 0.2",
            "distribution = beckmann",
            "radius: f in 1/sr (luminance)",
            "θo from the normal",
            "θi = 0°",
            "θi = 45°",
            "θi = 75°",
            "0°",
            "−60°",
            // Log rings are decades; the centre is the low end, 1e-4 of the top.
            "0.01",
            "0.1",
            "100",
        ],
    );
}

#[test]
fn cartesian_lobe_has_axis_descriptions() {
    let req = r#"{"model": "ward", "theta_i": [0.5], "axes": "cartesian"}"#;
    assert_texts(
        &svg(req),
        &[
            "ward: lobes in the plane of incidence",
            "alpha_x = 0.15",
            "θo (°), > 0 on the mirror side",
            "f in 1/sr (luminance)",
            "θi = 28.6°",
        ],
    );
}

#[test]
fn overlaid_layers_each_have_a_legend_entry() {
    let req = r#"{"layers": [{"model": "lambert"},
                             {"model": "cook_torrance", "params": {"roughness": 0.3}},
                             {"model": "ward", "label": "my ward"}],
                  "theta_i": [0.5]}"#;
    assert_texts(
        &svg(req),
        &[
            "Lobes in the plane of incidence",
            "lambert, cook_torrance, ward",
            "cook_torrance (roughness = 0.3)",
            "my ward",
        ],
    );
}

const SLICE: &str = r#"{"view": "slice", "model": "blinn_phong", "directions": {"rusinkiewicz":
    {"theta_h": {"start": 0, "stop": 1.5, "count": 40}, "theta_d": {"start": 0, "stop": 1.5,
     "count": 30}, "phi_d": {"values": [1.5707963267948966, 0.1]}}}, "axes": ["theta_d", "theta_h"]}"#;

#[test]
fn slice_has_axes_colour_bar_and_an_embedded_png() {
    let s = svg(SLICE);
    assert_texts(
        &s,
        &[
            "blinn_phong: rusinkiewicz slice at φd = 90°",
            "exponent = 32",
            "θd (°)",
            "θh (°)",
            "f in 1/sr (luminance)",
        ],
    );
    let doc = roxmltree::Document::parse(&s).expect("XML");
    let images: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("image"))
        .collect();
    assert_eq!(images.len(), 2, "the heat map and its colour bar");
    for image in images {
        let href = image.attribute("href").expect("href");
        let data = href
            .strip_prefix("data:image/png;base64,")
            .expect("an inline PNG");
        use base64::Engine;
        let png = base64::engine::general_purpose::STANDARD
            .decode(data)
            .expect("base64");
        let reader = png::Decoder::new(std::io::Cursor::new(png.as_slice()))
            .read_info()
            .expect("PNG");
        let info = reader.info();
        assert_eq!(
            (info.width.to_string(), info.height.to_string()),
            (
                image.attribute("width").unwrap().to_string(),
                image.attribute("height").unwrap().to_string()
            )
        );
    }
}

const LUT: &str = r#"{"view": "lut", "lut": {"kind": "dfg", "model": "cook_torrance",
    "size": [16], "roughness": {"mapping": "perceptual"}, "diffuse": true}}"#;

#[test]
fn lut_has_channels_and_labelled_axes() {
    assert_texts(
        &svg(LUT),
        &[
            "DFG table of cook_torrance (specular, F = 1)",
            "scale A",
            "bias B",
            "diffuse albedo E_d",
            "μ = cos θo",
            "roughness coordinate r (roughness = r²)",
            "value (unitless)",
        ],
    );
}

#[test]
fn albedo_average_lut_is_a_curve() {
    let req = r#"{"view": "lut", "lut": {"kind": "albedo_average", "model": "cook_torrance",
                  "size": [12]}}"#;
    assert_texts(
        &svg(req),
        &[
            "average albedo E_avg(r) of cook_torrance",
            "E_avg = 2 ∫ E(μ) μ dμ (unitless)",
            "E_avg of cook_torrance",
        ],
    );
}

#[test]
fn the_same_request_gives_the_same_bytes() {
    for req in [LOBE, SLICE, LUT] {
        assert_eq!(svg(req), svg(req), "{req}");
    }
}

/// The pixel centre and radius of the polar frame: its outer ring (the only many-point
/// polyline in the frame colour) runs from θo = −90° to 90°, so its end points lie on the
/// baseline at ± the radius.
fn frame(doc: &roxmltree::Document<'_>) -> ((f64, f64), f64) {
    let rings: Vec<_> = polylines(doc, &hex(plot::FRAME), "1")
        .into_iter()
        .filter(|p| p.len() > 100)
        .collect();
    assert_eq!(rings.len(), 1, "one outer ring");
    let ring = &rings[0];
    let (a, b) = (ring[0], ring[ring.len() - 1]);
    assert!((a.1 - b.1).abs() <= 1.0, "ring ends on the baseline");
    (((a.0 + b.0) / 2.0, (a.1 + b.1) / 2.0), (b.0 - a.0) / 2.0)
}

/// The one lobe curve of the first palette colour (the legend swatch has two points).
fn curve(doc: &roxmltree::Document<'_>) -> Vec<(f64, f64)> {
    let mut curves: Vec<_> = polylines(doc, &hex(plot::PALETTE[0]), "2")
        .into_iter()
        .filter(|p| p.len() > 2)
        .collect();
    assert_eq!(curves.len(), 1, "one curve");
    curves.remove(0)
}

/// θo of sample k of n: centres of equal steps across (−90°, 90°) (`lobe::sample_angle`).
fn theta_o(k: usize, n: usize) -> f64 {
    ((k as f64 + 0.5) / n as f64 * 180.0 - 90.0).to_radians()
}

#[test]
fn lambert_lobe_on_a_linear_polar_plot_is_a_circle_of_radius_albedo_over_pi() {
    let s = svg(
        r#"{"model": "lambert", "params": {"albedo": 0.5}, "theta_i": [0.7853981633974483],
                    "range": [0, 0.2], "size": [900, 700]}"#,
    );
    let doc = roxmltree::Document::parse(&s).expect("XML");
    let ((cx, cy), frame_px) = frame(&doc);
    assert!(
        frame_px > 200.0,
        "a frame large enough to measure: {frame_px}"
    );
    // Closed form: f = albedo/π for every pair above the horizon; the frame is range[1].
    let expected = frame_px * (0.5 / PI) / 0.2;
    let pts = curve(&doc);
    assert_eq!(pts.len(), 360);
    for (k, (x, y)) in pts.iter().enumerate() {
        let r = ((x - cx).powi(2) + (y - cy).powi(2)).sqrt();
        // Pixel coordinates are integers: the point and the centre are each within half a
        // pixel per axis.
        assert!(
            (r - expected).abs() <= 1.5,
            "point {k}: radius {r} px, expected {expected} px"
        );
    }
}

#[test]
fn phong_lobe_points_follow_the_closed_form() {
    // docs/models/phong.md: f = kd/π + ks (n + 2)/(2π) max(0, R(wi)·wo)^n; in the plane of incidence
    // R(wi)·wo = cos(θo − θi) with θo signed positive on the mirror side.
    let (kd, ks, n, theta_i) = (0.2, 0.5, 8.0, 0.6);
    let s = svg(&format!(
        r#"{{"model": "phong", "params": {{"kd": {kd}, "ks": {ks}, "exponent": {n}}},
            "theta_i": [{theta_i}], "range": [0, 1], "size": [900, 700]}}"#
    ));
    let doc = roxmltree::Document::parse(&s).expect("XML");
    let ((cx, cy), frame_px) = frame(&doc);
    let pts = curve(&doc);
    let count = pts.len();
    assert_eq!(count, 360);
    let mut peak: f64 = 0.0;
    for (k, (x, y)) in pts.iter().enumerate() {
        let to = theta_o(k, count);
        let c: f64 = (to - theta_i).cos();
        let f = kd / PI + ks * (n + 2.0) / (2.0 * PI) * c.max(0.0).powf(n);
        let r = frame_px * f;
        let (ex, ey) = (cx + r * to.sin(), cy - r * to.cos());
        assert!(
            (x - ex).abs() <= 1.5 && (y - ey).abs() <= 1.5,
            "point {k} (θo = {to}): ({x}, {y}) px, expected ({ex}, {ey})"
        );
        peak = peak.max(((x - cx).powi(2) + (y - cy).powi(2)).sqrt());
    }
    // The peak (at the mirror direction) is the lobe's largest value, well inside the frame.
    let f_peak = kd / PI + ks * (n + 2.0) / (2.0 * PI);
    assert!((peak - frame_px * f_peak).abs() <= 2.0, "peak {peak} px");
}

#[test]
fn lambert_lobe_on_a_log_polar_plot_sits_at_its_decade() {
    // Radius = log10(f/lo)/log10(hi/lo) of the frame, f = albedo/π (closed form).
    let s = svg(
        r#"{"model": "lambert", "params": {"albedo": 0.5}, "theta_i": [0.3],
                    "scale": "log", "range": [0.001, 1], "size": [900, 700]}"#,
    );
    let doc = roxmltree::Document::parse(&s).expect("XML");
    let ((cx, cy), frame_px) = frame(&doc);
    let expected = frame_px * (0.5 / PI / 0.001).log10() / 3.0;
    for (k, (x, y)) in curve(&doc).iter().enumerate() {
        let r = ((x - cx).powi(2) + (y - cy).powi(2)).sqrt();
        assert!(
            (r - expected).abs() <= 1.5,
            "point {k}: {r} px, expected {expected}"
        );
    }
}
