//! Microfacet pieces, combined by the microfacet models (`cook_torrance`, `bagher_sgd`,
//! `low_microfacet`, `guo_retro`): a normal distribution D, a masking-shadowing term G and a
//! Fresnel term F, each in its own file. A better distribution is one new piece.
//!
//! The common form (Walter et al. 2007, eq. 20) is f = F·D·G / (4 cos θi cos θo).
//!
//! Each piece also has an f32 form for the `fast` paths, in the same file as its f64 form:
//! a type holding the per-request f32 constants that implements [`FastDistribution`],
//! [`shadowing::FastShadowing`] or [`fresnel::FastFresnel`]. The models' f32 loops are
//! generic over these types (monomorphised, so the inner loops stay branch-free), much as
//! pbrt-v4 and Mitsuba 3 bundle D and Λ in one distribution type that the Smith forms take.

pub mod abc;
pub mod beckmann;
pub mod beckmann_rational;
pub mod corner_cube;
pub mod fresnel;
pub mod fresnel_bagher;
pub mod gauss_legendre;
pub mod ggx;
pub mod logit_map;
pub mod refraction;
pub mod sgd;
pub mod sgd_fitted_g1;
pub mod sgd_smith;
pub mod shadowing;

use glam::DVec3;

/// The half-vector quantities of one direction pair, formed stably once per pair
/// (`docs/models/cook_torrance.md`, "Stable evaluation").
#[derive(Clone, Copy, Debug)]
pub struct HalfVector {
    /// Unit half vector.
    pub h: DVec3,
    /// tan²θh = (Hx² + Hy²)/Hz² from the unnormalised H, never from (1 − cos²)/cos².
    pub tan2_theta_h: f64,
    /// cos θd = ½(wi·h + wo·h), symmetric in wi and wo so reciprocity survives rounding.
    pub cos_theta_d: f64,
}

impl HalfVector {
    /// For directions above the horizon (z ≥ the cosine floor).
    #[inline]
    pub fn new(wi: DVec3, wo: DVec3) -> HalfVector {
        let big_h = wi + wo;
        let h = big_h.normalize();
        let tan2_theta_h = (big_h.x * big_h.x + big_h.y * big_h.y) / (big_h.z * big_h.z);
        let cos_theta_d = 0.5 * (wi.dot(h) + wo.dot(h));
        HalfVector {
            h,
            tan2_theta_h,
            cos_theta_d,
        }
    }
}

/// tan²θ of a direction from its components.
#[inline]
pub fn tan2_theta(w: DVec3) -> f64 {
    (w.x * w.x + w.y * w.y) / (w.z * w.z)
}

/// An isotropic microfacet normal distribution.
pub trait Distribution: Send + Sync {
    /// D(h) in 1/sr as a function of tan²θh (cos⁴θh = 1/(1 + tan²θh)²).
    fn d(&self, tan2_theta_h: f64) -> f64;

    /// ∫ D cos θh dωh over the upper hemisphere: 1 for a normalised distribution.
    fn projected_area(&self) -> f64 {
        1.0
    }

    /// The inverse CDF of the density D cos θh / projected_area over θh: u ∈ [0, 1) ↦ tan²θh.
    /// Quadrature integrates in u (`docs/formats.md` §4).
    fn sample_tan2(&self, u: f64) -> f64;

    /// The CDF of D cos θh / projected_area at tan²θh (the inverse of `sample_tan2`), where a
    /// closed form exists; quadrature finds panel edges with it (else by bisection).
    fn cdf_tan2(&self, tan2_theta_h: f64) -> Option<f64> {
        let _ = tan2_theta_h;
        None
    }

    /// A cheap smooth monotone map u ↦ (tan²θh, d tan²θh/du) close to `sample_tan2`:
    /// quadrature places its rings with it and weights each by the map's own derivative, an
    /// exact change of variables whatever the map. A distribution whose exact sampler costs a
    /// root search gives an interpolant of it ([`logit_map`]); one with a closed-form inverse
    /// CDF gives that, with its derivative (no D per ring). None: the rings come from
    /// `sample_tan2`, weighted by D.
    fn ring_map(&self, u: f64) -> Option<(f64, f64)> {
        let _ = u;
        None
    }

    /// Whether quadrature covers the tail of the rings (1 − u from 1/8 down to 7.5e-9) with
    /// one panel in ln(1 − u) instead of nine geometric ones in u: fewer rings for the same
    /// accuracy where the ring map is analytic in ln(1 − u) and the tail spans the lobe's far
    /// reach (GGX: θh up to atan(10⁴ α); the default GGX DFG table took 24 % fewer
    /// evaluations). Not for an interpolated map (SGD, ABC: a grid of cubics has knots in
    /// the tail; `bagher_sgd` rows came out at 0.7 of their true errors), nor for Beckmann,
    /// whose tail ends at θh = atan(4.3 α): for a narrow lobe the horizon's edge falls inside
    /// it, and a `guo_retro` row came out at 0.3 of its true error.
    fn log_tail(&self) -> bool {
        false
    }

    /// The inverse of [`Self::ring_map`] where that is Some: the u of a panel edge.
    fn ring_map_inverse(&self, tan2_theta_h: f64) -> Option<f64> {
        let _ = tan2_theta_h;
        None
    }
}

/// Smith's Λ for distributions that have one (Heitz 2014, eq. 72 onwards).
pub trait SmithLambda: Send + Sync {
    /// Λ of a direction with this tan²θ (0 at the normal).
    fn lambda(&self, tan2_theta: f64) -> f64;
}

