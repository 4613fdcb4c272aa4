//! A measured material in the MERL layout evaluated at any directions (`docs/api.md`, "Measured
//! materials as a model"): the MERL reference lookup (the bin the reference code's
//! `lookup_brdf_val` reads, through [`crate::geometry::merl::index_of`]) or trilinear
//! interpolation in the table's index space. Directions whose value would come from an
//! unmeasured bin are reported, never filled in.

use super::merl_file::MeasuredMaterial;
use crate::directions::{Directions, FieldError};
use crate::geometry::merl::{self, N_PHI_D, N_THETA_D, N_THETA_H};
use crate::geometry::std_to_half_diff;
use crate::params::ParamInput;
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};

/// How a direction pair reads the table.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Interpolation {
    /// The MERL reference code's bin (truncation, φd folded by π), no interpolation.
    #[default]
    Nearest,
    /// Trilinear in the continuous index coordinates (θh through its square-root mapping),
    /// each bin's value placed at its lower edge, the project's sampling rule
    /// `bin_lower_edge`; φd wraps (bin 180 is bin 0 by the π fold).
    Linear,
}

impl Interpolation {
    /// The name requests and answers use.
    pub fn name(self) -> &'static str {
        match self {
            Interpolation::Nearest => "nearest",
            Interpolation::Linear => "linear",
        }
    }

    /// The `params` of `"model": "measured"` (`docs/api.md`): only `interpolation`, `"nearest"`
    /// (the default) or `"linear"`. Pointers are relative to the request (`/params/...`).
    pub fn from_params<'a, I>(params: I) -> Result<Interpolation, Vec<FieldError>>
    where
        I: IntoIterator<Item = (&'a str, &'a ParamInput)>,
    {
        let mut out = Interpolation::default();
        let mut errors = Vec::new();
        for (name, value) in params {
            match (name, value) {
                ("interpolation", ParamInput::Name(n)) if n == "nearest" => {
                    out = Interpolation::Nearest
                }
                ("interpolation", ParamInput::Name(n)) if n == "linear" => {
                    out = Interpolation::Linear
                }
                ("interpolation", _) => errors.push(FieldError::new(
                    "/params/interpolation",
                    "must be \"nearest\" (the MERL reference lookup) or \"linear\" (trilinear in the table's index space)",
                )),
                (other, _) => errors.push(FieldError::new(
                    format!("/params/{other}"),
                    "unknown parameter; a measured material has: interpolation",
                )),
            }
        }
        if errors.is_empty() {
            Ok(out)
        } else {
            Err(errors)
        }
    }
}

/// One looked-up value: the BRDF, or `None` when it would come from an unmeasured bin.
pub type Lookup = Option<[f64; 3]>;

/// Pairs per parallel work unit.
const CHUNK: usize = 4096;

impl MeasuredMaterial {
    /// f(wi, wo) in 1/sr. A pair at or below the horizon gives 0 (as every one-sided model
    /// does, `docs/api.md`); `None` means an unmeasured bin contributes.
    pub fn lookup(&self, wi: DVec3, wo: DVec3, interpolation: Interpolation) -> Lookup {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Some([0.0; 3]);
        }
        match interpolation {
            Interpolation::Nearest => {
                let (i, j, k) = merl::index_of(wi, wo);
                self.bin(merl::flat(i, j, k))
            }
            Interpolation::Linear => self.trilinear(wi, wo),
        }
    }

    fn bin(&self, ind: usize) -> Lookup {
        self.measured[ind].then_some(self.values[ind])
    }

    fn trilinear(&self, wi: DVec3, wo: DVec3) -> Lookup {
        let hd = std_to_half_diff(wi, wo);
        let (i_h, t_h) = axis_cell(
            (hd.theta_h.max(0.0) / FRAC_PI_2 * 90.0 * 90.0).sqrt(),
            N_THETA_H,
        );
        let (i_d, t_d) = axis_cell(hd.theta_d / FRAC_PI_2 * 90.0, N_THETA_D);
        let phi = if hd.phi_d < 0.0 {
            hd.phi_d + PI
        } else {
            hd.phi_d
        };
        let u_phi = (phi / PI * 180.0).clamp(0.0, N_PHI_D as f64);
        let k0 = (u_phi.floor() as usize).min(N_PHI_D - 1);
        let t_phi = (u_phi - k0 as f64).clamp(0.0, 1.0);
        let k1 = (k0 + 1) % N_PHI_D;
        let mut f = [0.0; 3];
        for (a, wa) in [(i_h.0, 1.0 - t_h), (i_h.1, t_h)] {
            for (b, wb) in [(i_d.0, 1.0 - t_d), (i_d.1, t_d)] {
                for (c, wc) in [(k0, 1.0 - t_phi), (k1, t_phi)] {
                    let w = wa * wb * wc;
                    if w == 0.0 {
                        continue;
                    }
                    let v = self.bin(merl::flat(a, b, c))?;
                    for ch in 0..3 {
                        f[ch] += w * v[ch];
                    }
                }
            }
        }
        Some(f)
    }

    /// Evaluates a whole direction set into `out` (`3 · dirs.len()`, channels last, 1/sr,
    /// times cos θi when `cosine_weighted`). Unmeasured pairs get 0 in `out` and their
    /// row-major indices, ascending, in `unmeasured` (cleared first).
    ///
    /// On the MERL layout itself every bin reads its own value, with either interpolation: the
    /// layout's sample directions (the bins' lower edges) would re-index into a neighbouring
    /// bin for 806,710 of them (`docs/formats.md` §1, the bin-edge trap), and the table is what
    /// was asked for.
    pub fn evaluate(
        &self,
        dirs: &Directions,
        interpolation: Interpolation,
        cosine_weighted: bool,
        out: &mut [f64],
        unmeasured: &mut Vec<usize>,
    ) {
        unmeasured.clear();
        let n = dirs.len().min(out.len() / 3);
        let chunks: Vec<Vec<usize>> = out[..3 * n]
            .par_chunks_mut(3 * CHUNK)
            .enumerate()
            .map(|(c, chunk)| {
                let start = c * CHUNK;
                let mut missing = Vec::new();
                for (k, o) in chunk.chunks_exact_mut(3).enumerate() {
                    let (wi, wo) = dirs.pair(start + k);
                    let value = if matches!(dirs, Directions::Merl) {
                        self.bin(start + k)
                    } else {
                        self.lookup(wi, wo, interpolation)
                    };
                    match value {
                        Some(f) => {
                            let w = if cosine_weighted { wi.z.max(0.0) } else { 1.0 };
                            for ch in 0..3 {
                                o[ch] = f[ch] * w;
                            }
                        }
                        None => {
                            o.fill(0.0);
                            missing.push(start + k);
                        }
                    }
                }
                missing
            })
            .collect();
        for m in chunks {
            unmeasured.extend(m);
        }
    }
}

/// The two neighbouring samples along an axis of `n` bins and the weight of the upper one,
/// for a continuous index `u` (samples at integer positions; beyond the last one, constant).
fn axis_cell(u: f64, n: usize) -> ((usize, usize), f64) {
    let u = u.clamp(0.0, (n - 1) as f64);
    let i0 = (u.floor() as usize).min(n - 1);
    let i1 = (i0 + 1).min(n - 1);
    ((i0, i1), if i1 == i0 { 0.0 } else { u - i0 as f64 })
}
