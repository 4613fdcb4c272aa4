//! One drawing, two outputs: a picture draws itself on any plotters backend; this module runs
//! it on the SVG backend (text stays text) or on an RGB bitmap encoded as PNG, and places
//! heat-map rasters (embedded PNG images in SVG, pixels in the bitmap).

use crate::PlotError;
use base64::Engine;
use plotters::coord::Shift;
use plotters::prelude::*;

/// The output format of a picture.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ImageFormat {
    /// `image/svg+xml` (the default of `/v1/plot`).
    #[default]
    Svg,
    /// `image/png`, 8-bit RGB.
    Png,
}

impl ImageFormat {
    /// The `?format=` name: `svg` or `png`.
    pub fn name(self) -> &'static str {
        match self {
            ImageFormat::Svg => "svg",
            ImageFormat::Png => "png",
        }
    }

    /// From a `?format=` name or a media type (`image/svg+xml`, `image/png`).
    pub fn parse(text: &str) -> Option<ImageFormat> {
        match text.trim() {
            "svg" | "image/svg+xml" => Some(ImageFormat::Svg),
            "png" | "image/png" => Some(ImageFormat::Png),
            _ => None,
        }
    }

    pub fn content_type(self) -> &'static str {
        match self {
            ImageFormat::Svg => "image/svg+xml",
            ImageFormat::Png => "image/png",
        }
    }
}

/// Something that draws itself on a drawing area of any backend.
pub(crate) trait Picture {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        raster: &mut Raster,
    ) -> Result<(), PlotError>;
}

/// An RGB raster (row-major, top row first) placed at a pixel rectangle of the picture.
struct Placed {
    x: i32,
    y: i32,
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

/// Where heat-map rasters go: collected for embedding (SVG) or drawn as pixels (bitmap).
pub(crate) struct Raster {
    embed: bool,
    placed: Vec<Placed>,
}

impl Raster {
    /// Puts `rgb` (width × height pixels, top row first) at absolute pixel (x, y) of the
    /// picture; `area` is any area of it.
    pub(crate) fn put<DB: DrawingBackend>(
        &mut self,
        area: &DrawingArea<DB, Shift>,
        (x, y): (i32, i32),
        (width, height): (u32, u32),
        rgb: Vec<u8>,
    ) -> Result<(), PlotError> {
        if self.embed {
            self.placed.push(Placed {
                x,
                y,
                width,
                height,
                rgb,
            });
            return Ok(());
        }
        let (bx, by) = area.get_base_pixel();
        for row in 0..height {
            for col in 0..width {
                let k = 3 * (row * width + col) as usize;
                let colour = RGBColor(rgb[k], rgb[k + 1], rgb[k + 2]);
                area.draw_pixel((x - bx + col as i32, y - by + row as i32), &colour)
                    .map_err(draw_error)?;
            }
        }
        Ok(())
    }
}

pub(crate) fn draw_error<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// Draws `picture` at `size` pixels in `format`.
pub(crate) fn render(
    picture: &impl Picture,
    size: (u32, u32),
    format: ImageFormat,
) -> Result<Vec<u8>, PlotError> {
    crate::text::register_font();
    match format {
        ImageFormat::Svg => {
            let mut svg = String::new();
            let mut raster = Raster {
                embed: true,
                placed: Vec::new(),
            };
            {
                let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
                root.fill(&WHITE).map_err(draw_error)?;
                picture.draw(&root, &mut raster)?;
                root.present().map_err(draw_error)?;
            }
            Ok(embed_rasters(svg, &raster.placed)?.into_bytes())
        }
        ImageFormat::Png => {
            let mut buf = vec![255u8; 3 * size.0 as usize * size.1 as usize];
            {
                let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
                let mut raster = Raster {
                    embed: false,
                    placed: Vec::new(),
                };
                root.fill(&WHITE).map_err(draw_error)?;
                picture.draw(&root, &mut raster)?;
                root.present().map_err(draw_error)?;
            }
            encode_png(&buf, size.0, size.1)
        }
    }
}

/// PNG bytes of an RGB raster (fixed encoder settings, so equal pixels give equal bytes).
pub(crate) fn encode_png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, PlotError> {
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, width, height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Balanced);
        encoder.set_filter(png::Filter::Paeth);
        let mut writer = encoder.write_header().map_err(draw_error)?;
        writer.write_image_data(rgb).map_err(draw_error)?;
    }
    Ok(out)
}

/// Inserts the rasters as `<image>` elements right after the white background (the first
/// `<rect>`), so axes, labels and legends drawn later stay on top of them.
fn embed_rasters(svg: String, placed: &[Placed]) -> Result<String, PlotError> {
    if placed.is_empty() {
        return Ok(svg);
    }
    let mut images = String::new();
    for p in placed {
        let png = encode_png(&p.rgb, p.width, p.height)?;
        let data = base64::engine::general_purpose::STANDARD.encode(png);
        images.push_str(&format!(
            "<image x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" preserveAspectRatio=\"none\" \
             style=\"image-rendering:pixelated\" href=\"data:image/png;base64,{data}\"/>\n",
            p.x, p.y, p.width, p.height
        ));
    }
    let at = svg
        .find("<rect")
        .and_then(|start| svg[start..].find("/>").map(|end| start + end + 2))
        .ok_or_else(|| PlotError::Draw("SVG without a background".to_string()))?;
    let mut out = String::with_capacity(svg.len() + images.len() + 1);
    out.push_str(&svg[..at]);
    out.push('\n');
    out.push_str(&images);
    out.push_str(&svg[at..]);
    Ok(out)
}
