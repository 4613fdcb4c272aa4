//! The fitted SGD shadowing term of Bagher, Soler, Holzschuch 2012 (`docs/models/bagher_sgd.md`,
//! "shadowing = fitted"): G1(θ) = 1 for θ ≤ θ0, else clamp(1 − λ·expm1(c (θ − θ0)^k), 0, 1),
//! with θ the polar angle of wi or wo. The exponent is formed in logs so that neither c nor
//! (θ − θ0)^k is ever formed alone (c reaches 1.6e109 in the fits).

use super::FastG1;
use crate::special::f32_math;
use glam::DVec3;
use std::f64::consts::FRAC_PI_2;

/// Cap on ln of the inner exponent: e^700 is finite in f64, and expm1 of it is ∞ (so G1 → 0).
const LN_INNER_MAX: f64 = 700.0;

#[derive(Clone, Copy, Debug)]
pub struct FittedG1 {
    pub lambda: f64,
    /// ln c (−∞ when c = 0, but then `active` is false).
    pub ln_c: f64,
    pub k: f64,
    pub theta0: f64,
    /// False when λ = 0 or c = 0: G1 ≡ 1.
    pub active: bool,
}

impl FittedG1 {
    pub fn new(lambda: f64, c: f64, k: f64, theta0: f64) -> Self {
        let active = lambda > 0.0 && c > 0.0;
        FittedG1 {
            lambda,
            ln_c: if active { c.ln() } else { 0.0 },
            k,
            theta0,
            active,
        }
    }

    /// θ = atan2(√(x² + y²), z): accurate near the normal, where acos(z) loses digits.
    #[inline]
    pub fn theta_of(w: DVec3) -> f64 {
        (w.x * w.x + w.y * w.y).sqrt().atan2(w.z)
    }

    /// G1 at polar angle θ (radians).
    #[inline]
    pub fn g1(&self, theta: f64) -> f64 {
        if !self.active || theta <= self.theta0 {
            return 1.0;
        }
        let ln_inner = (self.ln_c + self.k * (theta - self.theta0).ln()).min(LN_INNER_MAX);
        (1.0 - self.lambda * ln_inner.exp().exp_m1()).clamp(0.0, 1.0)
    }
}

// ---------------------------------------------------------------------------------------------
// f32 form.

/// Where the fitted G1 falls below this, 1 − λ·expm1(·) has cancelled a digit: those
/// directions take the f64 form (they are the rare near-grazing ones).
const G1_F64_BELOW: f32 = 0.1;
/// k from which the fitted G1 is set to 1 below u = −½ (see [`Pivot`]): there
/// 1 − G1 ≤ 0.9·2^−k ≤ 9e-7.
const STEEP_K: f64 = 20.0;

/// The fitted G1 of one channel, expanded about a pivot angle θc: with u = (θ − θc)/(θc − θ0),
/// c (θ − θ0)^k = E_c (1 + u)^k, E_c = c (θc − θ0)^k. θc is where G1 = 0.1 (clamped to the
/// angles that occur), so where G1 is sensitive k·ln(1 + u) is small and an f32 ln_1p of u
/// (θ − θc formed in f64) keeps the f64 digits of k (θ − θ0) that a sharp fit (large k) needs;
/// above θc G1 < 0.1 and the f64 form is used.
#[derive(Clone, Copy, Debug)]
struct Pivot {
    active: bool,
    steep: bool,
    theta_c: f64,
    theta0: f64,
    inv_w: f32,
    /// ln E_c as an f32 head (in [−60, 88]: below, G1 = 1 to f32) and tail.
    ln_e_c_hi: f32,
    ln_e_c_lo: f32,
    k: f32,
    lambda: f32,
}

