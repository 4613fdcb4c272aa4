//! The deterministic stratified subsample the optimiser sees: the valid measurements, in the
//! order sent (θh-major for the MERL layout), cut into `samples` strata of equal count, one
//! measurement drawn uniformly from each with a seeded xorshift generator.

use rand_core::{Rng, SeedableRng};
use rand_xorshift::XorShiftRng;

/// Indices (ascending) into a list of `valid` measurements; all of them when `samples ≥ valid`.
pub fn stratified(valid: usize, samples: usize, seed: u64) -> Vec<usize> {
    if samples >= valid {
        return (0..valid).collect();
    }
    let mut rng = XorShiftRng::seed_from_u64(seed);
    (0..samples)
        .map(|k| {
            let lo = k * valid / samples;
            let hi = ((k + 1) * valid / samples).max(lo + 1);
            // The modulo bias is below (hi − lo)/2⁶⁴: nothing at these sizes.
            lo + (rng.next_u64() % (hi - lo) as u64) as usize
        })
        .collect()
}
