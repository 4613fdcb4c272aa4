//! The exact Smith masking term of the Shifted Gamma Distribution (Smith 1967; Heitz 2014,
//! eq. 72; `docs/models/bagher_sgd.md`, "Exact Smith G1"): G1 = μ/(μ + M(μ)), μ = cot θ, with
//!
//! ```text
//! M(μ) = ∫_{μ²}^∞ P22(u) [√(u − μ²) − μ acos(μ/√u)] du = μ·Λ,
//! ```
//!
//! evaluated after u = μ² + α v² as (K/π) e^(−t0) ∫₀^6.5 e^(−v²)(t0 + v²)^(−p)
//! [√α v − μ atan(√α v/μ)] 2α v dv, t0 = α + μ²/α, by 24-point Gauss–Legendre on a graded
//! partition. The SGD has no closed-form Λ (it is not shape-invariant).
//!
//! [`G1Table`] replaces that quadrature per distinct θ for batches at reference precision:
//! a piecewise Chebyshev interpolant per request and channel, built from the same quadrature
//! and checked against it (measured ≤ 2e-14 relative in G1; the contract is 1e-11).

use super::{gauss_legendre, sgd::Sgd, FastG1};
use crate::special::f32_math;
use glam::DVec3;
use std::sync::OnceLock;

/// Beyond μ²/α = 745 the masking is below double resolution: G1 = 1.
pub const X2_MAX: f64 = 745.0;
/// Upper end of the v integral (e^(−6.5²) = 5.8e-19).
const V_MAX: f64 = 6.5;
/// Spline nodes of the `fast` table over x = μ/√α ∈ [0, √745].
pub const TABLE_NODES: usize = 1024;

/// μ = cot θ = z/√(x² + y²) (∞ at the normal).
#[inline]
pub fn mu_of(w: DVec3) -> f64 {
    let r = (w.x * w.x + w.y * w.y).sqrt();
    if r == 0.0 {
        f64::INFINITY
    } else {
        w.z / r
    }
}

/// z − atan z without the cancellation at small z (series below ¼).
#[inline]
fn z_minus_atan(z: f64) -> f64 {
    if z < 0.25 {
        // Σ_{k≥1} (−1)^(k+1) z^(2k+1)/(2k+1).
        let z2 = z * z;
        let mut power = z * z2;
        let mut sum = 0.0;
        let mut k = 1.0;
        loop {
            let term = power / (2.0 * k + 1.0);
            sum += term;
            if term.abs() < 1e-18 * sum {
                break;
            }
            power *= -z2;
            k += 1.0;
        }
        sum
    } else {
        z - z.atan()
    }
}

#[derive(Clone, Copy, Debug)]
pub struct SgdSmith {
    alpha: f64,
    sqrt_alpha: f64,
    p: f64,
    ln_k_over_pi: f64,
}

impl SgdSmith {
    pub fn new(sgd: &Sgd) -> Self {
        SgdSmith {
            alpha: sgd.alpha,
            sqrt_alpha: sgd.alpha.sqrt(),
            p: sgd.p,
            ln_k_over_pi: sgd.ln_k_over_pi(),
        }
    }

    pub fn sqrt_alpha(&self) -> f64 {
        self.sqrt_alpha
    }