impl Pivot {
    fn new(g: &FittedG1) -> Pivot {
        let mut pivot = Pivot {
            active: g.active,
            steep: g.k >= STEEP_K,
            theta_c: FRAC_PI_2,
            theta0: g.theta0,
            inv_w: 0.0,
            ln_e_c_hi: -60.0,
            ln_e_c_lo: 0.0,
            k: g.k as f32,
            lambda: g.lambda as f32,
        };
        if g.active {
            // G1 = 0.1 ⇔ c (θ − θ0)^k = ln(1 + 0.9/λ).
            let ln_target = (0.9 / g.lambda).ln_1p().ln();
            let theta_star = g.theta0 + ((ln_target - g.ln_c) / g.k).exp();
            let theta_c = theta_star.clamp(g.theta0.max(0.0), FRAC_PI_2);
            let w = theta_c - g.theta0;
            pivot.theta_c = theta_c;
            pivot.inv_w = (1.0 / w).min(f32::MAX as f64) as f32;
            let ln_e_c = (g.ln_c + g.k * w.ln()).clamp(-60.0, 88.0);
            pivot.ln_e_c_hi = ln_e_c as f32;
            pivot.ln_e_c_lo = (ln_e_c - pivot.ln_e_c_hi as f64) as f32;
        }
        pivot
    }
}

/// Intervals of [`G1Table32`].
const G1_TABLE_INTERVALS: usize = 1024;
/// G1 below 1 − this is tabulated; closer to 1 it is set to 1.
const G1_TABLE_EPS: f64 = 1e-9;
/// A table is used only if it holds G1 to this relative error at its interval midpoints.
const G1_TABLE_TOL: f64 = 2e-7;
/// 1.5·2^52: adding and subtracting it rounds an f64 of magnitude < 2^51 to an integer.
const ROUND_MAGIC_F64: f64 = 6_755_399_441_055_744.0;

/// The fitted G1 of a steep channel (k ≥ [`STEEP_K`]) as a cubic Hermite table in θ over
/// [θ_lo, θc], where it falls from 1 − [`G1_TABLE_EPS`] to 0.1: in y = k ln(1 + u) that is
/// y ∈ [ln(ε/0.9)-ish, 0] whatever k is, so a fixed node count holds it (checked when
/// built). The position is formed in f64 from θ (a sharp fit needs θ's f64 digits).
#[derive(Clone, Debug)]
struct G1Table32 {
    grid: Grid,
    /// Below this θ, G1 = 1 to within [`G1_TABLE_EPS`] (the start of this fit's window).
    own_lo: f64,
    /// Per interval: G1 = c0 + c1 τ + c2 τ² + c3 τ³, τ ∈ [0, 1] (a fixed size, so the
    /// look-up's clamped index needs no bounds check).
    coeffs: Box<[[f32; 4]; G1_TABLE_INTERVALS]>,
}

/// The θ grid of a [`G1Table32`]: [`G1_TABLE_INTERVALS`] intervals of width h from θ_lo. The
/// channels of a request share one where their windows are alike, so that a direction's
/// interval and τ are found once for the three.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Grid {
    theta_lo: f64,
    inv_h: f64,
    h: f64,
}

impl Grid {
    fn spanning(lo: f64, hi: f64) -> Grid {
        let h = (hi - lo) / G1_TABLE_INTERVALS as f64;
        Grid {
            theta_lo: lo,
            inv_h: 1.0 / h,
            h,
        }
    }
}

/// The window a steep fit's table must hold: [θ_lo, θc], G1 from 1 − [`G1_TABLE_EPS`] to 0.1.
fn table_window(g: &FittedG1, pivot: &Pivot) -> Option<(f64, f64)> {
    if !g.active || !pivot.steep {
        return None;
    }
    let (theta0, theta_c) = (g.theta0, pivot.theta_c);
    let w = theta_c - theta0;
    // λ·E = ε at θ_lo: E = c (θ − θ0)^k.
    let ln_e_lo = (G1_TABLE_EPS / g.lambda).ln();
    let theta_lo = (theta0 + ((ln_e_lo - g.ln_c) / g.k).exp()).max(theta0 + 0.01 * w);
    if theta_lo.is_nan() || theta_lo >= theta_c || w.is_nan() || w <= 0.0 {
        return None;
    }
    Some((theta_lo, theta_c))
}

