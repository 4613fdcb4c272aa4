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
use crate::model::{Component, Components};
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

/// Blocks of pairs for a value diffuse + amp·s with one scalar s per pair: `block` gets a
/// block's directions and fills `s` (it may compute all [`BLOCK`] slots, a constant trip
/// count; only the block's own pairs are written out). The channels are applied last, while
/// copying out.
#[inline(always)]
pub(crate) fn per_block<F>(
    wi: &[DVec3],
    wo: &[DVec3],
    out: &mut [[f32; 3]],
    diffuse: [f32; 3],
    amp: [f32; 3],
    mut block: F,
) where
    F: FnMut(&[DVec3], &[DVec3], &mut [f32; BLOCK]),
{
    if diffuse_only(wi, wo, out, diffuse, amp) {
        return;
    }
    let mut s = [0.0f32; BLOCK];
    for (wi, wo, out) in blocks(wi, wo, out) {
        block(wi, wo, &mut s);
        for (o, s) in out.iter_mut().zip(&s) {
            *o = row(diffuse, amp, *s);
        }
    }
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