    /// M(μ) = μ·Λ(μ) for μ > 0 with μ²/α ≤ 745.
    pub fn m(&self, mu: f64) -> f64 {
        let (alpha, sa, p) = (self.alpha, self.sqrt_alpha, self.p);
        let x = mu / sa;
        let t0 = alpha + x * x;
        let sqrt_t0 = t0.sqrt();
        // Graded partition: 0, x·4^j (< 6.5), x, √t0, 6.5. √t0 ≥ x, so s0 = x.
        let mut breaks = [0.0f64; 48];
        let mut n = 1;
        let mut b = x;
        while b < V_MAX && n < 44 && b > 0.0 {
            breaks[n] = b;
            n += 1;
            b *= 4.0;
        }
        if sqrt_t0 < V_MAX {
            breaks[n] = sqrt_t0;
            n += 1;
        }
        breaks[n] = V_MAX;
        n += 1;
        let breaks = &mut breaks[..n];
        breaks.sort_by(f64::total_cmp);
        let integrand = |v: f64| {
            let z = sa * v / mu;
            let bracket = mu * z_minus_atan(z);
            let ln_weight = self.ln_k_over_pi - t0 - v * v - p * (t0 + v * v).ln();
            ln_weight.exp() * bracket * 2.0 * alpha * v
        };
        let mut sum = 0.0;
        for pair in breaks.windows(2) {
            if pair[1] > pair[0] {
                sum += gauss_legendre::integrate(pair[0], pair[1], integrand);
            }
        }
        sum
    }

    /// G1 = μ/(μ + M) at μ = cot θ (μ ≥ 0).
    pub fn g1_mu(&self, mu: f64) -> f64 {
        if mu <= 0.0 {
            return 0.0;
        }
        if !mu.is_finite() || mu * mu / self.alpha > X2_MAX {
            return 1.0;
        }
        mu / (mu + self.m(mu))
    }

    /// G1 of a direction above the horizon.
    pub fn g1(&self, w: DVec3) -> f64 {
        self.g1_mu(mu_of(w))
    }

    /// The `fast` table: a clamped cubic spline of M on 1024 nodes uniform in
    /// q = asinh(x/√α) = asinh(μ/α), x = μ/√α ∈ [0, √745]. The spec allows a spline over x;
    /// the asinh grid also resolves the feature of width √α in x that M has near x = 0 when
    /// α is small ((α + x² + v²)^(−p) in the integrand), and is close to uniform in x for α ~ 1.
    pub fn table(&self) -> MTable {
        let y: Vec<f64> = (0..TABLE_NODES).map(|i| self.table_node(i)).collect();
        self.table_from_nodes(&y)
    }

    /// The end of the table's q grid and its step.
    fn table_grid(&self) -> (f64, f64) {
        let q_max = (X2_MAX.sqrt() / self.sqrt_alpha).asinh();
        (q_max, q_max / (TABLE_NODES - 1) as f64)
    }

    /// M at node i of the table's grid (a quadrature each: the table's cost).
    pub fn table_node(&self, i: usize) -> f64 {
        if i == 0 {
            self.m_at_zero()
        } else {
            let h = self.table_grid().1;
            self.m(self.alpha * (i as f64 * h).sinh())
        }
    }

    /// The table from M at its [`TABLE_NODES`] nodes ([`Self::table_node`]).
    pub fn table_from_nodes(&self, y: &[f64]) -> MTable {
        let (q_max, h) = self.table_grid();
        // dM/dμ = −∫_{μ²}^∞ P22 acos(μ/√u) du is −½ at μ = 0 (π∫P22 du = 1), and
        // dμ/dq = α cosh q, so dM/dq = −α/2 there; at the far end M and its slope are below
        // e^(−745).
        let slopes = clamped_spline_slopes(y, h, -0.5 * self.alpha, 0.0);
        let mut coeffs = Box::new([[0.0f32; 4]; TABLE_NODES - 1]);
        for (i, coeff) in coeffs.iter_mut().enumerate() {
            // Hermite form on [0, 1] in the local variable τ = (q − q_i)/h.
            let (y0, y1) = (y[i], y[i + 1]);
            let (d0, d1) = (slopes[i] * h, slopes[i + 1] * h);
            let c2 = 3.0 * (y1 - y0) - 2.0 * d0 - d1;
            let c3 = 2.0 * (y0 - y1) + d0 + d1;
            *coeff = [y0 as f32, d0 as f32, c2 as f32, c3 as f32];
        }
        MTable {
            inv_h: (1.0 / h) as f32,
            inv_alpha: (1.0 / self.alpha) as f32,
            q_max: q_max as f32,
            coeffs,
        }
    }

