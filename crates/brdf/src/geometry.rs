//! Direction conversions: spherical angles, Rusinkiewicz half/difference angles and the MERL
//! index mapping (`docs/formats.md` §1).

use glam::DVec3;
use std::f64::consts::{FRAC_PI_2, PI};

/// The cosine floor of `docs/models/README.md` §3: z components are raised to this before any
/// arithmetic, which bounds every 1/cos factor.
pub const COS_MIN: f64 = 1e-6;

/// (sin θ cos φ, sin θ sin φ, cos θ).
pub fn from_angles(theta: f64, phi: f64) -> DVec3 {
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    DVec3::new(st * cp, st * sp, ct)
}

/// (θ, φ) of a unit vector; θ from atan2 so that it keeps its digits near the pole.
pub fn to_angles(v: DVec3) -> (f64, f64) {
    let theta = v.x.hypot(v.y).atan2(v.z);
    (theta, v.y.atan2(v.x))
}

/// The full Rodrigues rotation v cos θ + a(a·v)(1 − cos θ) + (a × v) sin θ, term by term as
/// the MERL reference code forms it, so that bin indices agree with it at bin edges.
fn rodrigues(v: DVec3, axis: DVec3, angle: f64) -> DVec3 {
    let (s, c) = angle.sin_cos();
    rodrigues_sc(v, axis, s, c)
}

/// [`rodrigues`] with the angle's sine and cosine given (so tables can supply them).
#[inline]
fn rodrigues_sc(v: DVec3, axis: DVec3, s: f64, c: f64) -> DVec3 {
    v * c + axis * (axis.dot(v) * (1.0 - c)) + axis.cross(v) * s
}

fn rot_z(v: DVec3, angle: f64) -> DVec3 {
    rodrigues(v, DVec3::Z, angle)
}

fn rot_y(v: DVec3, angle: f64) -> DVec3 {
    rodrigues(v, DVec3::Y, angle)
}

/// Rusinkiewicz half/difference angles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HalfDiff {
    pub theta_h: f64,
    pub phi_h: f64,
    pub theta_d: f64,
    pub phi_d: f64,
}

/// Standard → half/difference, in the reference code's order of operations (the incoming
/// vector is rotated; acos arguments clamped).
pub fn std_to_half_diff(wi: DVec3, wo: DVec3) -> HalfDiff {
    let h = (wi + wo).normalize();
    let theta_h = h.z.clamp(-1.0, 1.0).acos();
    let phi_h = h.y.atan2(h.x);
    let d = rot_y(rot_z(wi, -phi_h), -theta_h);
    let theta_d = d.z.clamp(-1.0, 1.0).acos();
    let phi_d = d.y.atan2(d.x);
    HalfDiff {
        theta_h,
        phi_h,
        theta_d,
        phi_d,
    }
}

/// Half/difference → (wi, wo), with φh = 0: d from (θd, φd), wi = rot_y(d, θh),
/// wo = 2(wi·h)h − wi.
pub fn half_diff_to_std(theta_h: f64, theta_d: f64, phi_d: f64) -> (DVec3, DVec3) {
    pair_from_trig(theta_h.sin_cos(), theta_d.sin_cos(), phi_d.sin_cos())
}

/// [`half_diff_to_std`] from the (sin, cos) of θh, θd and φd. The rotation about y is in
/// closed form, (x c + z s, y, z c − x s), not term by term as in [`rodrigues`]: generated
/// directions need no bit-compatibility with the MERL reference code (only look-ups of given
/// directions do), and this form is a third of the work.
#[inline(always)]
fn pair_from_trig(
    (sin_h, cos_h): (f64, f64),
    (sin_d, cos_d): (f64, f64),
    (sin_phi, cos_phi): (f64, f64),
) -> (DVec3, DVec3) {
    let dx = sin_d * cos_phi;
    let wi = DVec3::new(
        dx * cos_h + cos_d * sin_h,
        sin_d * sin_phi,
        cos_d * cos_h - dx * sin_h,
    );
    // wi·h = cos θd with h = (sin θh, 0, cos θh): wi is d turned by θh, and d·z = cos θd.
    let twice_dot = 2.0 * cos_d;
    let wo = DVec3::new(twice_dot * sin_h - wi.x, -wi.y, twice_dot * cos_h - wi.z);
    (wi, wo)
}

