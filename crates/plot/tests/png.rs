//! PNG output: decodes, has the requested size, shows the drawing (not a blank page), and
//! is the same bytes for the same request.

mod common;

use common::render;
use plot::ImageFormat;

/// RGB pixels and size of a PNG.
fn decode(bytes: &[u8]) -> (u32, u32, Vec<[u8; 3]>) {
    let mut reader = png::Decoder::new(bytes).read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size()];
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
fn slice_png_fills_the_heat_map() {
    let req = r#"{"view": "slice", "model": "lambert", "directions": {"isotropic_grid":
        {"theta_i": {"start": 0, "stop": 1.4, "count": 8}, "theta_o": {"start": 0, "stop": 1.4,
         "count": 8}, "phi_d": {"values": [0]}}}, "size": [500, 400]}"#;
    let bytes = render(req, ImageFormat::Png);
    let (w, h, px) = decode(&bytes);
    assert_eq!((w, h), (500, 400));
    // Lambert is constant, so the whole map is the colour at the top of the linear scale
    // [0, nice ceiling]: one viridis colour covering a large share of the picture.
    let mut counts = std::collections::BTreeMap::new();
    for p in &px {
        *counts.entry(*p).or_insert(0usize) += 1;
    }
    let (colour, n) = counts
        .iter()
        .filter(|(c, _)| **c != [255, 255, 255])
        .max_by_key(|(_, n)| **n)
        .map(|(c, n)| (*c, *n))
        .expect("some colour");
    assert!(n as f64 > 0.2 * px.len() as f64, "{colour:?} covers {n}");
    assert_ne!(colour, [0, 0, 0]);
    assert_eq!(bytes, render(req, ImageFormat::Png), "same bytes");
}

#[test]
fn lut_png_decodes_at_its_size() {
    let req = r#"{"view": "lut", "lut": {"kind": "albedo", "model": "bagher_sgd",
                  "size": [8]}, "size": [600, 450]}"#;
    let (w, h, px) = decode(&render(req, ImageFormat::Png));
    assert_eq!((w, h), (600, 450));
    assert!(ink_share(&px) > 0.2);
}
