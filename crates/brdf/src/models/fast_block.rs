//! Scaffolding shared by the models' f32 fast paths (`docs/models/README.md` §4, "f32 and sharp
//! lobes"): components turned into per-call constants, the loops over blocks of [`BLOCK`]
//! pairs (a model fills its structure-of-arrays buffers per block), the rows
//! diffuse + amplitude·value written into `out` (the instruction-set dispatch is
//! [`crate::simd`]).
//!
//! Everything here is `#[inline(always)]` and takes the model's per-pair code as a closure by
//! generic parameter, so each model's inner loop is still monomorphised, straight-line and
//! vectorisable (no trait objects, no per-pair branch on a variant or component set).

use super::F32_LOBE_BIAS;
use crate::geometry::merl::RunPairs;
use crate::model::FastBrdf;
use crate::model::{Component, Components};
use crate::simd::{self, Isa};
use crate::special::f32_math;
use glam::DVec3;

/// Pairs per block: a model's SoA buffers (a few KiB) stay in L1.
pub(crate) const BLOCK: usize = 64;

/// `value` when `components` asks for `component`, else zero: formed once per call, so the
/// inner loop multiplies by a constant instead of branching on the component set.
#[inline(always)]
pub(crate) fn gated<T: Default>(components: Components, component: Component, value: T) -> T {
    if components.has(component) {
        value
    } else {
        T::default()
    }
}

/// The row diffuse + amp·s, per channel.
#[inline(always)]
pub(crate) fn row(diffuse: [f32; 3], amp: [f32; 3], s: f32) -> [f32; 3] {
    [
        diffuse[0] + amp[0] * s,
        diffuse[1] + amp[1] * s,
        diffuse[2] + amp[2] * s,
    ]
}

/// A biased lobe e^(x + F32_LOBE_BIAS) (see [`F32_LOBE_BIAS`]) for an exponent x formed in
/// f64, x ∈ [−104, 0], else 0 (NaN included). x + bias is split into an f32 head and tail, so
/// its rounding to f32 (ulp/2 = 3.8e-6 at 100, the whole 1e-5 budget of the lobes) never
/// enters: the exponential's reduction takes the head exactly (see [`f32_math::exp_split`]).
#[inline(always)]
pub(crate) fn lobe_exp(x: f64) -> f32 {
    // Clamped (NaN and −∞ too) so that exp_split's integer steps stay in range where the
    // result is selected away.
    let biased = (x + f64::from(F32_LOBE_BIAS)).max(-200.0);
    let hi = biased as f32;
    let lo = (biased - f64::from(hi)) as f32;
    let v = f32_math::exp_split(hi, lo);
    if x >= -104.0 {
        v
    } else {
        0.0
    }
}

/// When no lobe was asked for (or its amplitude is 0), the rows are the constant diffuse
/// term: written without evaluating the lobe, so a diffuse-only request costs a fill.
/// diffuse + 0·s equals diffuse exactly for the finite s every lobe gives.
#[inline(always)]
fn diffuse_only(
    wi: &[DVec3],
    wo: &[DVec3],
    out: &mut [[f32; 3]],
    diffuse: [f32; 3],
    amp: [f32; 3],
) -> bool {
    if amp != [0.0; 3] {
        return false;
    }
    let n = wi.len().min(wo.len()).min(out.len());
    out[..n].fill(diffuse);
    true
}

/// The three slices, cut to a common length, in blocks of [`BLOCK`] pairs (the last one
/// shorter).
#[inline(always)]
pub(crate) fn blocks<'a>(
    wi: &'a [DVec3],
    wo: &'a [DVec3],
    out: &'a mut [[f32; 3]],
) -> impl Iterator<Item = (&'a [DVec3], &'a [DVec3], &'a mut [[f32; 3]])> {
    let n = wi.len().min(wo.len()).min(out.len());
    wi[..n]
        .chunks(BLOCK)
        .zip(wo[..n].chunks(BLOCK))
        .zip(out[..n].chunks_mut(BLOCK))
        .map(|((wi, wo), out)| (wi, wo, out))
}

