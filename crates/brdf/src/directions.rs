//! Direction sets of `/v1/evaluate` (`docs/api.md` §3): explicit pairs, angle pairs, grids, the
//! Rusinkiewicz layout and the MERL layout. Each one validates itself, knows its shape, and
//! produces the direction pair of any flat (row-major) index, so tables are generated in
//! chunks and never held whole as vectors.

use crate::geometry::{from_angles, half_diff_to_std, merl};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// A validation failure, located by a JSON Pointer (RFC 6901) into the request, or relative
/// to the object being validated until the caller prefixes it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct FieldError {
    pub pointer: String,
    pub detail: String,
}

impl FieldError {
    pub fn new(pointer: impl Into<String>, detail: impl Into<String>) -> Self {
        FieldError {
            pointer: pointer.into(),
            detail: detail.into(),
        }
    }
}

/// An axis: `{"start", "stop", "count"}` (ends included) or `{"values": [...]}`.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(untagged, deny_unknown_fields)]
pub enum Axis {
    Range { start: f64, stop: f64, count: u64 },
    Values { values: Vec<f64> },
}

impl Axis {
    pub fn len(&self) -> u64 {
        match self {
            Axis::Range { count, .. } => *count,
            Axis::Values { values } => values.len() as u64,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The i-th node; `count: 1` gives `start`.
    pub fn at(&self, i: usize) -> f64 {
        match self {
            Axis::Range { start, stop, count } => {
                if *count <= 1 {
                    *start
                } else if i as u64 == count - 1 {
                    *stop
                } else {
                    start + (stop - start) * (i as f64 / (*count - 1) as f64)
                }
            }
            Axis::Values { values } => values[i],
        }
    }

    pub fn validate(&self, pointer: &str, errors: &mut Vec<FieldError>) {
        match self {
            Axis::Range { start, stop, count } => {
                if !start.is_finite() {
                    errors.push(FieldError::new(
                        format!("{pointer}/start"),
                        "must be finite",
                    ));
                }
                if !stop.is_finite() {
                    errors.push(FieldError::new(format!("{pointer}/stop"), "must be finite"));
                }
                if *count == 0 {
                    errors.push(FieldError::new(
                        format!("{pointer}/count"),
                        "must be at least 1",
                    ));
                }
            }
            Axis::Values { values } => {
                if values.is_empty() {
                    errors.push(FieldError::new(
                        format!("{pointer}/values"),
                        "must not be empty",
                    ));
                }
                finite_all(values, &format!("{pointer}/values"), errors);
            }
        }
    }
}

fn finite_all(values: &[f64], pointer: &str, errors: &mut Vec<FieldError>) {
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        errors.push(FieldError::new(
            format!("{pointer}/{i}"),
            "must be a finite number",
        ));
    }
}

/// Explicit pairs as sent.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PairsInput {
    pub wi: Vec<[f64; 3]>,
    pub wo: Vec<[f64; 3]>,
}

#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AnglePairsInput {
    pub theta_i: Vec<f64>,
    pub phi_i: Vec<f64>,
    pub theta_o: Vec<f64>,
    pub phi_o: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GridInput {
    pub theta_i: Axis,
    pub phi_i: Axis,
    pub theta_o: Axis,
    pub phi_o: Axis,
}

#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct IsotropicGridInput {
    pub theta_i: Axis,
    pub theta_o: Axis,
    pub phi_d: Axis,
}

#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RusinkiewiczInput {
    pub theta_h: Axis,
    pub theta_d: Axis,
    pub phi_d: Axis,
}

#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MerlInput {}

/// The `directions` object of a request: exactly one kind.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum DirectionsInput {
    Pairs(PairsInput),
    AnglePairs(AnglePairsInput),
    Grid(GridInput),
    IsotropicGrid(IsotropicGridInput),
    Rusinkiewicz(RusinkiewiczInput),
    Merl(MerlInput),
}

/// A validated direction set.
#[derive(Clone, Debug, PartialEq)]
pub enum Directions {
    /// Unit vectors (renormalised from the request).
    Pairs {
        wi: Vec<DVec3>,
        wo: Vec<DVec3>,
    },
    AnglePairs(AnglePairsInput),
    Grid(GridInput),
    IsotropicGrid(IsotropicGridInput),
    Rusinkiewicz(RusinkiewiczInput),
    Merl,
}

