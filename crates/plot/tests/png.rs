//! PNG output: decodes, has the requested size, shows the drawing (not a blank page), and
//! is the same bytes for the same request.

mod common;

use common::render;
use plot::ImageFormat;
use plotters::prelude::ColorMap;

/// RGB pixels and size of a PNG.
fn decode(bytes: &[u8]) -> (u32, u32, Vec<[u8; 3]>) {
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size().expect("a sane size")];
    let info = reader.next_frame(&mut buf).expect("one frame");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    let px = buf[..info.buffer_size()]
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    (info.width, info.height, px)
}

fn ink_share(px: &[[u8; 3]]) -> f64 {
    px.iter().filter(|p| **p != [255, 255, 255]).count() as f64 / px.len() as f64
}

#[test]
fn lobe_png_has_the_requested_size_and_its_curves() {
    let req = r#"{"model": "blinn_phong", "theta_i": [0.3, 1.0], "size": [640, 480]}"#;
    let bytes = render(req, ImageFormat::Png);
    let (w, h, px) = decode(&bytes);
    assert_eq!((w, h), (640, 480));
    assert!(ink_share(&px) > 0.01, "drawn: {}", ink_share(&px));
    // Both curves' colours appear (anti-aliased text never hits them exactly often).
    for c in &plot::PALETTE[..2] {
        let n = px.iter().filter(|p| **p == [c.0, c.1, c.2]).count();
        assert!(n > 200, "colour {c:?}: {n} pixels");
    }
    assert_eq!(bytes, render(req, ImageFormat::Png), "same bytes");
}

#[test]
fn slice_png_shows_the_value_in_its_colour() {
    let req = r#"{"view": "slice", "model": "lambert", "params": {"albedo": 0.5},
        "directions": {"isotropic_grid": {"theta_i": {"start": 0, "stop": 1.4, "count": 8},
        "theta_o": {"start": 0, "stop": 1.4, "count": 8}, "phi_d": {"values": [0]}}},
        "range": [0, 0.2], "size": [500, 400]}"#;
    let bytes = render(req, ImageFormat::Png);
    let (w, h, px) = decode(&bytes);
    assert_eq!((w, h), (500, 400));
    // Lambert is constant, f = albedo/π (closed form), so the map is one colour: viridis at
    // (albedo/π − 0)/(0.2 − 0) of the colour scale, covering a large share of the picture.
    let t = (0.5 / std::f64::consts::PI / 0.2) as f32;
    let expected = plotters::prelude::ViridisRGB.get_color(t);
    let expected = [expected.0, expected.1, expected.2];
    let n = px.iter().filter(|p| **p == expected).count();
    assert!(
        n as f64 > 0.3 * px.len() as f64,
        "{expected:?} covers {n} pixels"
    );
    assert_eq!(bytes, render(req, ImageFormat::Png), "same bytes");
}

#[test]
fn the_smallest_pictures_render() {
    let slice = r#""directions": {"rusinkiewicz": {"theta_h": {"values": [0.1]},
        "theta_d": {"values": [0.2, 0.3]}, "phi_d": {"values": [0.5]}}}"#;
    for req in [
        r#"{"model": "ward", "size": [240, 240]}"#.to_string(),
        r#"{"model": "ward", "axes": "cartesian", "size": [240, 240]}"#.to_string(),
        format!(r#"{{"view": "slice", "model": "bagher_sgd", {slice}, "size": [350, 240]}}"#),
        r#"{"layers": [{"model": "bagher_sgd"}, {"model": "phong"}], "arrange": "panels",
            "size": [480, 240]}"#
            .to_string(),
        r#"{"view": "lut", "lut": {"kind": "albedo", "model": "cook_torrance", "size": [2]},
            "size": [350, 240]}"#
            .to_string(),
    ] {
        for format in [ImageFormat::Svg, ImageFormat::Png] {
            assert!(!render(&req, format).is_empty(), "{req}");
        }
    }
}

#[test]
fn lut_png_decodes_at_its_size() {
    let req = r#"{"view": "lut", "lut": {"kind": "albedo", "model": "bagher_sgd",
                  "size": [8]}, "size": [600, 450]}"#;
    let (w, h, px) = decode(&render(req, ImageFormat::Png));
    assert_eq!((w, h), (600, 450));
    assert!(ink_share(&px) > 0.2);
}