/// A model's per-block lobe for [`per_block_lobe`]: a type rather than a closure where the
/// model's loop runs through [`crate::simd::dispatch`]. `#[inline(always)]` applies to a
/// method but not to a closure, and only code inlined into the dispatch takes its instruction
/// set (a closure left out of line is compiled for the baseline).
pub(crate) trait LobeBlock {
    /// Fills `s` for a block's directions (it may compute all [`BLOCK`] slots, a constant
    /// trip count; only the block's own pairs are written out).
    fn fill(&mut self, wi: &[DVec3], wo: &[DVec3], s: &mut [f32; BLOCK]);
}

/// A closure as a [`LobeBlock`].
struct ClosureLobe<F>(F);

impl<F: FnMut(&[DVec3], &[DVec3], &mut [f32; BLOCK])> LobeBlock for ClosureLobe<F> {
    #[inline(always)]
    fn fill(&mut self, wi: &[DVec3], wo: &[DVec3], s: &mut [f32; BLOCK]) {
        (self.0)(wi, wo, s)
    }
}

/// Blocks of pairs for a value diffuse + amp·s with one scalar s per pair, s from `block`.
/// The channels are applied last, while copying out.
#[inline(always)]
pub(crate) fn per_block_lobe(
    wi: &[DVec3],
    wo: &[DVec3],
    out: &mut [[f32; 3]],
    diffuse: [f32; 3],
    amp: [f32; 3],
    mut block: impl LobeBlock,
) {
    if diffuse_only(wi, wo, out, diffuse, amp) {
        return;
    }
    let mut s = [0.0f32; BLOCK];
    for (wi, wo, out) in blocks(wi, wo, out) {
        block.fill(wi, wo, &mut s);
        for (o, s) in out.iter_mut().zip(&s) {
            *o = row(diffuse, amp, *s);
        }
    }
}

/// [`per_block_lobe`] with the lobe as a closure (for loops that are not dispatched).
#[inline(always)]
pub(crate) fn per_block<F>(
    wi: &[DVec3],
    wo: &[DVec3],
    out: &mut [[f32; 3]],
    diffuse: [f32; 3],
    amp: [f32; 3],
    block: F,
) where
    F: FnMut(&[DVec3], &[DVec3], &mut [f32; BLOCK]),
{
    per_block_lobe(wi, wo, out, diffuse, amp, ClosureLobe(block));
}

/// Writes diffuse + spec[ch][k] into the rows of one block (a model with per-channel SoA
/// results).
#[inline(always)]
pub(crate) fn write_rows(out: &mut [[f32; 3]], diffuse: [f32; 3], spec: &[[f32; BLOCK]; 3]) {
    for (k, o) in out.iter_mut().enumerate() {
        *o = [
            diffuse[0] + spec[0][k],
            diffuse[1] + spec[1][k],
            diffuse[2] + spec[2][k],
        ];
    }
}

/// A model whose whole f32 path is one body run through [`simd::dispatch`] with the
/// instruction set it chose at `prepare`; it gets its [`FastBrdf`] from this. `fast_body` must
/// be `#[inline(always)]` (and reach its loops only through inlined code, no closures), so
/// that the dispatch's instruction set reaches them.
pub(crate) trait DispatchedFast: Send + Sync {
    fn isa(&self) -> Isa;

    fn fast_body(&self, wi: &[DVec3], wo: &[DVec3], components: Components, out: &mut [[f32; 3]]);

    /// [`Self::fast_body`] where only `channel` of each row need be right
    /// ([`FastBrdf::eval_batch_f32_channel`]); the default computes all three. Also
    /// `#[inline(always)]` where overridden.
    #[inline(always)]
    fn fast_channel_body(
        &self,
        wi: &[DVec3],
        wo: &[DVec3],
        components: Components,
        channel: usize,
        out: &mut [[f32; 3]],
    ) {
        let _ = channel;
        self.fast_body(wi, wo, components, out);
    }