/// How far from unit length a direction may be before it is refused.
pub const UNIT_TOLERANCE: f64 = 1e-3;

fn unit_vectors(raw: &[[f64; 3]], pointer: &str, errors: &mut Vec<FieldError>) -> Vec<DVec3> {
    let mut out = Vec::with_capacity(raw.len());
    for (i, v) in raw.iter().enumerate() {
        let d = DVec3::from_array(*v);
        let len = d.length();
        if !d.is_finite() {
            errors.push(FieldError::new(
                format!("{pointer}/{i}"),
                "components must be finite",
            ));
        } else if (len - 1.0).abs() > UNIT_TOLERANCE {
            errors.push(FieldError::new(
                format!("{pointer}/{i}"),
                format!("length {len} is not within {UNIT_TOLERANCE} of 1"),
            ));
        }
        if errors.len() >= 20 {
            break;
        }
        out.push(d / len);
    }
    out
}

impl DirectionsInput {
    /// The kind's name, as in the request.
    pub fn kind(&self) -> &'static str {
        match self {
            DirectionsInput::Pairs(_) => "pairs",
            DirectionsInput::AnglePairs(_) => "angle_pairs",
            DirectionsInput::Grid(_) => "grid",
            DirectionsInput::IsotropicGrid(_) => "isotropic_grid",
            DirectionsInput::Rusinkiewicz(_) => "rusinkiewicz",
            DirectionsInput::Merl(_) => "merl",
        }
    }

    /// The number of pairs the set holds, computed without materialising it (saturating, so
    /// a work limit can refuse absurd grids before anything is allocated).
    pub fn count(&self) -> u64 {
        match self {
            DirectionsInput::Pairs(p) => p.wi.len() as u64,
            DirectionsInput::AnglePairs(a) => a.theta_i.len() as u64,
            DirectionsInput::Grid(g) => product(&[&g.theta_i, &g.phi_i, &g.theta_o, &g.phi_o]),
            DirectionsInput::IsotropicGrid(g) => product(&[&g.theta_i, &g.theta_o, &g.phi_d]),
            DirectionsInput::Rusinkiewicz(g) => product(&[&g.theta_h, &g.theta_d, &g.phi_d]),
            DirectionsInput::Merl(_) => merl::LEN as u64,
        }
    }

    /// Validates; pointers are relative to the `directions` object.
    /// [`DirectionsInput::validate`] with the pointers prefixed by `/directions`, as a request
    /// body holds them.
    pub fn validate_in_request(self) -> Result<Directions, Vec<FieldError>> {
        self.validate().map_err(|es| {
            es.into_iter()
                .map(|e| FieldError::new(format!("/directions{}", e.pointer), e.detail))
                .collect()
        })
    }

    pub fn validate(self) -> Result<Directions, Vec<FieldError>> {
        let mut errors = Vec::new();
        let dirs = match self {
            DirectionsInput::Pairs(p) => {
                if p.wi.len() != p.wo.len() {
                    errors.push(FieldError::new(
                        "/pairs/wo",
                        format!("has {} directions but wi has {}", p.wo.len(), p.wi.len()),
                    ));
                }
                if p.wi.is_empty() {
                    errors.push(FieldError::new("/pairs/wi", "must not be empty"));
                }
                let wi = unit_vectors(&p.wi, "/pairs/wi", &mut errors);
                let wo = unit_vectors(&p.wo, "/pairs/wo", &mut errors);
                Directions::Pairs { wi, wo }
            }
            DirectionsInput::AnglePairs(a) => {
                let n = a.theta_i.len();
                if n == 0 {
                    errors.push(FieldError::new("/angle_pairs/theta_i", "must not be empty"));
                }
                for (name, v) in [
                    ("theta_i", &a.theta_i),
                    ("phi_i", &a.phi_i),
                    ("theta_o", &a.theta_o),
                    ("phi_o", &a.phi_o),
                ] {
                    let ptr = format!("/angle_pairs/{name}");
                    if v.len() != n {
                        errors.push(FieldError::new(
                            ptr.clone(),
                            format!("has {} values but theta_i has {n}", v.len()),
                        ));
                    }
                    finite_all(v, &ptr, &mut errors);
                }
                Directions::AnglePairs(a)
            }
            DirectionsInput::Grid(g) => {
                for (name, ax) in [
                    ("theta_i", &g.theta_i),
                    ("phi_i", &g.phi_i),
                    ("theta_o", &g.theta_o),
                    ("phi_o", &g.phi_o),
                ] {
                    ax.validate(&format!("/grid/{name}"), &mut errors);
                }
                Directions::Grid(g)
            }
            DirectionsInput::IsotropicGrid(g) => {
                for (name, ax) in [
                    ("theta_i", &g.theta_i),
                    ("theta_o", &g.theta_o),
                    ("phi_d", &g.phi_d),
                ] {
                    ax.validate(&format!("/isotropic_grid/{name}"), &mut errors);
                }
                Directions::IsotropicGrid(g)
            }
            DirectionsInput::Rusinkiewicz(g) => {
                for (name, ax) in [
                    ("theta_h", &g.theta_h),
                    ("theta_d", &g.theta_d),
                    ("phi_d", &g.phi_d),
                ] {
                    ax.validate(&format!("/rusinkiewicz/{name}"), &mut errors);
                }
                Directions::Rusinkiewicz(g)
            }
            DirectionsInput::Merl(_) => Directions::Merl,
        };
        if errors.is_empty() {
            Ok(dirs)
        } else {
            Err(errors)
        }
    }
}

