//! The lobe view: f in the plane of incidence against the signed outgoing angle θo, one curve
//! per incident angle and layer, on polar or Cartesian axes, linear or logarithmic.
//!
//! Geometry: wi = (sin θi, 0, cos θi) (φi = 0). θo > 0 is the mirror side, wo = (−sin θo, 0,
//! cos θo) (φo = π); θo < 0 is the side of the light (φo = 0). The mirror direction of θi is
//! therefore drawn at θo = +θi, and the light itself at −θi.

use crate::layout::{self, captioned, font, Line, FRAME, GRID, PALETTE};
use crate::render::{draw_error, Picture, Raster};
use crate::request::{PlotJob, Scale, LOBE_SAMPLES};
use crate::text::{self, degrees, nice_ceil, nice_step, number};
use crate::PlotError;
use glam::DVec3;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::sync::atomic::{AtomicBool, Ordering};

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The sampled lobe of one layer at one incident angle.
pub struct Curve {
    pub layer: usize,
    pub theta: usize,
    /// (signed θo in radians, value in 1/sr) for θo from −90° to 90°.
    pub points: Vec<(f64, f64)>,
}

/// The incident direction of θi.
pub fn incident(theta_i: f64) -> DVec3 {
    DVec3::new(theta_i.sin(), 0.0, theta_i.cos())
}

/// The outgoing direction of a signed θo (see the module's geometry). |θo| = 90° lies on
/// the horizon (z = 0 exactly, so it takes the horizon rule's 0 rather than the value at the
/// cosine floor that cos(π/2) ≈ 6e-17 would give).
pub fn outgoing(theta_o: f64) -> DVec3 {
    let z = if theta_o.abs() >= std::f64::consts::FRAC_PI_2 {
        0.0
    } else {
        theta_o.cos()
    };
    DVec3::new(-theta_o.sin(), 0.0, z)
}

/// The signed θo of sample k of [`LOBE_SAMPLES`]: the centres of equal steps across
/// (−90°, 90°), so no sample lies on the horizon, where the horizon rule's 0 would draw a
/// jump the lobe does not have.
pub fn sample_angle(k: usize) -> f64 {
    let t = (k as f64 + 0.5) / LOBE_SAMPLES as f64;
    (t * 180.0 - 90.0).to_radians()
}

/// Samples every curve; `cancel` is polled between curves.
pub fn sample(
    job: &PlotJob,
    theta_i: &[f64],
    cancel: &AtomicBool,
) -> Result<Vec<Curve>, PlotError> {
    let mut curves = Vec::new();
    for (l, layer) in job.layers.iter().enumerate() {
        for (t, &ti) in theta_i.iter().enumerate() {
            if cancel.load(Ordering::Relaxed) {
                return Err(PlotError::Cancelled);
            }
            let wi = incident(ti);
            let points = (0..LOBE_SAMPLES)
                .map(|k| {
                    let to = sample_angle(k);
                    (to, job.channel.of(layer.value(wi, outgoing(to))))
                })
                .collect();
            curves.push(Curve {
                layer: l,
                theta: t,
                points,
            });
        }
    }
    Ok(curves)
}

/// The value axis: linear [0, hi] or log [lo, hi], and the map to drawn units (the radius of
/// a polar plot, the y of a Cartesian one).
#[derive(Clone, Copy, Debug)]
pub struct ValueAxis {
    pub scale: Scale,
    pub lo: f64,
    pub hi: f64,
}

impl ValueAxis {
    /// From the request's range or the data: linear [0, a nice ceiling of the largest value];
    /// log from the decade above the largest value down four decades.
    pub fn new(scale: Scale, range: Option<[f64; 2]>, max: f64) -> ValueAxis {
        let max = if max.is_finite() && max > 0.0 {
            max
        } else {
            1.0
        };
        let (lo, hi) = match (range, scale) {
            (Some([lo, hi]), _) => (lo, hi),
            (None, Scale::Linear) => (0.0, nice_ceil(max)),
            (None, Scale::Log) => {
                let hi = 10f64.powf((max.log10() - 1e-9).ceil());
                (hi * 1e-4, hi)
            }
        };
        ValueAxis { scale, lo, hi }
    }

    /// Drawn units: the value (linear) or decades above `lo` (log), clamped to the axis.
    pub fn map(&self, v: f64) -> f64 {
        let v = if v.is_finite() { v } else { self.lo };
        let v = v.clamp(self.lo, self.hi);
        match self.scale {
            Scale::Linear => v,
            Scale::Log => (v / self.lo).log10(),
        }
    }