    /// M(0) = ∫₀^∞ P22(u) √u du, the μ → 0 limit (same quadrature with μ = 0).
    fn m_at_zero(&self) -> f64 {
        // At μ = 0 the bracket is √α v and t0 = α; the partition 0, 4^j·(tiny) is replaced
        // by a fixed one around √α-scaled v of order 1.
        let (alpha, sa, p) = (self.alpha, self.sqrt_alpha, self.p);
        let integrand = |v: f64| {
            let ln_weight = self.ln_k_over_pi - alpha - v * v - p * (alpha + v * v).ln();
            ln_weight.exp() * sa * v * 2.0 * alpha * v
        };
        let mut breaks = vec![0.0];
        let mut b = alpha.sqrt().min(1.0) / 4096.0;
        while b < V_MAX {
            breaks.push(b);
            b *= 4.0;
        }
        breaks.push(V_MAX);
        breaks
            .windows(2)
            .map(|w| gauss_legendre::integrate(w[0], w[1], integrand))
            .sum()
    }
}

/// First derivatives of the clamped cubic spline through equally spaced `y` (spacing h) with
/// end slopes d_first, d_last (tridiagonal system, Thomas algorithm).
fn clamped_spline_slopes(y: &[f64], h: f64, d_first: f64, d_last: f64) -> Vec<f64> {
    let n = y.len();
    let mut d = vec![0.0; n];
    d[0] = d_first;
    d[n - 1] = d_last;
    // Interior: d_{i−1} + 4 d_i + d_{i+1} = 3 (y_{i+1} − y_{i−1})/h.
    let m = n - 2;
    let mut c_prime = vec![0.0; m];
    let mut r_prime = vec![0.0; m];
    for j in 0..m {
        let i = j + 1;
        let mut rhs = 3.0 * (y[i + 1] - y[i - 1]) / h;
        if i == 1 {
            rhs -= d_first;
        }
        if i == n - 2 {
            rhs -= d_last;
        }
        let (prev_c, prev_r) = if j == 0 {
            (0.0, 0.0)
        } else {
            (c_prime[j - 1], r_prime[j - 1])
        };
        let denom = 4.0 - prev_c;
        c_prime[j] = if j + 1 < m { 1.0 / denom } else { 0.0 };
        r_prime[j] = (rhs - prev_r) / denom;
    }
    for j in (0..m).rev() {
        let next = if j + 1 < m { d[j + 2] } else { 0.0 };
        d[j + 1] = r_prime[j] - c_prime[j] * next;
    }
    d
}

/// Per-request, per-channel cubic table of M over q = asinh(μ/α) for the f32 path.
#[derive(Clone, Debug)]
pub struct MTable {
    pub inv_h: f32,
    pub inv_alpha: f32,
    pub q_max: f32,
    /// Per interval: M = c0 + c1 τ + c2 τ² + c3 τ³, τ ∈ [0, 1] (a fixed size, so the
    /// look-up's clamped index needs no bounds check).
    pub coeffs: Box<[[f32; 4]; TABLE_NODES - 1]>,
}

/// An [`MTable`] built on first use: a table costs a thousand quadratures of M, and a LUT
/// reads one colour channel of the three.
#[derive(Debug)]
pub struct LazyMTable {
    smith: SgdSmith,
    table: OnceLock<MTable>,
}

impl LazyMTable {
    pub fn new(smith: SgdSmith) -> LazyMTable {
        LazyMTable {
            smith,
            table: OnceLock::new(),
        }
    }

    pub fn get(&self) -> &MTable {
        self.table.get_or_init(|| self.smith.table())
    }