fn product(axes: &[&Axis]) -> u64 {
    axes.iter().fold(1u64, |n, a| n.saturating_mul(a.len()))
}

/// The direction pair used for bins and pairs that have no valid sample: below the horizon,
/// so the evaluation gives 0.
const BELOW: DVec3 = DVec3::new(0.0, 0.0, -1.0);

impl Directions {
    pub fn len(&self) -> usize {
        match self {
            Directions::Pairs { wi, .. } => wi.len(),
            Directions::AnglePairs(a) => a.theta_i.len(),
            Directions::Merl => merl::LEN,
            _ => self.shape().iter().product(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The table shape without the channel axis.
    pub fn shape(&self) -> Vec<usize> {
        let l = |a: &Axis| a.len() as usize;
        match self {
            Directions::Pairs { wi, .. } => vec![wi.len()],
            Directions::AnglePairs(a) => vec![a.theta_i.len()],
            Directions::Grid(g) => vec![l(&g.theta_i), l(&g.phi_i), l(&g.theta_o), l(&g.phi_o)],
            Directions::IsotropicGrid(g) => vec![l(&g.theta_i), l(&g.theta_o), l(&g.phi_d)],
            Directions::Rusinkiewicz(g) => vec![l(&g.theta_h), l(&g.theta_d), l(&g.phi_d)],
            Directions::Merl => vec![merl::N_THETA_H, merl::N_THETA_D, merl::N_PHI_D],
        }
    }

    /// The pair at a flat row-major index (last axis fastest).
    pub fn pair(&self, index: usize) -> (DVec3, DVec3) {
        match self {
            Directions::Pairs { wi, wo } => (wi[index], wo[index]),
            Directions::AnglePairs(a) => (
                from_angles(a.theta_i[index], a.phi_i[index]),
                from_angles(a.theta_o[index], a.phi_o[index]),
            ),
            Directions::Grid(g) => {
                let (np, nt, npi) = (
                    g.phi_o.len() as usize,
                    g.theta_o.len() as usize,
                    g.phi_i.len() as usize,
                );
                let i_po = index % np;
                let i_to = (index / np) % nt;
                let i_pi = (index / (np * nt)) % npi;
                let i_ti = index / (np * nt * npi);
                (
                    from_angles(g.theta_i.at(i_ti), g.phi_i.at(i_pi)),
                    from_angles(g.theta_o.at(i_to), g.phi_o.at(i_po)),
                )
            }
            Directions::IsotropicGrid(g) => {
                let (np, nt) = (g.phi_d.len() as usize, g.theta_o.len() as usize);
                let i_pd = index % np;
                let i_to = (index / np) % nt;
                let i_ti = index / (np * nt);
                (
                    from_angles(g.theta_i.at(i_ti), 0.0),
                    from_angles(g.theta_o.at(i_to), g.phi_d.at(i_pd)),
                )
            }
            Directions::Rusinkiewicz(g) => {
                let (np, nd) = (g.phi_d.len() as usize, g.theta_d.len() as usize);
                let i_pd = index % np;
                let i_d = (index / np) % nd;
                let i_h = index / (np * nd);
                half_diff_to_std(g.theta_h.at(i_h), g.theta_d.at(i_d), g.phi_d.at(i_pd))
            }
            Directions::Merl => merl::bin_directions(index).unwrap_or((BELOW, BELOW)),
        }
    }

    /// Fills `wi`/`wo` with the pairs starting at `start`.
    pub fn fill(&self, start: usize, wi: &mut [DVec3], wo: &mut [DVec3]) {
        let n = wi.len().min(wo.len());
        let (wi, wo) = (&mut wi[..n], &mut wo[..n]);
        self.visit(start, n, |k, a, b| (wi[k], wo[k]) = (a, b));
    }

    /// Calls `visit(k, wi, wo)` for the `n` pairs from `start` (k counts from 0), the pairs
    /// of [`Directions::pair`]: the batch driver keeps the ones above the horizon as they come,
    /// without writing the others first.
    #[inline(always)]
    pub fn visit(&self, start: usize, n: usize, mut visit: impl FnMut(usize, DVec3, DVec3)) {
        if let Directions::Merl = self {
            // Same pairs as `pair`, from per-axis sin/cos tables (no trigonometry per bin).
            return merl::visit_bins(start, n, |k, pair| {
                let (a, b) = pair.unwrap_or((BELOW, BELOW));
                visit(k, a, b)
            });
        }
        for k in 0..n {
            let (a, b) = self.pair(start + k);
            visit(k, a, b);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_nodes_include_both_ends() {
        let a = Axis::Range {
            start: 0.0,
            stop: 1.0,
            count: 5,
        };
        let v: Vec<f64> = (0..5).map(|i| a.at(i)).collect();
        assert_eq!(v, [0.0, 0.25, 0.5, 0.75, 1.0]);
        let one = Axis::Range {
            start: 0.3,
            stop: 9.0,
            count: 1,
        };
        assert_eq!(one.at(0), 0.3);
    }

    #[test]
    #[allow(clippy::identity_op)] // the index is written out as i_ti·6 + i_to·2 + i_po
    fn grid_is_row_major_last_axis_fastest() {
        let ax = |v: &[f64]| Axis::Values { values: v.to_vec() };
        let g = Directions::Grid(GridInput {
            theta_i: ax(&[0.1, 0.2]),
            phi_i: ax(&[0.0]),
            theta_o: ax(&[0.3, 0.4, 0.5]),
            phi_o: ax(&[1.0, 2.0]),
        });
        assert_eq!(g.shape(), [2, 1, 3, 2]);
        let (wi, wo) = g.pair(6 + 2 * 2 + 1);
        assert!((wi - from_angles(0.2, 0.0)).length() < 1e-15);
        assert!((wo - from_angles(0.5, 2.0)).length() < 1e-15);
    }

    #[test]
    fn merl_fill_equals_pair_bit_for_bit() {
        let n = merl::LEN;
        let mut wi = vec![DVec3::ZERO; 4096];
        let mut wo = vec![DVec3::ZERO; 4096];
        let mut start = 0;
        while start < n {
            let len = 4096.min(n - start);
            Directions::Merl.fill(start, &mut wi[..len], &mut wo[..len]);
            for k in 0..len {
                let (a, b) = Directions::Merl.pair(start + k);
                assert!(
                    a.to_array().map(f64::to_bits) == wi[k].to_array().map(f64::to_bits)
                        && b.to_array().map(f64::to_bits) == wo[k].to_array().map(f64::to_bits),
                    "bin {}",
                    start + k
                );
            }
            start += len;
        }
    }

    #[test]
    fn pairs_are_checked_and_renormalised() {
        let bad = DirectionsInput::Pairs(PairsInput {
            wi: vec![[0.0, 0.0, 1.0005], [0.0, 0.0, 0.0]],
            wo: vec![[0.0, 0.0, 1.0]],
        })
        .validate()
        .unwrap_err();
        let ptrs: Vec<&str> = bad.iter().map(|e| e.pointer.as_str()).collect();
        assert_eq!(ptrs, ["/pairs/wo", "/pairs/wi/1"]);
        let ok = DirectionsInput::Pairs(PairsInput {
            wi: vec![[0.0, 0.0, 1.0005]],
            wo: vec![[0.6, 0.0, 0.8]],
        })
        .validate()
        .unwrap();
        assert!((ok.pair(0).0.length() - 1.0).abs() < 1e-15);
    }
}