/// The MERL table layout: 90 θh bins, 90 θd bins, 180 φd bins.
pub mod merl {
    use super::*;

    pub const N_THETA_H: usize = 90;
    pub const N_THETA_D: usize = 90;
    pub const N_PHI_D: usize = 180;
    pub const LEN: usize = N_THETA_H * N_THETA_D * N_PHI_D;
    /// Channel scales: a stored value times its scale is the BRDF in 1/sr.
    pub const SCALE: [f64; 3] = [1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0];
    /// Bins whose lower-edge sample has wi_z or wo_z below this are invalid (`docs/formats.md` §1).
    pub const INVALID_Z: f64 = 1e-12;

    /// θh index: non-linear, computed as int(sqrt(θh/(π/2)·90·90)) in that order.
    pub fn theta_h_index(theta_h: f64) -> usize {
        if theta_h <= 0.0 {
            return 0;
        }
        let i = (theta_h / FRAC_PI_2 * 90.0 * 90.0).sqrt() as i64;
        i.clamp(0, 89) as usize
    }

    pub fn theta_d_index(theta_d: f64) -> usize {
        ((theta_d / FRAC_PI_2 * 90.0) as i64).clamp(0, 89) as usize
    }

    /// φd index, folding negative φd by π (reciprocity).
    pub fn phi_d_index(phi_d: f64) -> usize {
        let p = if phi_d < 0.0 { phi_d + PI } else { phi_d };
        ((p / PI * 180.0) as i64).clamp(0, 179) as usize
    }

    /// C-order flat index, φd fastest.
    pub fn flat(i_h: usize, i_d: usize, i_phi: usize) -> usize {
        i_phi + N_PHI_D * i_d + N_PHI_D * N_THETA_D * i_h
    }

    /// (i_h, i_d, i_φ) of a flat index.
    pub fn unflat(ind: usize) -> (usize, usize, usize) {
        (
            ind / (N_PHI_D * N_THETA_D),
            (ind / N_PHI_D) % N_THETA_D,
            ind % N_PHI_D,
        )
    }

    /// The bin of a direction pair.
    pub fn index_of(wi: DVec3, wo: DVec3) -> (usize, usize, usize) {
        let hd = std_to_half_diff(wi, wo);
        (
            theta_h_index(hd.theta_h),
            theta_d_index(hd.theta_d),
            phi_d_index(hd.phi_d),
        )
    }

    /// The bin's lower edge (the project's sampling rule `bin_lower_edge`).
    pub fn lower_edge_angles(i_h: usize, i_d: usize, i_phi: usize) -> (f64, f64, f64) {
        let t = i_h as f64 / 90.0;
        (
            t * t * FRAC_PI_2,
            i_d as f64 / 90.0 * FRAC_PI_2,
            i_phi as f64 / 180.0 * PI,
        )
    }

    /// The bin's centre, which maps back to the same bin exactly.
    pub fn center_angles(i_h: usize, i_d: usize, i_phi: usize) -> (f64, f64, f64) {
        let t = (i_h as f64 + 0.5) / 90.0;
        (
            t * t * FRAC_PI_2,
            (i_d as f64 + 0.5) / 90.0 * FRAC_PI_2,
            (i_phi as f64 + 0.5) / 180.0 * PI,
        )
    }

    /// sin and cos of every bin's lower-edge angle, per axis: the table generator needs no
    /// trigonometry per bin.
    struct EdgeTrig {
        theta_h: Vec<(f64, f64)>,
        theta_d: Vec<(f64, f64)>,
        /// sin and cos of φd as two arrays, so that a run reads them in vector lanes.
        sin_phi_d: Vec<f64>,
        cos_phi_d: Vec<f64>,
    }