    /// Tick values within the axis.
    pub fn ticks(&self) -> Vec<f64> {
        match self.scale {
            Scale::Linear => {
                let step = nice_step(self.hi - self.lo, 4);
                let first = (self.lo / step).ceil() as i64;
                let last = (self.hi / step + 1e-9).floor() as i64;
                (first..=last).map(|k| k as f64 * step).collect()
            }
            Scale::Log => {
                let first = (self.lo.log10() - 1e-9).ceil() as i64;
                let last = (self.hi.log10() + 1e-9).floor() as i64;
                (first..=last).map(|k| 10f64.powi(k as i32)).collect()
            }
        }
    }

    pub fn label(v: f64) -> String {
        number(v, 3)
    }
}

/// The lobe picture.
pub struct LobePicture<'a> {
    pub job: &'a PlotJob,
    pub theta_i: &'a [f64],
    pub polar: bool,
    pub panels: bool,
    pub curves: Vec<Curve>,
}

fn value_text(job: &PlotJob) -> String {
    format!("f in 1/sr ({})", job.channel.name())
}

impl LobePicture<'_> {
    /// The colour and dash of a curve: colour per angle for one layer (or in panels), per
    /// layer otherwise; several angles of several layers are then told apart by dashes.
    fn style_of(&self, c: &Curve) -> (RGBColor, usize) {
        let single = self.job.layers.len() == 1 || self.panels;
        if single {
            (PALETTE[c.theta % PALETTE.len()], 0)
        } else {
            (PALETTE[c.layer % PALETTE.len()], c.theta)
        }
    }

    fn legend_of(&self, c: &Curve) -> String {
        let angle = format!("θi = {}", degrees(self.theta_i[c.theta]));
        if self.job.layers.len() == 1 || self.panels {
            angle
        } else if self.theta_i.len() == 1 {
            self.job.layers[c.layer].label.clone()
        } else {
            format!("{}, {angle}", self.job.layers[c.layer].label)
        }
    }

    fn layer_title(&self, l: usize, width: u32) -> Vec<Line> {
        let layer = &self.job.layers[l];
        let mut head = layer.name.to_string();
        if let Some(c) = layer.components_text() {
            head.push_str(&format!(" ({c})"));
        }
        let mut lines = vec![(head, layout::TITLE_SIZE)];
        // Panels are small: their parameter lines use the tick size.
        let size = if self.panels {
            layout::TICK_SIZE
        } else {
            layout::SUBTITLE_SIZE
        };
        for l in text::wrap(&layer.params_text, layout::chars_in(width, size)) {
            lines.push((l, size));
        }
        lines
    }

    fn draw_panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        curves: &[&Curve],
    ) -> Result<(), PlotError> {
        let max = curves
            .iter()
            .flat_map(|c| c.points.iter().map(|p| p.1))
            .filter(|v| v.is_finite())
            .fold(0.0f64, f64::max);
        let axis = ValueAxis::new(self.job.scale, self.job.range, max);
        if self.polar {
            self.polar_panel(area, curves, &axis)
        } else {
            self.cartesian_panel(area, curves, &axis)
        }
    }

    fn polar_panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        curves: &[&Curve],
        axis: &ValueAxis,
    ) -> Result<(), PlotError> {
        let (w, _) = area.dim_in_pixel();
        // Bottom: the ring labels and the axis description.
        let (plot_area, foot) = {
            let (_, h) = area.dim_in_pixel();
            area.split_vertically(h as i32 - 26)
        };
        foot.draw_text(
            &if self.panels {
                format!("radius: {}", value_text(self.job))
            } else {
                format!(
                    "radius: {}; angle: θo from the normal, > 0 on the mirror side",
                    value_text(self.job)
                )
            },
            &font(layout::LABEL_SIZE).pos(Pos::new(HPos::Center, VPos::Top)),
            (w as i32 / 2, 4),
        )
        .map_err(draw_error)?;
        let plot_area = plot_area.margin(4, 4, 8, 8);
        let (pw, ph) = plot_area.dim_in_pixel();
        let r = axis.map(axis.hi);
        // Room for the angle labels around the outer ring and the ring labels below it.
        let half_width = 1.16 * r;
        let (top, bottom) = (1.14 * r, 0.1 * r);
        let units_per_px = (2.0 * half_width / pw as f64).max((top + bottom) / ph as f64);
        let extra_x = pw as f64 * units_per_px / 2.0;
        let extra_y = (ph as f64 * units_per_px - top - bottom) / 2.0;
        let mut chart = ChartBuilder::on(&plot_area)
            .build_cartesian_2d(-extra_x..extra_x, -bottom - extra_y..top + extra_y)
            .map_err(draw_error)?;
        let grid = ShapeStyle::from(&GRID).stroke_width(1);
        let arc = |rad: f64| {
            (0..=180).map(move |k| {
                let a = ((k as f64) - 90.0).to_radians();
                (rad * a.sin(), rad * a.cos())
            })
        };
        let ticks = axis.ticks();
        for &t in ticks.iter().filter(|t| **t < axis.hi * (1.0 - 1e-9)) {
            let rad = axis.map(t);
            if rad > 0.0 {
                chart
                    .draw_series(LineSeries::new(arc(rad), grid))
                    .map_err(draw_error)?;
            }
        }
        for deg in (-90i32..=90).step_by(30) {
            let a = (deg as f64).to_radians();
            chart
                .draw_series(LineSeries::new(
                    [(0.0, 0.0), (r * a.sin(), r * a.cos())],
                    grid,
                ))
                .map_err(draw_error)?;
            let anchor = match deg {
                d if d < 0 => HPos::Right,
                0 => HPos::Center,
                _ => HPos::Left,
            };
            let v = if deg.abs() == 90 {
                VPos::Center
            } else {
                VPos::Bottom
            };
            let label = if deg < 0 {
                format!("−{}°", -deg)
            } else {
                format!("{deg}°")
            };
            chart
                .draw_series(std::iter::once(Text::new(
                    label,
                    (1.03 * r * a.sin(), 1.03 * r * a.cos()),
                    font(layout::TICK_SIZE).pos(Pos::new(anchor, v)),
                )))
                .map_err(draw_error)?;
        }
        // The frame: the outer ring at the axis maximum and the baseline (the surface).
        let frame = ShapeStyle::from(&FRAME).stroke_width(1);
        chart
            .draw_series(LineSeries::new(arc(r), frame))
            .map_err(draw_error)?;
        chart
            .draw_series(LineSeries::new([(-r, 0.0), (r, 0.0)], frame))
            .map_err(draw_error)?;
        for &t in &ticks {
            let rad = axis.map(t);
            if rad > 0.0 || axis.scale == Scale::Log {
                chart
                    .draw_series(std::iter::once(Text::new(
                        ValueAxis::label(t),
                        (rad, -0.015 * r),
                        font(layout::TICK_SIZE).pos(Pos::new(HPos::Center, VPos::Top)),
                    )))
                    .map_err(draw_error)?;
            }
        }
        // The light's directions, dashed, in the colour of their angle when colours are per
        // angle.
        for (t, &ti) in self.theta_i.iter().enumerate() {
            let colour = if self.job.layers.len() == 1 || self.panels {
                PALETTE[t % PALETTE.len()].mix(0.6)
            } else {
                FRAME.mix(0.6)
            };
            let tip = (-r * ti.sin(), r * ti.cos());
            chart
                .draw_series(DashedLineSeries::new(
                    [(0.0, 0.0), tip],
                    6,
                    4,
                    ShapeStyle::from(&colour).stroke_width(1),
                ))
                .map_err(draw_error)?;
        }
        for c in curves {
            let pts: Vec<Option<(f64, f64)>> = c
                .points
                .iter()
                .map(|&(to, v)| {
                    let rad = axis.map(v);
                    v.is_finite().then(|| (rad * to.sin(), rad * to.cos()))
                })
                .collect();
            self.draw_curve(&mut chart, c, pts)?;
        }
        self.legend(&mut chart, curves.len())
    }

    /// One curve, broken where a point has no value (a measured material's unmeasured
    /// bins), with one legend entry.
    fn draw_curve<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut Chart<'a, DB>,
        c: &Curve,
        pts: Vec<Option<(f64, f64)>>,
    ) -> Result<(), PlotError> {
        let (colour, dash) = self.style_of(c);
        let style = ShapeStyle::from(&colour).stroke_width(2);
        let legend_style = style;
        let mut runs: Vec<Vec<(f64, f64)>> = pts
            .split(Option::is_none)
            .map(|run| run.iter().flatten().copied().collect::<Vec<_>>())
            .filter(|run| !run.is_empty())
            .collect();
        if runs.is_empty() {
            // Nothing measured along this curve: the legend entry stays.
            runs.push(Vec::new());
        }
        for (k, run) in runs.into_iter().enumerate() {
            let anno = if dash == 0 {
                chart
                    .draw_series(LineSeries::new(run, style))
                    .map_err(draw_error)?
            } else {
                let (on, off) = dash_pattern(dash);
                chart
                    .draw_series(DashedLineSeries::new(run, on, off, style))
                    .map_err(draw_error)?
            };
            if k == 0 {
                anno.label(self.legend_of(c)).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 22, y)], legend_style)
                });
            }
        }
        Ok(())
    }

    fn legend<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut Chart<'a, DB>,
        _count: usize,
    ) -> Result<(), PlotError> {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(FRAME)
            .label_font(font(layout::TICK_SIZE))
            .draw()
            .map_err(draw_error)
    }

    fn cartesian_panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        curves: &[&Curve],
        axis: &ValueAxis,
    ) -> Result<(), PlotError> {
        let (y_lo, y_hi) = match axis.scale {
            Scale::Linear => (axis.lo, axis.hi),
            Scale::Log => (axis.lo.log10(), axis.hi.log10()),
        };
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(-90.0f64..90.0f64, y_lo..y_hi)
            .map_err(draw_error)?;
        let log = axis.scale == Scale::Log;
        let y_labels = if log {
            ((y_hi - y_lo).round() as usize + 1).max(2)
        } else {
            6
        };
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .bold_line_style(GRID)
            .x_labels(7)
            .y_labels(y_labels)
            .x_label_formatter(&|x| format!("{}°", number(*x, 3)))
            .y_label_formatter(&|y| {
                if log {
                    ValueAxis::label(10f64.powf(*y))
                } else {
                    ValueAxis::label(*y)
                }
            })
            .x_desc("θo (°), > 0 on the mirror side")
            .y_desc(value_text(self.job))
            .label_style(font(layout::TICK_SIZE))
            .axis_desc_style(font(layout::LABEL_SIZE))
            .draw()
            .map_err(draw_error)?;
        for c in curves {
            let pts: Vec<Option<(f64, f64)>> = c
                .points
                .iter()
                .map(|&(to, v)| {
                    let y = match axis.scale {
                        Scale::Linear => axis.map(v),
                        Scale::Log => axis.map(v) + y_lo,
                    };
                    v.is_finite().then(|| (to.to_degrees(), y))
                })
                .collect();
            self.draw_curve(&mut chart, c, pts)?;
        }
        self.legend(&mut chart, curves.len())
    }
}