    /// Builds the tables not built yet, their nodes spread over the thread pool: for a
    /// parallel evaluation, before it starts (else the first chunk builds them one after the
    /// other while the other threads wait). Nothing waits on a table while it is computed
    /// (it is set once done), so jobs of other requests that this thread runs meanwhile
    /// cannot wait on it.
    pub fn build_parallel(channels: &[LazyMTable; 3]) {
        use rayon::prelude::*;
        let todo: Vec<&LazyMTable> = channels
            .iter()
            .filter(|c| c.table.get().is_none())
            .collect();
        let nodes: Vec<f64> = (0..todo.len() * TABLE_NODES)
            .into_par_iter()
            .map(|k| todo[k / TABLE_NODES].smith.table_node(k % TABLE_NODES))
            .collect();
        for (channel, y) in todo.iter().zip(nodes.chunks(TABLE_NODES)) {
            // Another thread may have built it meanwhile: the same table.
            let _ = channel.table.set(channel.smith.table_from_nodes(y));
        }
    }

    /// The tables of the channels an f32 loop reads (`only` one, or all): built here, before
    /// the loop, so that its fill stays a plain table look-up. A channel not read borrows
    /// the one that is.
    pub fn for_loop(channels: &[LazyMTable; 3], only: Option<usize>) -> [&MTable; 3] {
        match only {
            Some(c) => [channels[c.min(2)].get(); 3],
            None => channels.each_ref().map(LazyMTable::get),
        }
    }
}

/// 1.5·2^23: adding and subtracting it rounds an f32 of magnitude < 2^22 to an integer.
const ROUND_MAGIC: f32 = 12_582_912.0;

impl FastG1 for MTable {
    /// The table is read in f32 lanes throughout, so μ is rounded to f32 once per direction
    /// (shared by the channels).
    type Quantity = f32;

    /// μ = z/√(x² + y²) (`mu_of`; +∞ at the normal, since z > 0), rounded to f32.
    #[inline(always)]
    fn direction_quantity(r2: f64, z: f64) -> f32 {
        (z / r2.sqrt()) as f32
    }

    #[inline(always)]
    /// G1 = μ/(μ + M(μ)) with M from the table.
    fn fill<const N: usize>(&self, a: &[f32; N], g: &mut [f32; N]) {
        let table = self;
        let last = TABLE_NODES - 2;
        let last_f = last as f32;
        let mut idx = [0u32; N];
        let mut tau = [0.0f32; N];
        let mut inside = [0.0f32; N];
        // Vectorised: the node position, floor(pos) as round(pos − ½) by the rounding trick
        // (at an exact node either neighbour interval gives the same spline value).
        for (((ij, tj), inj), &mu) in idx
            .iter_mut()
            .zip(tau.iter_mut())
            .zip(inside.iter_mut())
            .zip(a)
        {
            let x = mu * table.inv_alpha;
            // q = asinh(μ/α) = ln(x + √(x² + 1)): an f32 ln's absolute 1e-7 near 0 is far
            // below the node spacing.
            let q = f32_math::ln(x + (x * x + 1.0).sqrt());
            let pos = (q * table.inv_h).clamp(0.0, last_f);
            let shifted = (pos - 0.5) + ROUND_MAGIC;
            let node = (shifted - ROUND_MAGIC).max(0.0);
            let node_int = (shifted.to_bits() as i32).wrapping_sub(ROUND_MAGIC.to_bits() as i32);
            *ij = node_int.clamp(0, last as i32) as u32;
            *tj = pos - node;
            *inj = if q < table.q_max { 1.0 } else { 0.0 };
        }
        // Scalar: the look-up.
        for ((gj, &ij), &tj) in g.iter_mut().zip(&idx).zip(&tau) {
            let c = table.coeffs[(ij as usize).min(last)];
            *gj = c[0] + tj * (c[1] + tj * (c[2] + tj * c[3]));
        }
        // Vectorised: G1 = μ/(μ + M); M = 0 beyond the table (M/μ < e^−745 there).
        for ((gj, &mu), &inj) in g.iter_mut().zip(a).zip(&inside) {
            let m = if inj > 0.0 { gj.max(0.0) } else { 0.0 };
            let g1 = mu / (mu + m);
            *gj = if mu.is_finite() { g1 } else { 1.0 };
        }
    }
}

