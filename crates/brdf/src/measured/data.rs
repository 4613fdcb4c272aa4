//! Measured data as the fitter sees it: the valid measurements only (every channel ≥ 0, both
//! directions above the horizon), each with its directions, value and weight.

use super::merl_file::MeasuredMaterial;
use super::weights::merl_weight_table;
use crate::directions::{Directions, FieldError};
use crate::evaluate::above_horizon;
use crate::geometry::merl;
use glam::DVec3;

/// One valid measurement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    /// Directions with the horizon rule and the cosine floor applied, as models receive them.
    pub wi: DVec3,
    pub wo: DVec3,
    /// The true incident cosine (for the metrics' cos θi).
    pub cos_i: f64,
    /// f per channel in 1/sr.
    pub value: [f64; 3],
    pub weight: f64,
    /// Row-major index in the data as sent.
    pub index: usize,
}

/// The valid measurements of a data set, in the order sent.
#[derive(Clone, Debug, PartialEq)]
pub struct MeasuredData {
    /// How many measurements were sent (valid or not).
    pub measurements: usize,
    pub valid: Vec<Measurement>,
    /// The layout presumes isotropy (MERL, Rusinkiewicz, isotropic grid): anisotropic models
    /// are then fitted isotropically unless the request frees both parameters.
    pub isotropic: bool,
}

fn layout_is_isotropic(dirs: &Directions) -> bool {
    matches!(
        dirs,
        Directions::Merl | Directions::Rusinkiewicz(_) | Directions::IsotropicGrid(_)
    )
}

fn check_weights(weights: &[f64], n: usize, errors: &mut Vec<FieldError>) {
    if weights.len() != n {
        errors.push(FieldError::new(
            "/data/weights",
            format!(
                "has {} weights but the data has {n} measurements",
                weights.len()
            ),
        ));
    }
    if let Some(i) = weights.iter().position(|w| !w.is_finite() || *w < 0.0) {
        errors.push(FieldError::new(
            format!("/data/weights/{i}"),
            "must be a finite number >= 0",
        ));
    }
}

impl MeasuredData {
    /// A MERL table: bins measured in the file whose sample directions (the project's rule,
    /// the bin's lower edge) lie above the horizon, weighted by the bin's measure unless
    /// `weights` (one per bin) are given.
    pub fn from_merl(
        material: &MeasuredMaterial,
        weights: Option<&[f64]>,
    ) -> Result<MeasuredData, Vec<FieldError>> {
        let rows: Vec<Option<[f64; 3]>> = material
            .values
            .iter()
            .zip(&material.measured)
            .map(|(v, m)| m.then_some(*v))
            .collect();
        Self::build(&Directions::Merl, &rows, weights, "/data")
    }

    /// Explicit measurements: `values` flat, of `shape` [n, 3] or the directions' shape
    /// followed by 3, in the directions' row-major order. Negative values mark unmeasured
    /// pairs. Pointers name `/data/values`.
    pub fn explicit(
        dirs: &Directions,
        values: &[f64],
        shape: &[usize],
        weights: Option<&[f64]>,
    ) -> Result<MeasuredData, Vec<FieldError>> {
        let n = dirs.len();
        let mut full = dirs.shape();
        full.push(3);
        if shape != [n, 3] && shape != full.as_slice() {
            return Err(vec![FieldError::new(
                "/data/values",
                format!(
                    "has shape {shape:?}; the directions need [{n}, 3] or {full:?} (one [r, g, b] per pair)"
                ),
            )]);
        }
        if values.len() != 3 * n {
            return Err(vec![FieldError::new(
                "/data/values",
                format!(
                    "has {} numbers; the directions need {}",
                    values.len(),
                    3 * n
                ),
            )]);
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(vec![FieldError::new(
                format!("/data/values/{}/{}", i / 3, i % 3),
                "must be a finite number (negative marks an unmeasured pair)",
            )]);
        }
        let rows: Vec<Option<[f64; 3]>> = values
            .chunks_exact(3)
            .map(|c| {
                let v = [c[0], c[1], c[2]];
                v.iter().all(|x| *x >= 0.0).then_some(v)
            })
            .collect();
        Self::build(dirs, &rows, weights, "/data/values")
    }

    /// Explicit measurements as JSON rows `[[r, g, b], ...]`.
    pub fn from_rows(
        dirs: &Directions,
        rows: &[Vec<f64>],
        weights: Option<&[f64]>,
    ) -> Result<MeasuredData, Vec<FieldError>> {
        if let Some(i) = rows.iter().position(|r| r.len() != 3) {
            return Err(vec![FieldError::new(
                format!("/data/values/{i}"),
                format!(
                    "has {} numbers; each measurement is [r, g, b]",
                    rows[i].len()
                ),
            )]);
        }
        let flat: Vec<f64> = rows.iter().flatten().copied().collect();
        Self::explicit(dirs, &flat, &[rows.len(), 3], weights)
    }

    fn build(
        dirs: &Directions,
        rows: &[Option<[f64; 3]>],
        weights: Option<&[f64]>,
        pointer: &str,
    ) -> Result<MeasuredData, Vec<FieldError>> {
        let n = rows.len();
        let mut errors = Vec::new();
        if let Some(w) = weights {
            check_weights(w, n, &mut errors);
        }
        if !errors.is_empty() {
            return Err(errors);
        }
        let merl_weights = matches!(dirs, Directions::Merl).then(merl_weight_table);
        let mut valid = Vec::new();
        for (index, row) in rows.iter().enumerate() {
            let Some(value) = row else { continue };
            let (wi, wo) = if matches!(dirs, Directions::Merl) {
                match merl::bin_directions(index) {
                    Some(p) => p,
                    None => continue,
                }
            } else {
                dirs.pair(index)
            };
            let Some((a, b)) = above_horizon(wi, wo) else {
                continue;
            };
            let weight = match (weights, &merl_weights) {
                (Some(w), _) => w[index],
                (None, Some(t)) => t[index / merl::N_PHI_D],
                (None, None) => 1.0,
            };
            if weight == 0.0 {
                continue;
            }
            valid.push(Measurement {
                wi: a,
                wo: b,
                cos_i: wi.z,
                value: *value,
                weight,
                index,
            });
        }
        if valid.is_empty() {
            return Err(vec![FieldError::new(
                pointer,
                "no valid measurement: every value is negative (unmeasured), below the horizon \
                 or has weight 0",
            )]);
        }
        Ok(MeasuredData {
            measurements: n,
            valid,
            isotropic: layout_is_isotropic(dirs),
        })
    }
}