impl G1Table32 {
    /// The table of one fit with window `window` on `grid` (which covers the window). None
    /// where it would not hold G1 to [`G1_TABLE_TOL`] inside the window (the analytic f32 form
    /// is used then). Intervals outside the window are never read (those directions are 1 or
    /// take the f64 form).
    fn new(g: &FittedG1, window: (f64, f64), grid: Grid) -> Option<G1Table32> {
        let (own_lo, theta_c) = window;
        let (theta0, k, h) = (g.theta0, g.k, grid.h);
        let g1 = |theta: f64| -> (f64, f64) {
            if theta <= theta0 {
                return (1.0, 0.0);
            }
            // G1 and dG1/dθ (unclamped: inside the window G1 ∈ [0.1, 1]).
            let ln_e = g.ln_c + k * (theta - theta0).ln();
            let e = ln_e.exp();
            (
                1.0 - g.lambda * e.exp_m1(),
                -g.lambda * e.exp() * e * k / (theta - theta0),
            )
        };
        let at = |i: usize| grid.theta_lo + i as f64 * h;
        let mut coeffs = Box::new([[0.0f32; 4]; G1_TABLE_INTERVALS]);
        // G1 and its slope at the interval's left node: the right node's of the one before
        // where that was built.
        let mut left: Option<(usize, (f64, f64))> = None;
        for (i, coeff) in coeffs.iter_mut().enumerate() {
            if at(i + 1) < own_lo || at(i) > theta_c {
                continue;
            }
            let (y0, s0) = match left {
                Some((node, v)) if node == i => v,
                _ => g1(at(i)),
            };
            let (y1, s1) = g1(at(i + 1));
            left = Some((i + 1, (y1, s1)));
            let (d0, d1) = (s0 * h, s1 * h);
            let c = [
                y0,
                d0,
                3.0 * (y1 - y0) - 2.0 * d0 - d1,
                2.0 * (y0 - y1) + d0 + d1,
            ];
            let c32 = c.map(|v| v as f32);
            for tau in [0.25f32, 0.5, 0.75] {
                let theta = grid.theta_lo + (i as f64 + tau as f64) * h;
                if theta < own_lo || theta > theta_c {
                    continue;
                }
                let want = g.g1(theta);
                let got = c32[0] + tau * (c32[1] + tau * (c32[2] + tau * c32[3]));
                let err = ((got as f64 - want) / want).abs();
                if err.is_nan() || err > G1_TABLE_TOL {
                    return None;
                }
            }
            *coeff = c32;
        }
        Some(G1Table32 {
            grid,
            own_lo,
            coeffs,
        })
    }
}

/// tan(π/8): above it atan(v) is taken as π/4 + atan((v − 1)/(v + 1)).
const TAN_PI_8: f64 = 0.414_213_562_373_095_03;
/// atan(v) = v + v s P(s), s = v² ≤ tan²(π/8): least-squares fit of this crate on Chebyshev
/// nodes against 40-digit mpmath atan; relative error of the whole form 2.1e-16.
const ATAN_P: [f64; 10] = [
    -0.333_333_333_333_332_5,
    0.199_999_999_999_012_75,
    -0.142_857_142_665_395_06,
    0.111_111_096_629_002_68,
    -0.090_908_533_441_293_42,
    0.076_910_683_614_072_45,
    -0.066_497_438_823_666_85,
    0.057_370_806_292_899_06,
    -0.044_856_558_466_269_89,
    0.022_780_530_526_983_894,
];