/// Chebyshev nodes (first kind) per panel of [`G1Table`]; the interpolant has degree 15.
pub const CHEB_NODES: usize = 16;
/// Panel width of [`G1Table`] in q = asinh(μ/α). In q the nearest complex singularities of M
/// (branch points of (t0 + v²)^(−p) and of atan(√α v/μ)) lie at Im q = ±π/2, so a panel of
/// half-width ¼ sits in a Bernstein ellipse of parameter ≈ 12.6: 16 nodes reach ~1e-17.
pub const PANEL_WIDTH: f64 = 0.5;
/// A panel's interpolant is accepted when G1 at its check points agrees with the direct
/// quadrature to this relative error (the contract is 1e-11; the margin covers the points
/// between checks).
pub const CHECK_TOL: f64 = 1e-13;
/// Beyond M/μ < 1e-18, μ/(μ + M) rounds to 1 in f64.
const NEGLIGIBLE_M: f64 = 1e-18;

/// One panel of [`G1Table`].
#[derive(Clone, Debug)]
enum Panel {
    /// Chebyshev coefficients of y(τ) = ln M + μ²/α, τ ∈ [−1, 1] across the panel (c0 halved).
    Cheb([f64; CHEB_NODES]),
    /// M/μ is negligible across the panel: G1 = 1.
    One,
    /// The interpolant failed its check: use the direct quadrature here.
    Direct,
}

/// The reference-precision exact Smith G1 of one channel as a piecewise Chebyshev interpolant
/// of y = ln M + μ²/α over q = asinh(μ/α) ∈ [0, asinh(√(745/α))], panels of width
/// [`PANEL_WIDTH`]. y is smooth and slowly varying: the e^(−μ²/α) decay of M is taken out, and
/// q resolves both scales of M (μ ~ α from (t0 + v²)^(−p), μ ~ √α from the Gaussian).
/// Interpolating ln M gives M to a relative error, which is what G1 = μ/(μ + M) needs at the
/// horizon (G1 ≈ μ/M(0)). Each panel is built on first use from [`CHEB_NODES`] direct
/// quadratures and checked against two more; so its content does not depend on the order of
/// evaluation, and a request only pays for the panels its directions touch (at most
/// 22 × 19 quadratures per channel, at α = 1e-6).
#[derive(Debug)]
pub struct G1Table {
    smith: SgdSmith,
    inv_alpha: f64,
    q_max: f64,
    panels: Vec<OnceLock<Panel>>,
}

impl G1Table {
    pub fn new(smith: SgdSmith) -> Self {
        let alpha = smith.alpha;
        let q_max = (X2_MAX / alpha).sqrt().asinh();
        let n = (q_max / PANEL_WIDTH).ceil().max(1.0) as usize;
        G1Table {
            smith,
            inv_alpha: 1.0 / alpha,
            q_max,
            panels: (0..n).map(|_| OnceLock::new()).collect(),
        }
    }

    /// Builds every panel now (a bounded, per-request amount of work).
    pub fn build_all(&self) {
        for i in 0..self.panels.len() {
            self.panel(i);
        }
    }

    /// Number of panels that fell back to the direct quadrature (among those built).
    pub fn direct_panels(&self) -> usize {
        self.panels
            .iter()
            .filter(|p| matches!(p.get(), Some(Panel::Direct)))
            .count()
    }

    fn mu_of_q(&self, q: f64) -> f64 {
        self.smith.alpha * q.sinh()
    }

    fn panel(&self, i: usize) -> &Panel {
        self.panels[i].get_or_init(|| self.build_panel(i))
    }

