//! The error metrics of `docs/api.md` (`POST /v1/fit`), with w_k the weight of measurement k, f its
//! value, f̂ the model's, c the channel and cos θi the incident cosine:
//!
//! - E2 (Löw et al. 2012 as the BRDF benchmark BBM implements it, the cosine inside the log):
//!   sqrt(Σ_k w_k Σ_c [ln(1 + f̂ cos θi) − ln(1 + f cos θi)]² / (3 Σ_k w_k));
//! - E1 (cosine-weighted L2, Ngan 2005): sqrt(Σ_k w_k Σ_c [(f̂ − f) cos θi]² / (3 Σ_k w_k));
//! - rel_rms: sqrt(Σ w_k [(f̂ − f)/f]² / Σ w_k) over the (measurement, channel) values with
//!   f ≥ 1e-4 · max f (the maximum over every valid value and channel).
//!
//! Each is a weighted root mean square of per-value residuals scale · (g(f̂) − target), which
//! is the form the least-squares optimiser minimises.

use crate::measured::Measurement;
use serde::{Deserialize, Serialize};

/// What a fit minimises.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    #[default]
    E2,
    E1,
    RelRms,
}

impl Metric {
    pub fn name(self) -> &'static str {
        match self {
            Metric::E2 => "e2",
            Metric::E1 => "e1",
            Metric::RelRms => "rel_rms",
        }
    }
}

/// Every metric of one fit, on every valid measurement.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Errors {
    pub e2: f64,
    pub e1: f64,
    pub rel_rms: f64,
}

impl Errors {
    pub fn get(&self, metric: Metric) -> f64 {
        match metric {
            Metric::E2 => self.e2,
            Metric::E1 => self.e1,
            Metric::RelRms => self.rel_rms,
        }
    }
}

/// The relative-error floor of a data set: 1e-4 times its largest value.
pub fn rel_floor(data: &[Measurement]) -> f64 {
    let max = data.iter().flat_map(|m| m.value).fold(0.0f64, f64::max);
    1e-4 * max
}

/// The per-value transform g of a metric.
#[inline]
pub fn transform(metric: Metric, f: f64, cos_i: f64) -> f64 {
    match metric {
        Metric::E2 => (f * cos_i).ln_1p(),
        Metric::E1 => f * cos_i,
        Metric::RelRms => f,
    }
}

/// Residual scales and targets of a metric on a set of measurements: the residual of value
/// (k, c) is `scale[k][c] · (g(f̂) − target[k][c])`, and Σ residual² is the metric squared.
pub struct Residuals {
    pub metric: Metric,
    pub scale: Vec<[f64; 3]>,
    pub target: Vec<[f64; 3]>,
    pub cos_i: Vec<f64>,
}

impl Residuals {
    pub fn new(metric: Metric, data: &[Measurement], floor: f64) -> Residuals {
        let mut scale = Vec::with_capacity(data.len());
        let mut target = Vec::with_capacity(data.len());
        let total: f64 = match metric {
            Metric::RelRms => data
                .iter()
                .map(|m| {
                    m.weight * m.value.iter().filter(|f| **f >= floor && **f > 0.0).count() as f64
                })
                .sum(),
            _ => 3.0 * data.iter().map(|m| m.weight).sum::<f64>(),
        };
        let total = if total > 0.0 { total } else { 1.0 };
        for m in data {
            let s = (m.weight / total).sqrt();
            let mut sc = [0.0; 3];
            let mut tg = [0.0; 3];
            for c in 0..3 {
                let f = m.value[c];
                tg[c] = transform(metric, f, m.cos_i);
                sc[c] = match metric {
                    Metric::RelRms if f >= floor && f > 0.0 => s / f,
                    Metric::RelRms => 0.0,
                    _ => s,
                };
            }
            scale.push(sc);
            target.push(tg);
        }
        Residuals {
            metric,
            scale,
            target,
            cos_i: data.iter().map(|m| m.cos_i).collect(),
        }
    }

    /// Writes the residuals of measurements `start..start + model.len()` into `out`.
    #[inline]
    pub fn fill(&self, start: usize, model: &[[f64; 3]], out: &mut [f64]) {
        for (k, f) in model.iter().enumerate() {
            let i = start + k;
            for c in 0..3 {
                out[3 * k + c] = self.scale[i][c]
                    * (transform(self.metric, f[c], self.cos_i[i]) - self.target[i][c]);
            }
        }
    }
}

/// Running sums of all three metrics.
#[derive(Clone, Copy, Debug, Default)]
pub struct ErrorSums {
    e2: f64,
    e1: f64,
    rel: f64,
    weight: f64,
    rel_weight: f64,
}

/// ln(1 + f cos θi) per channel of a measurement: the data's side of E2, computed once per
/// request and shared by every model's final errors.
pub fn log_values(m: &Measurement) -> [f64; 3] {
    m.value.map(|f| (f * m.cos_i).ln_1p())
}

impl ErrorSums {
    pub fn add(&mut self, m: &Measurement, model: [f64; 3], floor: f64) {
        self.add_with_log(m, log_values(m), model, floor);
    }

    /// [`ErrorSums::add`] with the data's ln(1 + f cos θi) given.
    #[inline]
    pub fn add_with_log(&mut self, m: &Measurement, log_f: [f64; 3], model: [f64; 3], floor: f64) {
        for ((&f, &g), &lf) in m.value.iter().zip(&model).zip(&log_f) {
            let d2 = (g * m.cos_i).ln_1p() - lf;
            let d1 = (g - f) * m.cos_i;
            self.e2 += m.weight * d2 * d2;
            self.e1 += m.weight * d1 * d1;
            if f >= floor && f > 0.0 {
                let r = (g - f) / f;
                self.rel += m.weight * r * r;
                self.rel_weight += m.weight;
            }
        }
        self.weight += 3.0 * m.weight;
    }

    pub fn merge(&mut self, o: &ErrorSums) {
        self.e2 += o.e2;
        self.e1 += o.e1;
        self.rel += o.rel;
        self.weight += o.weight;
        self.rel_weight += o.rel_weight;
    }

    pub fn errors(&self) -> Errors {
        let q = |s: f64, w: f64| if w > 0.0 { (s / w).sqrt() } else { 0.0 };
        Errors {
            e2: q(self.e2, self.weight),
            e1: q(self.e1, self.weight),
            rel_rms: q(self.rel, self.rel_weight),
        }
    }
}