/// atan2(y, x) for y ≥ 0, x > 0 in f64 without a libm call (one division, selects), so the
/// direction loop vectorises; within a few 1e-16 of atan2.
#[inline(always)]
fn atan2_first_quadrant(y: f64, x: f64) -> f64 {
    let swap = y > x;
    let (n, d) = if swap { (x, y) } else { (y, x) };
    let big = n > TAN_PI_8 * d;
    let v = if big { n - d } else { n } / if big { n + d } else { d };
    let s = v * v;
    let mut poly = ATAN_P[9];
    for c in ATAN_P[..9].iter().rev() {
        poly = poly * s + c;
    }
    let a = v
        + v * s * poly
        + if big {
            std::f64::consts::FRAC_PI_4
        } else {
            0.0
        };
    if swap {
        FRAC_PI_2 - a
    } else {
        a
    }
}

/// The f32 form of [`FittedG1`] (`fast` paths): about a pivot angle (the f32 form's own
/// expansion, see [`Pivot`]), as a table for steep fits, and the f64 form for the rare
/// directions where G1 < 0.1 (there 1 − λ·expm1(·) has cancelled digits in f32).
#[derive(Clone, Debug)]
pub struct FittedG1F32 {
    fitted: FittedG1,
    pivot: Pivot,
    table: Option<G1Table32>,
}

impl FittedG1F32 {
    /// One fit alone (its table, if any, on a grid of its own window).
    pub fn new(g: &FittedG1) -> Self {
        let pivot = Pivot::new(g);
        let table =
            table_window(g, &pivot).and_then(|w| G1Table32::new(g, w, Grid::spanning(w.0, w.1)));
        FittedG1F32 {
            fitted: *g,
            table,
            pivot,
        }
    }

    /// The three channels of a request: where every tabulated channel's window is at least
    /// half of their union and each table holds on the union's grid, they share it
    /// ([`FastG1::fill_channels`] then locates each direction once); else each alone.
    /// The shared tables are tried first, so that a request builds each table once.
    pub fn for_channels(fits: &[FittedG1; 3]) -> [Self; 3] {
        let pivots = fits.each_ref().map(Pivot::new);
        let alone = || fits.each_ref().map(FittedG1F32::new);
        let windows: Vec<(usize, (f64, f64))> = (0..3)
            .filter_map(|i| Some((i, table_window(&fits[i], &pivots[i])?)))
            .collect();
        if windows.len() < 2 {
            return alone();
        }
        let lo = windows
            .iter()
            .map(|(_, w)| w.0)
            .fold(f64::INFINITY, f64::min);
        let hi = windows
            .iter()
            .map(|(_, w)| w.1)
            .fold(f64::NEG_INFINITY, f64::max);
        if windows.iter().any(|(_, w)| w.1 - w.0 < 0.5 * (hi - lo)) {
            return alone();
        }
        let grid = Grid::spanning(lo, hi);
        let mut shared: [Option<G1Table32>; 3] = [None, None, None];
        for &(i, w) in &windows {
            match G1Table32::new(&fits[i], w, grid) {
                Some(table) => shared[i] = Some(table),
                None => return alone(),
            }
        }
        let mut tables = shared.into_iter();
        std::array::from_fn(|i| FittedG1F32 {
            fitted: fits[i],
            pivot: pivots[i],
            table: tables.next().flatten(),
        })
    }

    /// G1 of an active tabulated channel from the located directions (`idx`, `tau` on its
    /// table's grid): the same values as [`FastG1::fill`].
    #[inline(always)]
    fn fill_located<const N: usize>(
        &self,
        a: &[f64; N],
        idx: &[u32; N],
        tau: &[f32; N],
        g: &mut [f32; N],
    ) {
        if let Some(table) = &self.table {
            fitted_table(&self.pivot, table, a, idx, tau, g);
            self.f64_where_flagged(a, g);
        }
    }

    /// The directions flagged (−1) by the f32 loops: G1 < 0.1 or above the pivot (rare: an
    /// or-reduction first, in vector lanes, so a block without any skips the scan).
    #[inline(always)]
    fn f64_where_flagged<const N: usize>(&self, a: &[f64; N], g: &mut [f32; N]) {
        if !g.iter().fold(false, |any, gj| any | (*gj < 0.0)) {
            return;
        }
        for (gj, theta) in g.iter_mut().zip(a) {
            if *gj < 0.0 {
                *gj = self.fitted.g1(*theta) as f32;
            }
        }
    }
}