    fn build_panel(&self, i: usize) -> Panel {
        let q0 = i as f64 * PANEL_WIDTH;
        let half = 0.5 * PANEL_WIDTH;
        let mid = q0 + half;
        // M/μ decreases with μ: if it is negligible at the left end, it is across the panel.
        if i > 0 {
            let mu0 = self.mu_of_q(q0);
            if self.m_or_zero(mu0) < NEGLIGIBLE_M * mu0 {
                return Panel::One;
            }
        }
        let n = CHEB_NODES;
        let mut y = [0.0f64; CHEB_NODES];
        for (k, yk) in y.iter_mut().enumerate() {
            let tau = (std::f64::consts::PI * (k as f64 + 0.5) / n as f64).cos();
            let mu = self.mu_of_q(mid + half * tau);
            let m = self.m_or_zero(mu);
            if !(m > 0.0 && m.is_finite()) {
                return Panel::Direct;
            }
            *yk = m.ln() + mu * mu * self.inv_alpha;
        }
        let mut c = [0.0f64; CHEB_NODES];
        for (j, cj) in c.iter_mut().enumerate() {
            let sum: f64 = y
                .iter()
                .enumerate()
                .map(|(k, yk)| {
                    yk * (std::f64::consts::PI * j as f64 * (k as f64 + 0.5) / n as f64).cos()
                })
                .sum();
            *cj = 2.0 * sum / n as f64;
        }
        c[0] *= 0.5;
        let panel = Panel::Cheb(c);
        // Check at the panel's midpoint and between its two last nodes (where the
        // interpolation error of Chebyshev nodes is largest).
        for tau in [0.0, 0.995] {
            let mu = self.mu_of_q(mid + half * tau);
            let want = self.smith.g1_mu(mu);
            let got = self.g1_panel(&panel, mu, tau);
            // A NaN fails too.
            let within = (got - want).abs() <= CHECK_TOL * want;
            if !within {
                return Panel::Direct;
            }
        }
        panel
    }

    /// M(μ) by the direct quadrature, 0 where G1 = 1 anyway.
    fn m_or_zero(&self, mu: f64) -> f64 {
        if mu * mu * self.inv_alpha > X2_MAX {
            0.0
        } else {
            self.smith.m(mu)
        }
    }

    #[inline]
    fn g1_panel(&self, panel: &Panel, mu: f64, tau: f64) -> f64 {
        self.g1_panel_x2(panel, mu, mu * mu * self.inv_alpha, tau)
    }

    /// As [`Self::g1_panel`], with x² = μ²/α given.
    #[inline]
    fn g1_panel_x2(&self, panel: &Panel, mu: f64, x2: f64, tau: f64) -> f64 {
        match panel {
            Panel::Cheb(c) => {
                let m = (clenshaw(c, tau) - x2).exp();
                mu / (mu + m)
            }
            Panel::One => 1.0,
            Panel::Direct => self.smith.g1_mu(mu),
        }
    }

    /// G1 = μ/(μ + M) at μ = cot θ (μ ≥ 0), from the table.
    #[inline]
    pub fn g1_mu(&self, mu: f64) -> f64 {
        if mu <= 0.0 {
            return 0.0;
        }
        let x2 = mu * mu * self.inv_alpha;
        if !mu.is_finite() || x2 > X2_MAX {
            return 1.0;
        }
        // asinh(r) = ln(r + √(r² + 1)): only its absolute error matters (~1e-16 in q), and
        // r = x/√α ≤ √745/√α ≤ 2.8e4 is far from overflowing. Cheaper than `f64::asinh`.
        let r = mu * self.inv_alpha;
        let q = (r + r.mul_add(r, 1.0).sqrt()).ln().min(self.q_max);
        let pos = q * (1.0 / PANEL_WIDTH);
        let i = (pos as usize).min(self.panels.len() - 1);
        let tau = (2.0 * (pos - i as f64) - 1.0).clamp(-1.0, 1.0);
        self.g1_panel_x2(self.panel(i), mu, x2, tau)
    }