    /// [`FastBrdf::warm_up`]; by default nothing.
    fn warm_up(&self) {}

    /// Whether [`Self::run_for`] is implemented ([`FastBrdf::takes_runs`]).
    const TAKES_RUNS: bool = false;

    /// [`FastBrdf::eval_run_f32`]: where implemented, its body run through
    /// [`simd::dispatch`] with [`Self::isa`] (and whatever it keeps per thread borrowed
    /// outside the dispatch, so that the body stays inlined there); by default nothing.
    fn run_for(&self, run: RunPairs<'_>, components: Components, out: &mut [[f32; 3]]) {
        let _ = (run, components, out);
    }

    /// The body built for `isa`.
    fn fast_for(
        &self,
        isa: Isa,
        wi: &[DVec3],
        wo: &[DVec3],
        components: Components,
        out: &mut [[f32; 3]],
    ) {
        simd::dispatch(
            isa,
            #[inline(always)]
            || self.fast_body(wi, wo, components, out),
        );
    }
}

impl<T: DispatchedFast> FastBrdf for T {
    fn eval_batch_f32(
        &self,
        wi: &[DVec3],
        wo: &[DVec3],
        components: Components,
        out: &mut [[f32; 3]],
    ) {
        self.fast_for(self.isa(), wi, wo, components, out);
    }

    fn eval_batch_f32_channel(
        &self,
        wi: &[DVec3],
        wo: &[DVec3],
        components: Components,
        channel: usize,
        out: &mut [[f32; 3]],
    ) {
        simd::dispatch(
            self.isa(),
            #[inline(always)]
            || self.fast_channel_body(wi, wo, components, channel, out),
        );
    }

    fn warm_up(&self) {
        DispatchedFast::warm_up(self);
    }

    fn takes_runs(&self) -> bool {
        Self::TAKES_RUNS
    }

    fn eval_run_f32(&self, run: RunPairs<'_>, components: Components, out: &mut [[f32; 3]]) {
        self.run_for(run, components, out);
    }
}

/// The scale of a run form's per-run amplitude (a product of factors that depend on θh and θd
/// alone, formed in f64): the row is ((amplitude·scale)·q)·(1/scale) in f32 for the per-pair
/// factor q, so that an amplitude below f32's range (a sharp lobe's far tail) still meets a
/// large q (up to ~1e12 at the cosine floor). An amplitude still below f32's range when
/// scaled (< 3e-48) gives a value below 1e-35, under the `fast` contract's floor; a scaled
/// product stays below ~1e35 for every catalogue range.
pub(crate) const RUN_AMP_SCALE: f32 = (1u64 << 32) as f32;

/// A per-run amplitude, scaled by [`RUN_AMP_SCALE`] and rounded once to f32.
#[inline(always)]
pub(crate) fn run_amplitude(amplitude: f64) -> f32 {
    (amplitude * f64::from(RUN_AMP_SCALE)) as f32
}

/// diffuse + amplitude·q for an amplitude from [`run_amplitude`].
#[inline(always)]
pub(crate) fn run_value(diffuse: f32, scaled_amp: f32, q: f32) -> f32 {
    diffuse + (scaled_amp * q) * RUN_AMP_SCALE.recip()
}

/// [`run_value`] of each channel with one q.
#[inline(always)]
pub(crate) fn run_row(diffuse: [f32; 3], scaled_amp: [f32; 3], q: f32) -> [f32; 3] {
    std::array::from_fn(|ch| run_value(diffuse[ch], scaled_amp[ch], q))
}