impl FastG1 for FittedG1F32 {
    /// θ in f64: a sharp fit (large k) needs its digits.
    type Quantity = f64;

    /// θ = atan2(√(x² + y²), z) (the reference's form).
    #[inline(always)]
    fn direction_quantity(r2: f64, z: f64) -> f64 {
        atan2_first_quadrant(r2.sqrt(), z)
    }

    #[inline(always)]
    fn fill<const N: usize>(&self, a: &[f64; N], g: &mut [f32; N]) {
        let pivot = &self.pivot;
        if !pivot.active {
            g.fill(1.0);
            return;
        }
        if let Some(table) = &self.table {
            let mut idx = [0u32; N];
            let mut tau = [0.0f32; N];
            locate(&table.grid, a, &mut idx, &mut tau);
            fitted_table(pivot, table, a, &idx, &tau, g);
        } else if pivot.steep {
            fitted_loop::<true, N>(pivot, a, g);
        } else {
            fitted_loop::<false, N>(pivot, a, g);
        }
        self.f64_where_flagged(a, g);
    }

    /// Inactive: 1 everywhere. Tabulated: 1 below the table's window (the fill's class
    /// [`AT_ONE`], θ ≤ its lower end); 1e-9 rad inside that, so that the test on cos θ holds
    /// whatever the rounding of the fill's own θ (within a few 1e-16 of atan2).
    fn unit_from_cos(&self) -> Option<f64> {
        if !self.pivot.active {
            return Some(f64::NEG_INFINITY);
        }
        let theta = self.table.as_ref()?.own_lo - 1e-9;
        (theta > 0.0).then(|| theta.cos())
    }

    /// On a shared grid ([`FittedG1F32::for_channels`]) each direction is located once for
    /// the channels tabulated on it; the others are filled alone.
    #[inline(always)]
    fn fill_channels<const N: usize>(
        channels: &[Self; 3],
        live: [bool; 3],
        a: &[f64; N],
        g: &mut [[f32; N]; 3],
    ) {
        let on_grid = |ch: &Self| match &ch.table {
            Some(table) if ch.pivot.active => Some(table.grid),
            _ => None,
        };
        let grids: [Option<Grid>; 3] =
            std::array::from_fn(|c| on_grid(&channels[c]).filter(|_| live[c]));
        let shared = grids.iter().flatten().next().copied();
        let mut idx = [0u32; N];
        let mut tau = [0.0f32; N];
        if let Some(grid) = &shared {
            locate(grid, a, &mut idx, &mut tau);
        }
        for c in (0..3).filter(|&c| live[c]) {
            if grids[c].is_some() && grids[c] == shared {
                channels[c].fill_located(a, &idx, &tau, &mut g[c]);
            } else {
                channels[c].fill(a, &mut g[c]);
            }
        }
    }
}

/// Where a direction falls for [`fitted_table`] and [`fitted_loop`], as an f32 so that the
/// last loop runs in f32 lanes: G1 = 1 there, the f32 form, or the f64 form.
const AT_ONE: f32 = 1.0;
const IN_F32: f32 = 0.0;
const IN_F64: f32 = -1.0;

/// [`AT_ONE`] where `at_one`, else [`IN_F64`] where `in_f64`, else [`IN_F32`], as arithmetic on
/// the two masks (a select chain from f64 compares to f32 values is left scalar).
const _: () = assert!(IN_F32 == 0.0);
#[inline(always)]
fn class_of(at_one: bool, in_f64: bool) -> f32 {
    f32::from(u8::from(at_one)) * AT_ONE + f32::from(u8::from(!at_one & in_f64)) * IN_F64
}

/// The last step of both f32 forms: 1, the f32 value (at most 1), or −1 where the f64 form
/// must be used (flagged, G1 < 0.1 or NaN).
#[inline(always)]
fn settle(class: f32, g32: f32) -> f32 {
    if class > 0.0 {
        1.0
    } else if class < 0.0 || g32.is_nan() || g32 < G1_F64_BELOW {
        -1.0
    } else {
        g32.min(1.0)
    }
}