    fn edge_trig() -> &'static EdgeTrig {
        static TABLES: std::sync::OnceLock<EdgeTrig> = std::sync::OnceLock::new();
        TABLES.get_or_init(|| EdgeTrig {
            theta_h: (0..N_THETA_H)
                .map(|i| lower_edge_angles(i, 0, 0).0.sin_cos())
                .collect(),
            theta_d: (0..N_THETA_D)
                .map(|j| lower_edge_angles(0, j, 0).1.sin_cos())
                .collect(),
            sin_phi_d: (0..N_PHI_D)
                .map(|k| lower_edge_angles(0, 0, k).2.sin())
                .collect(),
            cos_phi_d: (0..N_PHI_D)
                .map(|k| lower_edge_angles(0, 0, k).2.cos())
                .collect(),
        })
    }

    /// The pairs of `wi.len()` consecutive bins from `start`, bit for bit those of
    /// [`bin_directions`] (the same operations, with sines and cosines from per-axis tables);
    /// an invalid bin gets `invalid`.
    pub fn fill_bins(start: usize, wi: &mut [DVec3], wo: &mut [DVec3], invalid: (DVec3, DVec3)) {
        let n = wi.len().min(wo.len());
        let (wi, wo) = (&mut wi[..n], &mut wo[..n]);
        visit_bins(start, n, |k, pair| (wi[k], wo[k]) = pair.unwrap_or(invalid));
    }

    /// Calls `visit(k, pair)` for the `n` consecutive bins from `start` (k counts from 0),
    /// with the pair of [`bin_directions`] bit for bit, or `None` for an invalid bin. Callers
    /// that keep only some pairs use it to write nothing they will not use.
    #[inline(always)]
    pub fn visit_bins(
        start: usize,
        n: usize,
        mut visit: impl FnMut(usize, Option<(DVec3, DVec3)>),
    ) {
        let mut run = Run::default();
        let mut runs = Runs::new(&mut run, start, n, false);
        while let Some((k, run)) = runs.next_run() {
            for j in 0..run.len() {
                let (w_i, w_o) = run.pair(j);
                visit(k + j, run.valid(j).then_some((w_i, w_o)));
            }
        }
    }

    /// The runs of consecutive φd bins (one (θh, θd) each) that make up `n` bins from a
    /// start: each holds the pairs of [`bin_directions`] bit for bit, as arrays of each
    /// direction's z and x² + y² ([`Run`]), invalid bins included (see [`Run::valid`]). A
    /// loop over them needs no closure, so it is compiled with whatever instruction set its
    /// caller has (a closure left out of line is not).
    /// The run is computed into a [`Run`] the caller lends, so that a caller making many
    /// can keep one (its arrays are 5.6 KiB). The sin² arrays are filled only when asked for
    /// (`sin2`): a kernel of constants along a run reads only the cosines, and the fill's
    /// stores are most of the driver's time.
    pub struct Runs<'a> {
        run: &'a mut Run,
        k: usize,
        ind: usize,
        n: usize,
    }

    impl<'a> Runs<'a> {
        pub fn new(run: &'a mut Run, start: usize, n: usize, sin2: bool) -> Runs<'a> {
            run.with_r2 = sin2;
            Runs {
                run,
                k: 0,
                ind: start,
                n,
            }
        }

        /// The next run and the place of its first bin (counting from 0), or None after the
        /// last. The θ terms are loop constants of a run; its arrays are computed
        /// element-wise (so the compiler vectorises it; the same operations per bin, so the
        /// same bits).
        #[inline(always)]
        pub fn next_run(&mut self) -> Option<(usize, &Run)> {
            if self.k >= self.n {
                return None;
            }
            let t = edge_trig();
            let (i_h, i_d, i_phi) = unflat(self.ind);
            let len = (N_PHI_D - i_phi).min(self.n - self.k);
            self.run.compute(
                t.theta_h[i_h],
                t.theta_d[i_d],
                &t.sin_phi_d[i_phi..i_phi + len],
                &t.cos_phi_d[i_phi..i_phi + len],
            );
            self.run.phi_start = i_phi;
            let k = self.k;
            self.k += len;
            self.ind += len;
            Some((k, &*self.run))
        }
    }

    /// The pairs of one run of φd bins, as the polar quantities a kernel of isotropic pieces
    /// reads: each direction's z and x² + y² (kept, not 1 − z², which loses its digits near
    /// the normal). The x and y themselves are stored by nobody: [`Run::pair`] computes them
    /// again from the run's angles, with the same operations as the fill, so the same bits.
    pub struct Run {
        len: usize,
        /// sin and cos of the run's θh and θd (lower edges), which all its bins share.
        pub theta_h: (f64, f64),
        pub theta_d: (f64, f64),
        /// The φd index of its first bin.
        pub phi_start: usize,
        /// sin and cos of each bin's φd.
        sin_phi: &'static [f64],
        cos_phi: &'static [f64],
        pub wi_z: [f64; N_PHI_D],
        pub wo_z: [f64; N_PHI_D],
        /// x² + y² of each wi and wo: sin²θi and sin²θo, when the run was asked for them
        /// ([`Runs::new`]).
        pub wi_r2: [f64; N_PHI_D],
        pub wo_r2: [f64; N_PHI_D],
        with_r2: bool,
        /// The bins with wi_z or wo_z below [`COS_MIN`] (counted as they are filled): with
        /// none, every bin is valid and no direction is floored, which a driver need not check
        /// again.
        pub below: usize,
    }

    impl Default for Run {
        fn default() -> Self {
            Run {
                len: 0,
                theta_h: (0.0, 1.0),
                theta_d: (0.0, 1.0),
                phi_start: 0,
                sin_phi: &[],
                cos_phi: &[],
                wi_z: [0.0; N_PHI_D],
                wo_z: [0.0; N_PHI_D],
                wi_r2: [0.0; N_PHI_D],
                wo_r2: [0.0; N_PHI_D],
                with_r2: false,
                below: 0,
            }
        }
    }

    impl Run {
        /// Bins in the run (the first `len` of each array).
        #[allow(clippy::len_without_is_empty)] // a run is never empty
        pub fn len(&self) -> usize {
            self.len
        }

        /// Whether bin `j` of the run is valid (its sample directions above [`INVALID_Z`]).
        #[inline(always)]
        pub fn valid(&self, j: usize) -> bool {
            (self.wi_z[j] >= INVALID_Z) & (self.wo_z[j] >= INVALID_Z)
        }

        #[inline(always)]
        fn compute(
            &mut self,
            trig_h: (f64, f64),
            trig_d: (f64, f64),
            sin_phi: &'static [f64],
            cos_phi: &'static [f64],
        ) {
            let n = sin_phi.len().min(cos_phi.len()).min(N_PHI_D);
            let (sin_phi, cos_phi) = (&sin_phi[..n], &cos_phi[..n]);
            self.len = n;
            self.theta_h = trig_h;
            self.theta_d = trig_d;
            (self.sin_phi, self.cos_phi) = (sin_phi, cos_phi);
            let (wi_z, wo_z) = (&mut self.wi_z[..n], &mut self.wo_z[..n]);
            let mut below = 0usize;
            let mut count = |a: f64, b: f64| below += usize::from((a < COS_MIN) | (b < COS_MIN));
            if self.with_r2 {
                let (wi_r2, wo_r2) = (&mut self.wi_r2[..n], &mut self.wo_r2[..n]);
                for j in 0..n {
                    let (w_i, w_o) = pair_from_trig(trig_h, trig_d, (sin_phi[j], cos_phi[j]));
                    (wi_z[j], wo_z[j]) = (w_i.z, w_o.z);
                    wi_r2[j] = w_i.x * w_i.x + w_i.y * w_i.y;
                    wo_r2[j] = w_o.x * w_o.x + w_o.y * w_o.y;
                    count(w_i.z, w_o.z);
                }
            } else {
                for j in 0..n {
                    let (w_i, w_o) = pair_from_trig(trig_h, trig_d, (sin_phi[j], cos_phi[j]));
                    (wi_z[j], wo_z[j]) = (w_i.z, w_o.z);
                    count(w_i.z, w_o.z);
                }
            }
            self.below = below;
        }

        /// Bin `j`'s pair, bit for bit the fill's (and [`bin_directions`]').
        #[inline(always)]
        pub fn pair(&self, j: usize) -> (DVec3, DVec3) {
            pair_from_trig(
                self.theta_h,
                self.theta_d,
                (self.sin_phi[j], self.cos_phi[j]),
            )
        }

        /// The run's bins `lo..hi` as a kernel reads them, with the z of wi and wo given
        /// (the run's own, or floored by the caller). Without sin² ([`Runs::new`]) its sin²
        /// arrays are empty: a kernel that reads them anyway fails loudly, never on stale values.
        pub fn pairs<'a>(
            &'a self,
            lo: usize,
            hi: usize,
            wi_z: &'a [f64],
            wo_z: &'a [f64],
        ) -> RunPairs<'a> {
            RunPairs {
                wi_z,
                wo_z,
                wi_r2: if self.with_r2 {
                    &self.wi_r2[lo..hi]
                } else {
                    &[]
                },
                wo_r2: if self.with_r2 {
                    &self.wo_r2[lo..hi]
                } else {
                    &[]
                },
                sin_phi: &self.sin_phi[lo..hi],
                cos_phi: &self.cos_phi[lo..hi],
                theta_h: self.theta_h,
                theta_d: self.theta_d,
                phi_start: self.phi_start + lo,
            }
        }
    }

    /// One run as a kernel reads it ([`crate::model::FastBrdf::eval_run_f32`]): each pair's
    /// z and x² + y² of wi and wo as arrays (z floored by the caller), and the half and
    /// difference angles every pair of the run shares, so that what depends on them alone (a
    /// distribution of θh, a Fresnel factor of θd) is computed once per run. Isotropic pieces
    /// read nothing else; [`RunPairs::pair`] gives the whole vectors.
    #[derive(Clone, Copy)]
    pub struct RunPairs<'a> {
        pub wi_z: &'a [f64],
        pub wo_z: &'a [f64],
        /// x² + y² (sin²θ) of each wi and wo.
        pub wi_r2: &'a [f64],
        pub wo_r2: &'a [f64],
        /// sin and cos of each pair's φd ([`RunPairs::pair`]).
        sin_phi: &'a [f64],
        cos_phi: &'a [f64],
        /// sin and cos of θh and of θd.
        pub theta_h: (f64, f64),
        pub theta_d: (f64, f64),
        /// The φd index of the first pair.
        pub phi_start: usize,
    }

    impl RunPairs<'_> {
        /// Pairs in the run (the shortest array).
        #[allow(clippy::len_without_is_empty)]
        pub fn len(&self) -> usize {
            [self.wi_z, self.wo_z, self.sin_phi, self.cos_phi]
                .iter()
                .map(|c| c.len())
                .min()
                .unwrap_or(0)
        }

        pub fn tan2_theta_h(&self) -> f64 {
            let (s, c) = self.theta_h;
            s * s / (c * c)
        }

        /// cos θd = wi·h = wo·h.
        pub fn cos_theta_d(&self) -> f64 {
            self.theta_d.1
        }

        /// The unnormalised half vector H = wi + wo = 2 cos θd h, h = (sin θh, 0, cos θh).
        pub fn half_vector(&self) -> DVec3 {
            let ((s, c), cd) = (self.theta_h, self.theta_d.1);
            DVec3::new(2.0 * cd * s, 0.0, 2.0 * cd * c)
        }

        /// The pairs whose wo is, up to rounding, another pair's wi mirrored in y, and where
        /// that pair is: bin φd's wo is bin (π − φd)'s wi with y negated (`pair_from_trig`: cos
        /// φd changes sign, sin φd does not), so a function of a direction's z and x² + y²
        /// takes the same value at both and is computed once. For j in the range returned,
        /// pair j's wo is pair `c − j`'s wi, c the second value.
        pub fn mirrored(&self) -> (std::ops::Range<usize>, usize) {
            let n = self.len();
            // j's mirror is c − j, c = N_PHI_D − 2 φ_start; it is in the run for
            // c − n < j ≤ c, and bin φd = 0 has none (π is not a bin).
            let c = N_PHI_D as i64 - 2 * self.phi_start as i64;
            let lo = (c - n as i64 + 1)
                .max(i64::from(self.phi_start == 0))
                .max(0);
            let hi = (c + 1).min(n as i64);
            if hi <= lo {
                return (0..0, 0);
            }
            (lo as usize..hi as usize, c as usize)
        }

        /// Pair `j` as vectors: x and y as the run's fill computes them, z from the arrays
        /// (so floored where the caller floored it).
        #[inline(always)]
        pub fn pair(&self, j: usize) -> (DVec3, DVec3) {
            let (mut wi, mut wo) = pair_from_trig(
                self.theta_h,
                self.theta_d,
                (self.sin_phi[j], self.cos_phi[j]),
            );
            (wi.z, wo.z) = (self.wi_z[j], self.wo_z[j]);
            (wi, wo)
        }
    }

    /// The sample directions of a bin, or `None` when the bin is invalid.
    pub fn bin_directions(ind: usize) -> Option<(DVec3, DVec3)> {
        let (i, j, k) = unflat(ind);
        let (th, td, pd) = lower_edge_angles(i, j, k);
        let (wi, wo) = half_diff_to_std(th, td, pd);
        (wi.z >= INVALID_Z && wo.z >= INVALID_Z).then_some((wi, wo))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn deg(x: f64) -> f64 {
        x.to_radians()
    }

    #[test]
    fn worked_examples_of_formats_md() {
        // (θi, φi, θo, φo) in degrees → (i_h, i_d, i_φ), ind: the table of docs/formats.md §1.
        let cases = [
            ((0.0, 0.0, 0.0, 0.0), (0, 0, 0), 0),
            ((30.0, 0.0, 30.0, 180.0), (0, 30, 90), 5490),
            ((45.0, 0.0, 45.0, 90.0), (56, 29, 90), 912510),
            ((60.0, 20.0, 10.0, 250.0), (49, 33, 15), 799755),
        ];
        for ((ti, pi, to, po), idx, ind) in cases {
            let wi = from_angles(deg(ti), deg(pi));
            let wo = from_angles(deg(to), deg(po));
            let got = merl::index_of(wi, wo);
            assert_eq!(got, idx, "{ti} {pi} {to} {po}");
            assert_eq!(merl::flat(got.0, got.1, got.2), ind);
        }
        // The fourth row's angles, quoted to 10 digits in docs/formats.md §1.
        let hd = std_to_half_diff(
            from_angles(deg(60.0), deg(20.0)),
            from_angles(deg(10.0), deg(250.0)),
        );
        assert!((hd.theta_h.to_degrees() - 27.2901880421).abs() < 1e-9);
        assert!((hd.theta_d.to_degrees() - 33.3439618406).abs() < 1e-9);
        assert!((hd.phi_d.to_degrees() - 15.8781320065).abs() < 1e-9);
    }

    #[test]
    fn bin_centres_round_trip_everywhere() {
        for ind in 0..merl::LEN {
            let (i, j, k) = merl::unflat(ind);
            assert_eq!(merl::flat(i, j, k), ind);
            let (th, td, pd) = merl::center_angles(i, j, k);
            let (wi, wo) = half_diff_to_std(th, td, pd);
            assert_eq!(merl::index_of(wi, wo), (i, j, k), "bin {ind}");
        }
    }

    #[test]
    fn invalid_bin_count_matches_formats_md() {
        // docs/formats.md §1: 346,570 invalid bins and 1,111,430 valid ones.
        let valid = (0..merl::LEN)
            .filter(|&i| merl::bin_directions(i).is_some())
            .count();
        assert_eq!(valid, 1_111_430);
    }

    #[test]
    fn angles_round_trip() {
        for &(t, p) in &[(0.3, 1.2), (1.5, -2.0), (1e-9, 0.5), (0.7, 3.0)] {
            let (t2, p2) = to_angles(from_angles(t, p));
            assert!((t - t2).abs() < 1e-15 && (p - p2).abs() < 1e-14);
        }
        let (wi, wo) = half_diff_to_std(0.4, 0.9, 2.1);
        let hd = std_to_half_diff(wi, wo);
        assert!((hd.theta_h - 0.4).abs() < 1e-14);
        assert!((hd.theta_d - 0.9).abs() < 1e-14);
        assert!((hd.phi_d - 2.1).abs() < 1e-14);
        assert!(hd.phi_h.abs() < 1e-14);
    }

    /// Every run of the layout, cut as chunk boundaries cut them: the fill's arrays are those
    /// of [`merl::bin_directions`]' pairs bit for bit (z, and x² + y² from its x and y), with
    /// and without the sin² arrays, and its count of directions below the floor is a direct
    /// count.
    #[test]
    fn run_arrays_and_counts_are_the_bins() {
        use merl::{Run, Runs, LEN};
        let mut scratch = Run::default();
        let (mut runs_below, mut runs_seen) = (0, 0);
        // Chunks of 2,000 bins (not a multiple of a run), and the whole layout in one.
        for (chunk, sin2) in [(2_000, true), (LEN, false)] {
            let mut start = 0;
            while start < LEN {
                let n = chunk.min(LEN - start);
                let mut runs = Runs::new(&mut scratch, start, n, sin2);
                while let Some((k, run)) = runs.next_run() {
                    let mut below = 0;
                    for j in 0..run.len() {
                        let (i, l, m) = merl::unflat(start + k + j);
                        let (th, td, pd) = merl::lower_edge_angles(i, l, m);
                        let (wi, wo) = half_diff_to_std(th, td, pd);
                        assert_eq!((run.wi_z[j], run.wo_z[j]), (wi.z, wo.z));
                        if sin2 {
                            assert_eq!(run.wi_r2[j], wi.x * wi.x + wi.y * wi.y);
                            assert_eq!(run.wo_r2[j], wo.x * wo.x + wo.y * wo.y);
                        }
                        assert_eq!(run.pair(j), (wi, wo));
                        below += usize::from(wi.z < COS_MIN || wo.z < COS_MIN);
                    }
                    assert_eq!(run.below, below, "run at bin {}", start + k);
                    runs_below += usize::from(below > 0);
                    runs_seen += 1;
                }
                start += n;
            }
        }
        // Both kinds of run are there (the layout's grazing runs and the others).
        assert!(runs_below > 0 && runs_below < runs_seen);
    }

    /// `RunPairs::mirrored`: for runs cut anywhere (as chunk boundaries cut them), every pair
    /// in the range has its wo equal, up to rounding, to the named pair's wi with y negated,
    /// and no pair outside it has its mirror bin (π − φd) in the run.
    #[test]
    fn mirrored_pairs_are_the_mirror_bins() {
        use merl::{flat, Run, Runs, N_PHI_D};
        let mut checked = 0;
        let mut scratch = Run::default();
        for (i_h, i_d) in [(1, 1), (20, 45), (63, 30), (89, 89)] {
            for (first, len) in [
                (0, N_PHI_D),
                (68, N_PHI_D - 68),
                (0, 100),
                (30, 90),
                (91, 1),
            ] {
                let mut runs = Runs::new(&mut scratch, flat(i_h, i_d, first), len, true);
                let (_, run) = runs.next_run().unwrap();
                assert_eq!((run.phi_start, run.len()), (first, len));
                let pairs = run.pairs(0, len, &run.wi_z[..len], &run.wo_z[..len]);
                let (range, c) = pairs.mirrored();
                for j in 0..len {
                    let k = first + j;
                    let mirror_in_run = k > 0 && (first..first + len).contains(&(N_PHI_D - k));
                    assert_eq!(
                        range.contains(&j),
                        mirror_in_run,
                        "{i_h} {i_d} {first} {len} {j}"
                    );
                    if range.contains(&j) {
                        let (_, wo) = pairs.pair(j);
                        let (wi, _) = pairs.pair(c - j);
                        let d = (wo - DVec3::new(wi.x, -wi.y, wi.z)).abs().max_element();
                        assert!(d < 1e-15, "{i_h} {i_d} {first} {len} {j}: {d:e}");
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 500, "{checked}");
    }
}