/// Smith's Λ of one direction in f32 as a quotient `num / den`, so that a Smith form can
/// combine the two directions' Λ with a single division.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LambdaF32 {
    pub num: f32,
    pub den: f32,
}

/// The f32 quantities of one direction pair that the f32 shadowing forms read, each rounded
/// once from f64 (`docs/models/README.md` §4, "f32 and sharp lobes").
#[derive(Clone, Copy, Debug)]
pub struct PairF32 {
    /// cos θi, cos θo (≥ the cosine floor).
    pub cos_i: f32,
    pub cos_o: f32,
    /// x² + y² of wi and wo (read only by the Smith forms).
    pub sin2_i: f32,
    pub sin2_o: f32,
    /// Hz and |H|² of the unnormalised half vector H = wi + wo (read by the V-cavity form).
    pub hz: f32,
    pub len2: f32,
}

/// The f32 form of an isotropic distribution with its Smith Λ (the `fast` paths): a value
/// holding the per-request constants, used as a type parameter of the models' f32 loops.
pub trait FastDistribution: Copy + Send + Sync {
    /// Whether [`FastDistribution::d`] reads the staged value (else a model need not store it).
    const STAGED: bool;

    /// The factor a model folds into its amplitude (in f64, before rounding): e^(−bias) for a
    /// distribution whose [`FastDistribution::d`] is evaluated biased by
    /// [`crate::models::F32_LOBE_BIAS`] so that it stays a normal f32, else 1.
    fn amplitude_scale(&self) -> f64;

    /// Stage 1, in f64 from the unnormalised H: tan²θh = s2/hz2 rounded to f32, and a second
    /// f32 that [`FastDistribution::d`] reads (a distribution that needs a difference formed
    /// in f64, such as an exponent, puts it there; else 0).
    fn stage(&self, s2: f64, hz2: f64) -> (f32, f32);

    /// D / [`FastDistribution::amplitude_scale`] from the two values of [`FastDistribution::stage`].
    fn d(&self, tan2_theta_h: f32, staged: f32) -> f32;

    /// Λ of wi and wo from x² + y² and z of each (the pair shares its divisions).
    fn lambda_pair(&self, sin2_i: f32, z_i: f32, sin2_o: f32, z_o: f32) -> (LambdaF32, LambdaF32);
}

/// The f32 form of a per-direction shadowing term G1 of one channel (the `fast` paths of the
/// SGD model): G1 of a block of directions at once, each given by the f64 quantity G1 depends
/// on (θ, μ = cot θ, ...), so that the fill is a few straight-line loops.
pub trait FastG1: Send + Sync {
    /// The quantity G1 depends on, in the precision its fill needs (f64 where a sharp fit
    /// needs the digits, f32 where the fill can run in f32 lanes throughout).
    type Quantity: Copy + Default;

    /// The quantity of a direction, from x² + y² and z (z ≥ the cosine floor), formed in f64.
    fn direction_quantity(r2: f64, z: f64) -> Self::Quantity;

    /// G1 for each quantity of `quantity`.
    fn fill<const N: usize>(&self, quantity: &[Self::Quantity; N], g1: &mut [f32; N]);

    /// A cos θ at and above which [`FastG1::fill`] gives exactly 1, where the form has such a
    /// range (a fitted fall-off below its onset): directions there need no fill.
    fn unit_from_cos(&self) -> Option<f64> {
        None
    }

    /// G1 of the `live` channels of a three-channel model for each quantity (the others'
    /// rows are left as they are). Each channel alone by default; a form whose channels share
    /// work per direction overrides it, with the same values as [`FastG1::fill`].
    #[inline(always)]
    fn fill_channels<const N: usize>(
        channels: &[Self; 3],
        live: [bool; 3],
        quantity: &[Self::Quantity; N],
        g1: &mut [[f32; N]; 3],
    ) where
        Self: Sized,
    {
        for ((ch, g), _) in channels
            .iter()
            .zip(g1.iter_mut())
            .zip(live)
            .filter(|(_, l)| *l)
        {
            ch.fill(quantity, g);
        }
    }
}

/// A borrowed form fills as the form itself (so that an f32 loop can read tables built
/// elsewhere, e.g. [`sgd_smith::LazyMTable::for_loop`]).
impl<T: FastG1> FastG1 for &T {
    type Quantity = T::Quantity;

    #[inline(always)]
    fn direction_quantity(r2: f64, z: f64) -> Self::Quantity {
        T::direction_quantity(r2, z)
    }

    #[inline(always)]
    fn fill<const N: usize>(&self, quantity: &[Self::Quantity; N], g1: &mut [f32; N]) {
        (**self).fill(quantity, g1);
    }

    fn unit_from_cos(&self) -> Option<f64> {
        (**self).unit_from_cos()
    }
}

/// For the pieces' tests: roughness from 1e-4 to 2 (the catalogues' widest range) × tan²θ from
/// 1e-12 to 1e12 (normal incidence to the cosine floor), in geometric steps.
#[cfg(test)]
pub(crate) fn roughness_tan2_sweep() -> impl Iterator<Item = (f64, f64)> {
    (0..=40).flat_map(|i| {
        let r = 1e-4 * (2e4f64).powf(i as f64 / 40.0);
        (0..=400).map(move |j| (r, 1e-12 * (1e24f64).powf(j as f64 / 400.0)))
    })
}

/// For the pieces' tests: x² + y² and z of a unit direction with this tan²θ.
#[cfg(test)]
pub(crate) fn direction_of_tan2(tan2: f64) -> (f64, f64) {
    let z = 1.0 / (1.0 + tan2).sqrt();
    (tan2 * z * z, z)
}
