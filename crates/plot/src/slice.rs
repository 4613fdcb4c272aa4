//! The slice view: a heat map of an `isotropic_grid` or `rusinkiewicz` table over two of its
//! axes, the third fixed at its first value; one panel per layer, one colour scale.

use crate::heat::{colour_bar, heat_panel, HeatAxes, HeatData};
use crate::layout::{self, captioned, Line};
use crate::lobe::ValueAxis;
use crate::render::{Picture, Raster};
use crate::request::{PlotJob, SliceJob};
use crate::text::{self, degrees};
use crate::PlotError;
use brdf::directions::{Axis, DirectionsInput, IsotropicGridInput, RusinkiewiczInput};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::sync::atomic::AtomicBool;

/// The axis's name as a label, with its unit.
pub fn axis_label(name: &str) -> String {
    let symbol = match name {
        "theta_i" => "θi",
        "theta_o" => "θo",
        "theta_h" => "θh",
        "theta_d" => "θd",
        "phi_d" => "φd",
        other => other,
    };
    format!("{symbol} (°)")
}

/// The directions of the drawn plane: the two axes whole, the third at its first value.
fn plane(slice: &SliceJob) -> Result<brdf::Directions, PlotError> {
    let axis = |k: usize| Axis::Values {
        values: if k == slice.fixed {
            vec![slice.axes[k][0]]
        } else {
            slice.axes[k].clone()
        },
    };
    let input = match slice.kind {
        "isotropic_grid" => DirectionsInput::IsotropicGrid(IsotropicGridInput {
            theta_i: axis(0),
            theta_o: axis(1),
            phi_d: axis(2),
        }),
        _ => DirectionsInput::Rusinkiewicz(RusinkiewiczInput {
            theta_h: axis(0),
            theta_d: axis(1),
            phi_d: axis(2),
        }),
    };
    // The axes were validated with the request, so values taken from them stay valid.
    input.validate().map_err(|e| {
        PlotError::Draw(format!(
            "slice plane refused: {}",
            e.first().map_or("", |e| e.detail.as_str())
        ))
    })
}

/// Evaluates every layer over the plane (the evaluation driver's rules: horizon, floor).
pub fn sample(
    job: &PlotJob,
    slice: &SliceJob,
    cancel: &AtomicBool,
) -> Result<Vec<HeatData>, PlotError> {
    let dirs = plane(slice)?;
    let shape = dirs.shape();
    if shape.len() != 3 {
        return Err(PlotError::Draw(
            "slice plane is not a 3-axis grid".to_string(),
        ));
    }
    let strides = [shape[1] * shape[2], shape[2], 1];
    let (nx, ny) = (shape[slice.x], shape[slice.y]);
    let mut out = Vec::new();
    for layer in &job.layers {
        let table = layer.table(&dirs, cancel).map_err(PlotError::Eval)?;
        let mut values = Vec::with_capacity(nx * ny);
        for iy in 0..ny {
            for ix in 0..nx {
                let i = ix * strides[slice.x] + iy * strides[slice.y];
                values.push(
                    job.channel
                        .of([table[3 * i], table[3 * i + 1], table[3 * i + 2]]),
                );
            }
        }
        out.push(HeatData {
            x: slice.axes[slice.x].iter().map(|v| v.to_degrees()).collect(),
            y: slice.axes[slice.y].iter().map(|v| v.to_degrees()).collect(),
            values,
        });
    }
    Ok(out)
}

pub struct SlicePicture<'a> {
    pub job: &'a PlotJob,
    pub slice: &'a SliceJob,
    pub data: Vec<HeatData>,
}

impl Picture for SlicePicture<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        raster: &mut Raster,
    ) -> Result<(), PlotError> {
        let (w, _) = root.dim_in_pixel();
        let s = self.slice;
        let fixed = format!(
            "{} = {}",
            axis_label(s.names[s.fixed]).trim_end_matches(" (°)"),
            degrees(s.axes[s.fixed][0])
        );
        let n = self.job.layers.len();
        let mut lines: Vec<Line> = Vec::new();
        if n == 1 {
            let layer = &self.job.layers[0];
            let comps = layer
                .components_text()
                .map(|c| format!(" ({c})"))
                .unwrap_or_default();
            lines.push((
                format!("{}{comps}: {} slice at {fixed}", layer.name, s.kind),
                layout::TITLE_SIZE,
            ));
            for l in text::wrap(
                &layer.params_text,
                layout::chars_in(w, layout::SUBTITLE_SIZE),
            ) {
                lines.push((l, layout::SUBTITLE_SIZE));
            }
        } else {
            lines.push((format!("{} slice at {fixed}", s.kind), layout::TITLE_SIZE));
        }
        let body = captioned(root, &lines)?;
        let (bw, _) = body.dim_in_pixel();
        let (panels, bar) = body.split_horizontally(bw as i32 - crate::request::COLOUR_BAR as i32);
        let max = self
            .data
            .iter()
            .flat_map(|d| d.values.iter().copied())
            .filter(|v| v.is_finite())
            .fold(0.0f64, f64::max);
        let axis = ValueAxis::new(self.job.scale, self.job.range, max);
        let desc = format!("f in 1/sr ({})", self.job.channel.name());
        let (x_desc, y_desc) = (axis_label(s.names[s.x]), axis_label(s.names[s.y]));
        let text = HeatAxes {
            x_desc: &x_desc,
            y_desc: &y_desc,
        };
        let (cols, rows) = layout::grid(n);
        let cells = panels.split_evenly((rows, cols));
        let mut titles: Vec<Vec<Line>> = cells
            .iter()
            .take(n)
            .zip(&self.job.layers)
            .map(|(cell, layer)| {
                let (cw, _) = cell.dim_in_pixel();
                let mut lines = vec![(layer.name.to_string(), layout::SUBTITLE_SIZE)];
                for t in text::wrap(&layer.params_text, layout::chars_in(cw, layout::TICK_SIZE)) {
                    lines.push((t, layout::TICK_SIZE));
                }
                lines
            })
            .collect();
        // Level within each row of panels.
        for row in titles.chunks_mut(cols) {
            layout::pad_captions(row);
        }
        for (l, cell) in cells.iter().enumerate().take(n) {
            let area = if n == 1 {
                cell.clone()
            } else {
                captioned(cell, &titles[l])?
            };
            heat_panel(&area, &self.data[l], &axis, &text, raster)?;
        }
        colour_bar(&bar, &axis, &desc, raster)
    }
}