/// Each direction's interval on `grid` and τ in it, in f64 lanes: floor as round(pos − ½) (at
/// an exact node either neighbour interval gives the same value).
#[inline(always)]
fn locate<const N: usize>(grid: &Grid, a: &[f64; N], idx: &mut [u32; N], tau: &mut [f32; N]) {
    let last_f = (G1_TABLE_INTERVALS - 1) as f64;
    for ((ij, tj), &theta) in idx.iter_mut().zip(tau.iter_mut()).zip(a) {
        let pos = ((theta - grid.theta_lo) * grid.inv_h).clamp(0.0, last_f + 1.0);
        let shifted = (pos - 0.5) + ROUND_MAGIC_F64;
        let node = (shifted - ROUND_MAGIC_F64).clamp(0.0, last_f);
        // The clamped node as an integer from the low mantissa bits of node + 1.5·2^52 (an
        // i64 clamp or a saturating conversion has no AVX2 instruction).
        *ij = (node + ROUND_MAGIC_F64).to_bits() as u32;
        *tj = (pos - node) as f32;
    }
}

/// The tabulated fitted G1 of a steep channel at located directions, or −1 where the f64
/// form must be used (above θc, where G1 < 0.1).
#[inline(always)]
fn fitted_table<const N: usize>(
    pv: &Pivot,
    table: &G1Table32,
    a: &[f64; N],
    idx: &[u32; N],
    tau: &[f32; N],
    g: &mut [f32; N],
) {
    let last = G1_TABLE_INTERVALS - 1;
    let mut class = [0.0f32; N];
    // Vectorised in f64: 1 below the window, the f64 form above θc.
    for (cj, &theta) in class.iter_mut().zip(a) {
        *cj = class_of(theta <= table.own_lo, theta > pv.theta_c);
    }
    // Scalar: the look-up.
    for ((gj, &ij), &tj) in g.iter_mut().zip(idx).zip(tau) {
        let c = table.coeffs[(ij as usize).min(last)];
        *gj = c[0] + tj * (c[1] + tj * (c[2] + tj * c[3]));
    }
    // Vectorised in f32.
    for (gj, &cj) in g.iter_mut().zip(&class) {
        *gj = settle(cj, *gj);
    }
}

