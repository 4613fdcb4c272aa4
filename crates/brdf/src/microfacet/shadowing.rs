//! Masking-shadowing terms G: the V-cavity of Torrance–Sparrow (Cook–Torrance 1982) and Smith's
//! height-correlated and separable forms (Heitz 2014, eqs. 99 and 98).

use super::{tan2_theta, FastDistribution, HalfVector, PairF32, SmithLambda};
use glam::DVec3;

/// G = min(1, 2 cos θh min(cos θi, cos θo)/cos θd): symmetric, so reciprocal by construction.
#[inline]
pub fn v_cavity(wi: DVec3, wo: DVec3, hv: &HalfVector) -> f64 {
    (2.0 * hv.h.z * wi.z.min(wo.z) / hv.cos_theta_d).min(1.0)
}

/// For a half vector at polar angle θh and a fixed direction u whose partner is its mirror
/// about h (so cos θd = u·h = c and the partner's cos θ is 2c cos θh − u_z): the values of c at
/// which [`v_cavity`]'s G changes its active term, where the integrand over h has a kink.
/// Candidates are where the two cosines are equal (c = u_z/cos θh) and where each term
/// reaches 1 (2 cos θh u_z/c = 1; 2 cos θh (2c cos θh − u_z)/c = 1); the first is a kink
/// only where the terms are below 1 there (θh > 45°), the other two only where their cosine
/// is the smaller one (θh < 45°). NaN where there is none.
#[inline]
pub fn v_cavity_kinks(cos_theta_h: f64, u_z: f64) -> [f64; 3] {
    let two_cos2 = 2.0 * cos_theta_h * cos_theta_h;
    let two_cos_u = 2.0 * cos_theta_h * u_z;
    if two_cos2 < 1.0 {
        [u_z / cos_theta_h, f64::NAN, f64::NAN]
    } else {
        [f64::NAN, two_cos_u, two_cos_u / (2.0 * two_cos2 - 1.0)]
    }
}

/// Height-correlated Smith G2 = 1/(1 + Λ(wi) + Λ(wo)). The two Λ are summed first so that
/// swapping wi and wo gives the same bits (reciprocity).
#[inline]
pub fn smith_correlated<L: SmithLambda + ?Sized>(lambda: &L, wi: DVec3, wo: DVec3) -> f64 {
    1.0 / (1.0 + (lambda.lambda(tan2_theta(wi)) + lambda.lambda(tan2_theta(wo))))
}

/// Smith G1 = 1/(1 + Λ).
#[inline]
pub fn smith_g1<L: SmithLambda + ?Sized>(lambda: &L, w: DVec3) -> f64 {
    1.0 / (1.0 + lambda.lambda(tan2_theta(w)))
}

/// Separable Smith G1(wi)·G1(wo) (Mitsuba 3, pbrt-v3).
#[inline]
pub fn smith_separable<L: SmithLambda + ?Sized>(lambda: &L, wi: DVec3, wo: DVec3) -> f64 {
    smith_g1(lambda, wi) * smith_g1(lambda, wo)
}

/// The f32 form of a masking-shadowing term (`fast` paths), as a marker type: G/(4 cos θi
/// cos θo) with one division, from the pair's f32 quantities and, for the Smith forms, the
/// distribution's f32 Λ. The result is at most ~1e12; a model multiplies D in last so that D
/// keeps its digits.
pub trait FastShadowing: Copy + Send + Sync {
    /// Whether [`FastShadowing::g_over`] reads `sin2_i`/`sin2_o` (else a model may skip them).
    const USES_SIN2: bool;

    fn g_over<D: FastDistribution>(dist: &D, pair: &PairF32) -> f32;
}

/// [`v_cavity`] in f32.
#[derive(Clone, Copy, Debug)]
pub struct VCavity;

/// [`smith_correlated`] in f32.
#[derive(Clone, Copy, Debug)]
pub struct SmithCorrelated;

/// [`smith_separable`] in f32.
#[derive(Clone, Copy, Debug)]
pub struct SmithSeparable;

impl FastShadowing for VCavity {
    const USES_SIN2: bool = false;

    /// G = min(1, 2 (Hz/|H|) min(cos)/c) with c = |H|/2, i.e. min(|H|², 4 Hz min)/|H|².
    #[inline(always)]
    fn g_over<D: FastDistribution>(_dist: &D, q: &PairF32) -> f32 {
        let (ci, co) = (q.cos_i, q.cos_o);
        (4.0 * q.hz * ci.min(co)).min(q.len2) / (q.len2 * (4.0 * (ci * co)))
    }
}

impl FastShadowing for SmithCorrelated {
    const USES_SIN2: bool = true;

    /// With Λ = n/d per direction: 1/(1 + Λi + Λo) = di do/(di do + (ni do + no di)).
    #[inline(always)]
    fn g_over<D: FastDistribution>(dist: &D, q: &PairF32) -> f32 {
        let (li, lo) = dist.lambda_pair(q.sin2_i, q.cos_i, q.sin2_o, q.cos_o);
        let dd = li.den * lo.den;
        dd / ((dd + (li.num * lo.den + lo.num * li.den)) * (4.0 * (q.cos_i * q.cos_o)))
    }
}

