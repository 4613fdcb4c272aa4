//! The lut view: a `/v1/lut` table computed by the core and drawn as images, one panel per
//! channel, μ = cos θo across and the roughness coordinate up; `albedo_average` as a curve.

use crate::heat::{colour_bar, heat_panel, HeatAxes, HeatData};
use crate::layout::{self, captioned, font, Line, FRAME, GRID, PALETTE};
use crate::lobe::ValueAxis;
use crate::render::{draw_error, Picture, Raster};
use crate::request::Scale;
use crate::text::{self, number};
use crate::PlotError;
use brdf::lut::{LutJob, LutKind, LutTable, Mapping, Texel};
use plotters::coord::Shift;
use plotters::prelude::*;

/// Texel coordinates on [0, 1] (as `docs/formats.md` §3 places them).
fn coordinates(texel: Texel, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| match texel {
            Texel::Center => (i as f64 + 0.5) / n as f64,
            Texel::Node if n > 1 => i as f64 / (n - 1) as f64,
            Texel::Node => 0.0,
        })
        .collect()
}

/// "roughness = r²" and the like: how the row coordinate r gives the parameter.
fn mapping_text(job: &LutJob) -> String {
    let [lo, hi] = job.range;
    let (lo_s, hi_s) = (number(lo, 4), number(hi, 4));
    let p = job.param;
    let unit_range = lo == 0.0 && hi == 1.0;
    match job.mapping {
        Mapping::Direct if unit_range => format!("{p} = r"),
        Mapping::Direct => format!("{p} = {lo_s} + ({hi_s} − {lo_s}) r"),
        Mapping::Perceptual if unit_range => format!("{p} = r²"),
        Mapping::Perceptual => format!("{p} = {lo_s} + ({hi_s} − {lo_s}) r²"),
        Mapping::Log => format!("{p} = {lo_s} · ({hi_s}/{lo_s})^r"),
    }
}

fn channel_text(name: &str) -> &'static str {
    match name {
        "scale" => "scale A",
        "bias" => "bias B",
        "albedo" => "albedo E = A + B",
        "diffuse" => "diffuse albedo E_d",
        _ => "value",
    }
}

pub struct LutPicture<'a> {
    pub job: &'a LutJob,
    pub table: LutTable,
    pub scale: Scale,
    pub range: Option<[f64; 2]>,
}

impl LutPicture<'_> {
    fn title(&self, width: u32) -> Vec<Line> {
        let t = &self.table;
        let what = match t.kind {
            LutKind::Dfg => "DFG table",
            LutKind::Albedo => "albedo table E(μ, r)",
            LutKind::AlbedoAverage => "average albedo E_avg(r)",
        };
        let mut lines = vec![(
            format!("{what} of {} (specular, F = 1)", t.model),
            layout::TITLE_SIZE,
        )];
        let params = text::param_list(t.params.iter().map(|(k, v)| (*k, v)));
        let detail = format!(
            "{params}, {}, rule {}×{} nodes, largest error estimate {}",
            mapping_text(self.job),
            t.rule.radial,
            t.rule.azimuthal,
            number(t.max_error, 2)
        );
        for l in text::wrap(&detail, layout::chars_in(width, layout::SUBTITLE_SIZE)) {
            lines.push((l, layout::SUBTITLE_SIZE));
        }
        lines
    }

    fn average<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let r = coordinates(self.job.texel, self.job.height);
        let pts: Vec<(f64, f64)> = r
            .iter()
            .zip(&self.table.values)
            .map(|(r, v)| (*r, *v as f64))
            .collect();
        let max = pts.iter().map(|p| p.1).fold(0.0f64, f64::max);
        let axis = ValueAxis::new(Scale::Linear, self.range, max.max(1.0));
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(0.0f64..1.0f64, axis.lo..axis.hi)
            .map_err(draw_error)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .bold_line_style(GRID)
            .x_desc(format!(
                "roughness coordinate r ({})",
                mapping_text(self.job)
            ))
            .y_desc("E_avg = 2 ∫ E(μ) μ dμ (unitless)")
            .x_label_formatter(&|v| number(*v, 3))
            .y_label_formatter(&|v| number(*v, 3))
            .label_style(font(layout::TICK_SIZE))
            .axis_desc_style(font(layout::LABEL_SIZE))
            .draw()
            .map_err(draw_error)?;
        let style = ShapeStyle::from(&PALETTE[0]).stroke_width(2);
        chart
            .draw_series(LineSeries::new(pts, style))
            .map_err(draw_error)?
            .label(format!("E_avg of {}", self.table.model))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], style));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(FRAME)
            .label_font(font(layout::TICK_SIZE))
            .draw()
            .map_err(draw_error)
    }
}

impl Picture for LutPicture<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        raster: &mut Raster,
    ) -> Result<(), PlotError> {
        let (w, _) = root.dim_in_pixel();
        let body = captioned(root, &self.title(w))?;
        if self.table.kind == LutKind::AlbedoAverage {
            return self.average(&body);
        }
        let (bw, _) = body.dim_in_pixel();
        let (panels, bar) = body.split_horizontally(bw as i32 - crate::request::COLOUR_BAR as i32);
        let (width, height) = (self.job.width, self.job.height);
        let channels = self.table.channels.len();
        let max = self
            .table
            .values
            .iter()
            .fold(0.0f64, |m, v| m.max(*v as f64));
        let axis = ValueAxis::new(self.scale, self.range, max);
        let x = coordinates(self.job.texel, width);
        let y = coordinates(self.job.texel, height);
        let y_desc = format!("roughness coordinate r ({})", mapping_text(self.job));
        let text = HeatAxes {
            x_desc: "μ = cos θo",
            y_desc: &y_desc,
        };
        let cells = panels.split_evenly((1, channels));
        for (c, cell) in cells.iter().enumerate() {
            let name = channel_text(self.table.channels[c]);
            let area = captioned(cell, &[(name.to_string(), layout::SUBTITLE_SIZE)])?;
            // Row 0 of the table is the smallest roughness: the bottom of the picture.
            let values = (0..height)
                .flat_map(|j| (0..width).map(move |i| (j, i)))
                .map(|(j, i)| self.table.values[(j * width + i) * channels + c] as f64)
                .collect();
            let data = HeatData {
                x: x.clone(),
                y: y.clone(),
                values,
            };
            heat_panel(&area, &data, &axis, &text, raster)?;
        }
        colour_bar(&bar, &axis, "value (unitless)", raster)
    }
}
