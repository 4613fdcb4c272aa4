//! Bagher et al.'s two-parameter fitted Fresnel term (Bagher, Soler, Holzschuch 2012;
//! `docs/models/bagher_sgd.md`, "Formula"): F(c) = max(0, f0 − f1·c + (1 − f0)(1 − c)⁵) with c =
//! cos θd. It is a fitted shape, not bounded by 1; the clamp removes the negative dip near c = 1
//! that some published fits have.

#[derive(Clone, Copy, Debug)]
pub struct BagherFresnel {
    pub f0: f64,
    pub f1: f64,
}

impl BagherFresnel {
    pub fn new(f0: f64, f1: f64) -> Self {
        BagherFresnel { f0, f1 }
    }

    #[inline]
    pub fn eval(&self, cos_theta_d: f64) -> f64 {
        let m = 1.0 - cos_theta_d;
        let m2 = m * m;
        (self.f0 - self.f1 * cos_theta_d + (1.0 - self.f0) * m2 * m2 * m).max(0.0)
    }
}