/// For the kernel tests of a [`DispatchedFast`] model: [`check_kernel`] over labelled prepared
/// parameter sets, for each instruction set this CPU runs.
#[cfg(test)]
pub(crate) fn check_dispatched<P: DispatchedFast + crate::model::Brdf>(
    name: &str,
    components: Components,
    sets: &[(String, P)],
) {
    let mut worst = 0.0f64;
    simd::for_each_isa(name, |isa| {
        for (label, brdf) in sets {
            let run = |isa, wi: &[DVec3], wo: &[DVec3], out: &mut [[f32; 3]]| {
                brdf.fast_for(isa, wi, wo, components, out)
            };
            worst = worst.max(check_kernel(label, isa, brdf, components, &run));
        }
    });
    eprintln!("{name}: baseline worst relative error {worst:e}");
}

/// For the models' kernel tests: direction pairs (floored at the cosine floor) from normal
/// incidence to grazing, every fourth near the retro direction and every fourth near the
/// mirror direction, where the sharp lobes live.
#[cfg(test)]
pub(crate) fn test_pairs(n: usize) -> (Vec<DVec3>, Vec<DVec3>) {
    use std::f64::consts::FRAC_PI_2;
    let (mut wi, mut wo) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 0..n {
        let x = k as f64;
        let a = crate::geometry::from_angles((x * 0.61803).rem_euclid(FRAC_PI_2), x * 0.37);
        let b = crate::geometry::from_angles((x * 0.41421).rem_euclid(FRAC_PI_2), -x * 0.91);
        let a = DVec3::new(a.x, a.y, a.z.max(1e-6));
        wi.push(a);
        wo.push(match k % 4 {
            0 => (a + 0.01 * b).normalize(),
            1 => (DVec3::new(-a.x, -a.y, a.z) + 0.003 * b).normalize(),
            _ => DVec3::new(b.x, b.y, b.z.max(1e-6)),
        });
    }
    (wi, wo)
}

/// One request's f32 kernel built for an instruction set (for [`check_kernel`]).
#[cfg(test)]
pub(crate) type KernelRun<'a> = dyn Fn(crate::simd::Isa, &[DVec3], &[DVec3], &mut [[f32; 3]]) + 'a;

/// For the models' kernel tests, one request's f32 kernel `run` built for `isa`: the baseline
/// build against the f64 reference path (`Brdf::eval_batch`, the model's independent scalar
/// form) to 1e-5 relative wherever the reference exceeds 1e-30; any other build against the
/// baseline bit for bit (same operations in the same order, only the vector width differs).
/// Returns the worst relative error of the baseline (0 for other builds).
#[cfg(test)]
pub(crate) fn check_kernel(
    label: &str,
    isa: crate::simd::Isa,
    reference: &dyn crate::model::Brdf,
    components: Components,
    run: &KernelRun,
) -> f64 {
    use crate::simd::Isa;
    let (wi, wo) = test_pairs(1000);
    let n = wi.len();
    let mut base = vec![[0.0f32; 3]; n];
    run(Isa::BASELINE, &wi, &wo, &mut base);
    if isa == Isa::BASELINE {
        let mut want = vec![[0.0f64; 3]; n];
        reference.eval_batch(&wi, &wo, components, &mut want);
        let mut worst = 0.0f64;
        for k in 0..n {
            for ch in 0..3 {
                let (got, want) = (f64::from(base[k][ch]), want[k][ch]);
                assert!(got.is_finite(), "{label} pair {k}: {got}");
                if want > 1e-30 {
                    let rel = (got / want - 1.0).abs();
                    assert!(rel <= 1e-5, "{label} pair {k} ch {ch}: {got:e} vs {want:e}");
                    worst = worst.max(rel);
                }
            }
        }
        return worst;
    }
    let mut other = vec![[0.0f32; 3]; n];
    run(isa, &wi, &wo, &mut other);
    for k in 0..n {
        for ch in 0..3 {
            assert_eq!(
                base[k][ch].to_bits(),
                other[k][ch].to_bits(),
                "{label} {} pair {k} ch {ch}",
                isa.name()
            );
        }
    }
    0.0
}