/// Dash and gap lengths (pixels) of dash style k ≥ 1.
fn dash_pattern(k: usize) -> (u32, u32) {
    match k % 3 {
        1 => (10, 5),
        2 => (3, 4),
        _ => (14, 4),
    }
}

impl Picture for LobePicture<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _raster: &mut Raster,
    ) -> Result<(), PlotError> {
        let (w, _) = root.dim_in_pixel();
        let n = self.job.layers.len();
        if self.panels && n > 1 {
            let body = captioned(
                root,
                &[(
                    format!(
                        "Lobes in the plane of incidence, θi = {}{}",
                        self.theta_i
                            .iter()
                            .map(|t| degrees(*t))
                            .collect::<Vec<_>>()
                            .join(", "),
                        if self.polar {
                            " (angle: θo from the normal, > 0 on the mirror side)"
                        } else {
                            ""
                        }
                    ),
                    layout::TITLE_SIZE,
                )],
            )?;
            let (cols, rows) = layout::grid(n);
            let cells = body.split_evenly((rows, cols));
            let mut titles: Vec<Vec<Line>> = cells
                .iter()
                .take(n)
                .enumerate()
                .map(|(l, cell)| self.layer_title(l, cell.dim_in_pixel().0))
                .collect();
            // Level within each row of panels.
            for row in titles.chunks_mut(cols) {
                layout::pad_captions(row);
            }
            for (l, cell) in cells.iter().enumerate().take(n) {
                let inner = captioned(cell, &titles[l])?;
                let mine: Vec<&Curve> = self.curves.iter().filter(|c| c.layer == l).collect();
                self.draw_panel(&inner, &mine)?;
            }
            return Ok(());
        }
        let lines = if n == 1 {
            let mut lines = self.layer_title(0, w);
            lines[0].0 = format!("{}: lobes in the plane of incidence", lines[0].0);
            lines
        } else {
            let names: Vec<&str> = self.job.layers.iter().map(|l| l.name).collect();
            let mut lines = vec![(
                "Lobes in the plane of incidence".to_string(),
                layout::TITLE_SIZE,
            )];
            for l in text::wrap(
                &names.join(", "),
                layout::chars_in(w, layout::SUBTITLE_SIZE),
            ) {
                lines.push((l, layout::SUBTITLE_SIZE));
            }
            lines.push((
                "parameters not in the legend take their defaults".to_string(),
                layout::SUBTITLE_SIZE,
            ));
            lines
        };
        let body = captioned(root, &lines)?;
        let all: Vec<&Curve> = self.curves.iter().collect();
        self.draw_panel(&body, &all)
    }
}