/// The f32 fitted G1 about the pivot, or −1 where the f64 form must be used. STEEP: k ≥
/// [`STEEP_K`], G1 = 1 below u = −½ (else ln(1 + u) from θ − θ0 there, small k needing its
/// relative digits as θ → θ0).
#[inline(always)]
fn fitted_loop<const STEEP: bool, const N: usize>(pv: &Pivot, a: &[f64; N], g: &mut [f32; N]) {
    // Vectorised in f64: the two differences, rounded once. θ ≤ θ0 exactly when θ − θ0 ≤ 0,
    // which survives the rounding (a nonzero difference of angles is far above f32's range).
    let mut d1 = [0.0f32; N];
    let mut d0 = [0.0f32; N];
    for ((d1j, d0j), &theta) in d1.iter_mut().zip(&mut d0).zip(a) {
        *d1j = (theta - pv.theta_c) as f32;
        *d0j = (theta - pv.theta0) as f32;
    }
    // Vectorised in f32.
    for ((gj, &d1), &d0) in g.iter_mut().zip(&d1).zip(&d0) {
        let u = d1 * pv.inv_w;
        let ln_1pu = if STEEP {
            f32_math::ln_1p(u.max(-0.5))
        } else {
            let far = f32_math::ln((d0 * pv.inv_w).max(f32::MIN_POSITIVE));
            if u >= -0.5 {
                f32_math::ln_1p(u.min(0.5))
            } else {
                far
            }
        };
        // E = E_c (1 + u)^k, kept ≥ e^−60 (normal f32s only: subnormals are slow, and
        // λ·e^−60 is invisible next to 1).
        let hi = pv.ln_e_c_hi;
        let lo = (pv.ln_e_c_lo + pv.k * ln_1pu).clamp(-60.0 - hi, 88.0 - hi);
        let inner = f32_math::exp_split(hi, lo);
        let g32 = 1.0 - pv.lambda * f32_math::exp_m1(inner);
        let class = if d0 <= 0.0 || (STEEP && u < -0.5) {
            AT_ONE
        } else if d1 > 0.0 {
            IN_F64
        } else {
            IN_F32
        };
        *gj = settle(class, g32);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atan2_matches_libm() {
        let mut worst: f64 = 0.0;
        for i in 0..=100_000 {
            let theta = FRAC_PI_2 * i as f64 / 100_000.0;
            let (y, x) = (theta.sin(), theta.cos().max(1e-6));
            let want = y.atan2(x);
            worst = worst.max((atan2_first_quadrant(y, x) - want).abs());
        }
        assert!(worst < 1e-15, "atan2 abs error {worst:e}");
    }

    /// The f32 form against the f64 one (the reference) over θ from 0 to 90° at fine steps
    /// near θ0, for gentle, published (k ≈ 24) and very steep (table) fits, θ0 at both signs,
    /// λ from 1e-2 to 1e8 and c from 1e-7 to 1e130: ≤ 1e-6 relative.
    #[test]
    fn f32_matches_f64() {
        let mut worst = 0.0f64;
        for (lambda, c, k, theta0) in [
            (2.7548, 9.46481e-08, 23.8811, -0.303345),
            (2.7548, 9.46481e-08, 0.5, -0.303345),
            (2.7548, 9.46481e-08, 900.0, 0.2),
            (1e8, 4.69e130, 53.4, -0.38),
            (0.0079, 9.5e19, 0.24, 1.4),
            (3.5, 3.7e10, 0.106, -0.16),
            (1e-2, 1.0, 3.0, 0.0),
        ] {
            let f64_form = FittedG1::new(lambda, c, k, theta0);
            let fast = FittedG1F32::new(&f64_form);
            const N: usize = 128;
            for chunk in 0..200 {
                let theta: [f64; N] = std::array::from_fn(|j| {
                    let i = (chunk * N + j) as f64 / (200 * N) as f64;
                    FRAC_PI_2 * i
                });
                let mut g = [0.0f32; N];
                fast.fill(&theta, &mut g);
                for (t, got) in theta.iter().zip(g) {
                    let want = f64_form.g1(*t);
                    if want > 1e-30 {
                        worst = worst.max((f64::from(got) / want - 1.0).abs());
                    } else {
                        assert!(got <= 1e-30, "θ {t}: {got} vs {want}");
                    }
                }
            }
            // The direction quantity is θ.
            let w = DVec3::new(0.6, 0.0, 0.8);
            let theta = FittedG1F32::direction_quantity(w.x * w.x + w.y * w.y, w.z);
            assert!((theta - FittedG1::theta_of(w)).abs() < 1e-15);
        }
        assert!(worst < 1e-6, "worst relative error {worst:e}");
    }

    /// The published fits of the three channels (the model's defaults) share one grid, and
    /// the shared fill matches the f64 form (the reference) as the lone one does: ≤ 1e-6
    /// relative over θ from 0 to 90°; a lone channel's fill gives the same bits.
    #[test]
    fn shared_grid_matches_f64() {
        let fits = [
            FittedG1::new(2.7548, 9.46481e-08, 23.8811, -0.303345),
            FittedG1::new(2.7057, 1.06951e-07, 23.9059, -0.293778),
            FittedG1::new(2.94348, 1.10733e-07, 24.2972, -0.267019),
        ];
        let fast = FittedG1F32::for_channels(&fits);
        let grids: Vec<Grid> = fast
            .iter()
            .filter_map(|f| Some(f.table.as_ref()?.grid))
            .collect();
        assert_eq!(grids.len(), 3, "every default fit is tabulated");
        assert!(grids.iter().all(|g| *g == grids[0]), "one grid: {grids:?}");
        let mut worst = 0.0f64;
        const N: usize = 128;
        for chunk in 0..200 {
            let theta: [f64; N] =
                std::array::from_fn(|j| FRAC_PI_2 * (chunk * N + j) as f64 / (200 * N) as f64);
            let mut g = [[0.0f32; N]; 3];
            FittedG1F32::fill_channels(&fast, [true; 3], &theta, &mut g);
            for (c, fit) in fits.iter().enumerate() {
                let mut alone = [0.0f32; N];
                fast[c].fill(&theta, &mut alone);
                for (j, t) in theta.iter().enumerate() {
                    assert_eq!(g[c][j].to_bits(), alone[j].to_bits(), "ch {c} θ {t}");
                    let want = fit.g1(*t);
                    if want > 1e-30 {
                        worst = worst.max((f64::from(g[c][j]) / want - 1.0).abs());
                    } else {
                        assert!(g[c][j] <= 1e-30, "θ {t}: {} vs {want}", g[c][j]);
                    }
                }
            }
        }
        assert!(worst < 1e-6, "worst relative error {worst:e}");
    }

    /// `unit_from_cos`: every direction at or above the cos θ it gives fills to exactly 1
    /// (the fill's own θ from x² + y² and z, 20,000 directions from there to the normal, the
    /// first ones at the bound itself), for two channels' default fits and two sharper ones
    /// (those the fill tabulates, at least two); a fit the fill leaves untabulated has no
    /// bound, and an inactive one is 1 everywhere.
    #[test]
    fn unit_from_cos_bounds_the_ones() {
        let mut checked = 0;
        for (lambda, c, k, theta0) in [
            (2.7548, 9.46481e-08, 23.8811, -0.303345),
            (2.94348, 1.10733e-07, 24.2972, -0.267019),
            (2.7548, 9.46481e-08, 900.0, 0.2),
            (1e8, 4.69e130, 53.4, -0.38),
        ] {
            let fast = FittedG1F32::new(&FittedG1::new(lambda, c, k, theta0));
            let Some(z_one) = fast.unit_from_cos() else {
                continue;
            };
            // The bound is not trivially low: within 0.2 rad beyond it the fill falls below 1.
            let theta_one = z_one.acos();
            let beyond: [f64; 64] =
                std::array::from_fn(|j| theta_one + 0.2 * (j + 1) as f64 / 64.0);
            let mut g_beyond = [0.0f32; 64];
            fast.fill(&beyond, &mut g_beyond);
            assert!(
                g_beyond.iter().any(|&v| v < 1.0),
                "fit {lambda} {k}: {g_beyond:?}"
            );
            const N: usize = 100;
            for chunk in 0..200 {
                let quantity: [f64; N] = std::array::from_fn(|j| {
                    let theta = theta_one * (1.0 - (chunk * N + j) as f64 / (200 * N) as f64);
                    let (s, z) = theta.sin_cos();
                    FittedG1F32::direction_quantity(s * s, z.max(z_one))
                });
                let mut g = [0.0f32; N];
                fast.fill(&quantity, &mut g);
                assert!(g.iter().all(|&v| v == 1.0), "fit {lambda} {k}: {g:?}");
                checked += N;
            }
        }
        assert!(
            checked >= 40_000,
            "at least two fits with a bound: {checked}"
        );
        // A fit whose fill is analytic (no table) gives no bound; an inactive one gives all.
        let untabulated = FittedG1F32::new(&FittedG1::new(2.7548, 9.46481e-08, 0.5, -0.303345));
        assert!(untabulated.table.is_none() && untabulated.unit_from_cos().is_none());
        let inactive = FittedG1F32::new(&FittedG1::new(0.0, 1.0, 3.0, 0.0));
        assert_eq!(inactive.unit_from_cos(), Some(f64::NEG_INFINITY));
    }
}