impl FastShadowing for SmithSeparable {
    const USES_SIN2: bool = true;

    /// With Λ = n/d per direction: 1/((1 + Λi)(1 + Λo)) = di do/((di + ni)(do + no)).
    #[inline(always)]
    fn g_over<D: FastDistribution>(dist: &D, q: &PairF32) -> f32 {
        let (li, lo) = dist.lambda_pair(q.sin2_i, q.cos_i, q.sin2_o, q.cos_o);
        let dd = li.den * lo.den;
        dd / (((li.den + li.num) * (lo.den + lo.num)) * (4.0 * (q.cos_i * q.cos_o)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::microfacet::beckmann::{Beckmann, BeckmannF32};
    use crate::microfacet::ggx::{Ggx, GgxF32};

    /// Direction pairs from normal incidence to the cosine floor (θ up to 90° − 1e-6 rad),
    /// at several azimuth differences (mirror, retro, across).
    fn pairs() -> Vec<(DVec3, DVec3)> {
        let thetas: Vec<f64> = (0..=30)
            .map(|i| std::f64::consts::FRAC_PI_2 * (1.0 - (1e-6f64).powf(1.0 - i as f64 / 30.0)))
            .chain([0.0, std::f64::consts::FRAC_PI_2 - 1e-6])
            .collect();
        let mut out = Vec::new();
        for &ti in &thetas {
            for &to in &thetas {
                for phi in [
                    0.0,
                    0.5,
                    std::f64::consts::FRAC_PI_2,
                    3.0,
                    std::f64::consts::PI,
                ] {
                    let wi = crate::geometry::from_angles(ti, 0.0);
                    let wo = crate::geometry::from_angles(to, phi);
                    let floor = |w: DVec3| DVec3::new(w.x, w.y, w.z.max(1e-6));
                    out.push((floor(wi), floor(wo)));
                }
            }
        }
        out
    }

    fn pair_f32(wi: DVec3, wo: DVec3) -> PairF32 {
        let h = wi + wo;
        PairF32 {
            cos_i: wi.z as f32,
            cos_o: wo.z as f32,
            sin2_i: (wi.x * wi.x + wi.y * wi.y) as f32,
            sin2_o: (wo.x * wo.x + wo.y * wo.y) as f32,
            hz: h.z as f32,
            len2: h.length_squared() as f32,
        }
    }

    /// Worst relative error of `G::g_over` against `want`(wi, wo)/(4 cos θi cos θo).
    fn worst<G: FastShadowing, D: FastDistribution>(
        fast: &D,
        want: impl Fn(DVec3, DVec3) -> f64,
    ) -> f64 {
        let mut worst = 0.0f64;
        for (wi, wo) in pairs() {
            let w = want(wi, wo) / (4.0 * (wi.z * wo.z));
            let got = f64::from(G::g_over(fast, &pair_f32(wi, wo)));
            worst = worst.max((got / w - 1.0).abs());
        }
        worst
    }

    /// Each f32 form against its f64 form (the reference), for both distributions from
    /// roughness 1e-4 to 2, down to the cosine floor: ≤ 2e-6 relative (the f32 rounding of the
    /// inputs, Λ's ~2e-7 and a few operations).
    #[test]
    fn f32_forms_match_f64() {
        let mut report = Vec::new();
        for r in [1e-4, 1e-2, 0.3, 1.0, 2.0] {
            let (b, b32) = (Beckmann::new(r), BeckmannF32::new(r));
            let (g, g32) = (Ggx::new(r), GgxF32::new(r));
            let v = |wi: DVec3, wo: DVec3| v_cavity(wi, wo, &HalfVector::new(wi, wo));
            report.push(("v_cavity", r, worst::<VCavity, _>(&g32, v)));
            let sc = |l: &dyn SmithLambda, wi, wo| smith_correlated(l, wi, wo);
            let ss = |l: &dyn SmithLambda, wi, wo| smith_separable(l, wi, wo);
            report.push((
                "beckmann smith",
                r,
                worst::<SmithCorrelated, _>(&b32, |a, c| sc(&b, a, c)),
            ));
            report.push((
                "beckmann separable",
                r,
                worst::<SmithSeparable, _>(&b32, |a, c| ss(&b, a, c)),
            ));
            report.push((
                "ggx smith",
                r,
                worst::<SmithCorrelated, _>(&g32, |a, c| sc(&g, a, c)),
            ));
            report.push((
                "ggx separable",
                r,
                worst::<SmithSeparable, _>(&g32, |a, c| ss(&g, a, c)),
            ));
        }
        // NaN counts as bad.
        let bad: Vec<_> = report
            .iter()
            .filter(|(_, _, e)| e.is_nan() || *e >= 2e-6)
            .collect();
        assert!(bad.is_empty(), "{bad:?}");
    }
}