    /// G1 of a direction above the horizon.
    pub fn g1(&self, w: DVec3) -> f64 {
        self.g1_mu(mu_of(w))
    }
}

/// Σ c_j T_j(τ) (c0 already halved), by Clenshaw's recurrence.
#[inline]
fn clenshaw(c: &[f64; CHEB_NODES], tau: f64) -> f64 {
    let two_tau = 2.0 * tau;
    let (mut b1, mut b2) = (0.0f64, 0.0f64);
    for &cj in c[1..].iter().rev() {
        let b0 = two_tau * b1 - b2 + cj;
        b2 = b1;
        b1 = b0;
    }
    tau * b1 - b2 + c[0]
}

#[cfg(test)]
mod f32_tests {
    use super::*;

    /// Built with their nodes spread over threads, the tables are those built node after
    /// node, bit for bit; a table already built is kept.
    #[test]
    fn parallel_build_matches_serial() {
        let smiths = [(0.127954, 0.781093), (1e-3, 1.99), (2.0, 0.0)]
            .map(|(alpha, p)| SgdSmith::new(&Sgd::new(alpha, p)));
        let lazy = smiths.map(LazyMTable::new);
        let first = lazy[1].get().coeffs.as_ptr();
        LazyMTable::build_parallel(&lazy);
        for (smith, built) in smiths.iter().zip(&lazy) {
            let serial = smith.table();
            let got = built.get();
            assert_eq!(got.coeffs.len(), serial.coeffs.len());
            for (a, b) in got.coeffs.iter().zip(serial.coeffs.iter()) {
                assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits));
            }
            assert_eq!(got.inv_h.to_bits(), serial.inv_h.to_bits());
            assert_eq!(got.q_max.to_bits(), serial.q_max.to_bits());
        }
        assert!(std::ptr::eq(first, lazy[1].get().coeffs.as_ptr()));
    }

    /// The f32 table form of G1 against the direct f64 quadrature (the reference), for α
    /// from 1e-6 to 2 and p from 0 to 1.99, μ = cot θ from the cosine floor (θ = 90° − 1e-6)
    /// to the normal (μ = ∞): ≤ 2e-6 relative.
    #[test]
    fn table_g1_matches_quadrature() {
        let mut worst = 0.0f64;
        for (alpha, p) in [
            (1e-6, 0.0),
            (1e-3, 1.99),
            (0.127954, 0.781093),
            (0.7, 0.3),
            (2.0, 1.0),
        ] {
            let smith = SgdSmith::new(&Sgd::new(alpha, p));
            let table = smith.table();
            const N: usize = 64;
            for chunk in 0..8 {
                let mu: [f64; N] = std::array::from_fn(|j| {
                    let i = (chunk * N + j) as f64 / (8 * N - 1) as f64;
                    if i >= 1.0 {
                        f64::INFINITY
                    } else {
                        // θ from 90° − 1e-6 rad towards 0, geometric in 90° − θ.
                        let theta = std::f64::consts::FRAC_PI_2 - 1e-6 * (1.5e6f64).powf(i);
                        1.0 / theta.max(1e-300).tan()
                    }
                });
                let mut g = [0.0f32; N];
                table.fill(&mu.map(|m| m as f32), &mut g);
                for (m, got) in mu.iter().zip(g) {
                    let want = smith.g1_mu(*m);
                    worst = worst.max((f64::from(got) / want - 1.0).abs());
                }
            }
            let w = DVec3::new(0.6, 0.0, 0.8);
            let mu = MTable::direction_quantity(w.x * w.x + w.y * w.y, w.z);
            assert_eq!(mu, mu_of(w) as f32);
        }
        assert!(worst < 2e-6, "worst relative error {worst:e}");
    }
}
