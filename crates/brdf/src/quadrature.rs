//! Deterministic hemispherical quadrature with an error estimate (`docs/formats.md` §4).
//!
//! Gauss–Legendre nodes are computed here by Newton's method on the three-term recurrence of
//! the Legendre polynomials (Golub–Welsch would need an eigen-solver; Newton from the
//! Tricomi-style initial guess cos(π(k − ¼)/(n + ½)) converges in a handful of steps).
//!
//! An integral ∫ g(v) cos θv dωv over the upper hemisphere of the free direction v is computed
//! as a product rule: an outer "radial" variable that is the polar angle of v (or of the half
//! vector h) about the lobe's axis, and an inner azimuth. For every ring of the outer rule the
//! part of the ring above the horizon is one arc, found in closed form, and the azimuth rule is
//! laid on that arc only, so the integrand the rule sees has no jump at the horizon.
//! The error estimate is |rule − the same rule with half the nodes in each dimension|.

use crate::microfacet::Distribution;
use glam::DVec3;
use serde::Serialize;
use std::collections::HashMap;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

/// A Gauss–Legendre rule on [−1, 1], nodes ascending.
#[derive(Clone, Debug)]
pub struct GaussLegendre {
    pub nodes: Vec<f64>,
    pub weights: Vec<f64>,
}

impl GaussLegendre {
    /// The n-point rule (n ≥ 1), computed once per process and shared.
    pub fn get(n: usize) -> Arc<GaussLegendre> {
        // Tables ask for the same few small rules for every ring panel of every texel: those
        // come from a lock-free array, the rest from the locked map.
        if let Some(rule) = GaussLegendre::small(n) {
            return rule.clone();
        }
        static CACHE: OnceLock<Mutex<HashMap<usize, Arc<GaussLegendre>>>> = OnceLock::new();
        let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
        if let Some(rule) = cache.lock().unwrap_or_else(|e| e.into_inner()).get(&n) {
            return rule.clone();
        }
        // Computed outside the lock: two threads may both compute it, harmlessly.
        let rule = Arc::new(GaussLegendre::compute(n.max(1)));
        cache
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .entry(n)
            .or_insert(rule)
            .clone()
    }

    /// The n-point rule for n below 1025 (the rules of rings and arcs), borrowed from a
    /// lock-free array without touching its reference count; None for larger n.
    pub fn small(n: usize) -> Option<&'static Arc<GaussLegendre>> {
        const SMALL: usize = 1025;
        static SMALL_RULES: [OnceLock<Arc<GaussLegendre>>; SMALL] =
            [const { OnceLock::new() }; SMALL];
        let slot = SMALL_RULES.get(n)?;
        Some(slot.get_or_init(|| Arc::new(GaussLegendre::compute(n.max(1)))))
    }

    /// Newton on P_n with P_n' = n(x P_n − P_{n−1})/(x² − 1); w = 2/((1 − x²) P_n'²).
    pub fn compute(n: usize) -> GaussLegendre {
        let mut nodes = vec![0.0; n];
        let mut weights = vec![0.0; n];
        let nf = n as f64;
        for i in 0..n.div_ceil(2) {
            // The (i+1)-th largest root.
            let mut x = (PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
            let mut dp = 1.0;
            for iteration in 0..100 {
                let (p, p_prev) = legendre_pair(n, x);
                dp = nf * (x * p - p_prev) / (x * x - 1.0);
                let dx = p / dp;
                x -= dx;
                if dx.abs() <= 1e-15 * x.abs().max(1e-3) || iteration == 99 {
                    // One more evaluation of P_n' at the converged root for the weight.
                    let (p, p_prev) = legendre_pair(n, x);
                    dp = nf * (x * p - p_prev) / (x * x - 1.0);
                    break;
                }
            }
            if n % 2 == 1 && i == n / 2 {
                x = 0.0;
                let (p, p_prev) = legendre_pair(n, x);
                dp = nf * (x * p - p_prev) / (x * x - 1.0);
            }
            let w = 2.0 / ((1.0 - x * x) * dp * dp);
            nodes[n - 1 - i] = x;
            nodes[i] = -x;
            weights[n - 1 - i] = w;
            weights[i] = w;
        }
        GaussLegendre { nodes, weights }
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// (node, weight) pairs mapped to [a, b].
    pub fn on(&self, a: f64, b: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        let mid = 0.5 * (a + b);
        let half = 0.5 * (b - a);
        self.nodes
            .iter()
            .zip(&self.weights)
            .map(move |(x, w)| (mid + half * x, half * w))
    }
}

/// (P_n(x), P_{n−1}(x)) by the recurrence j P_j = (2j − 1) x P_{j−1} − (j − 1) P_{j−2}.
fn legendre_pair(n: usize, x: f64) -> (f64, f64) {
    let mut p_prev = 1.0;
    let mut p = x;
    for j in 2..=n {
        let jf = j as f64;
        let next = ((2.0 * jf - 1.0) * x * p - (jf - 1.0) * p_prev) / jf;
        p_prev = p;
        p = next;
    }
    (p, p_prev)
}

/// Where a component's lobe is, so the integrator can put its nodes there.
#[derive(Clone, Copy)]
pub enum Lobe<'a> {
    /// Smooth over the hemisphere: a modest rule in cos²θ.
    Diffuse,
    /// f ∝ D(h) of this distribution: integrate over h through D's inverse CDF.
    Microfacet(&'a dyn Distribution),
    /// [`Lobe::Microfacet`] with the V-cavity shadowing of Cook–Torrance, whose min() puts
    /// kinks on every ring of h: each ring's arc is cut at them
    /// ([`crate::microfacet::shadowing::v_cavity_kinks`]), so that the azimuth rule sees a
    /// smooth integrand on every piece.
    VCavity(&'a dyn Distribution),
    /// A lobe about an axis, falling to 1/e of its peak at the polar angle `width` (radians)
    /// from it; heavy tails are fine (the radial panels are graded geometrically).
    Peaked { axis: LobeAxis, width: f64 },
    /// A half-vector lobe in slope space that falls to 1/e at the slope (tan θh) `width_x`
    /// along x and `width_y` along y (anisotropic Ward, Ashikhmin–Shirley). Within 30° of the
    /// normal it is integrated in stretched polar coordinates of the slope, over exactly the
    /// region where the free direction is above the horizon (a disk in slope space); further
    /// out as `Peaked { axis: Half, width: atan(min width) }`.
    Slopes { width_x: f64, width_y: f64 },
}

impl std::fmt::Debug for Lobe<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Lobe::Diffuse => write!(f, "Diffuse"),
            Lobe::Microfacet(_) => write!(f, "Microfacet"),
            Lobe::VCavity(_) => write!(f, "VCavity"),
            Lobe::Peaked { axis, width } => write!(f, "Peaked({axis:?}, {width})"),
            Lobe::Slopes { width_x, width_y } => write!(f, "Slopes({width_x}, {width_y})"),
        }
    }
}

impl Lobe<'_> {
    /// Whether two lobes give the same nodes (so channels can share one integration).
    pub fn same_as(&self, other: &Lobe<'_>) -> bool {
        match (self, other) {
            (Lobe::Diffuse, Lobe::Diffuse) => true,
            (Lobe::Microfacet(a), Lobe::Microfacet(b)) | (Lobe::VCavity(a), Lobe::VCavity(b)) => {
                std::ptr::addr_eq(*a as *const dyn Distribution, *b as *const dyn Distribution)
            }
            (Lobe::Peaked { axis: a, width: w }, Lobe::Peaked { axis: b, width: v }) => {
                a == b && w == v
            }
            (
                Lobe::Slopes { width_x, width_y },
                Lobe::Slopes {
                    width_x: x,
                    width_y: y,
                },
            ) => width_x == x && width_y == y,
            _ => false,
        }
    }
}

/// The axis of a peaked lobe, in terms of the fixed direction u of the integral.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LobeAxis {
    /// About the mirror direction R(u) (`phong`, `low_smooth`).
    Mirror,
    /// The half vector about the normal (`blinn_phong`, `ward`, `ashikhmin_shirley`).
    Half,
    /// About u itself: light returned towards where it came from (`guo_retro`'s retro lobe).
    Retro,
}

/// Node counts of a product rule. `radial` is the total over the outer variable (split among
/// panels for peaked lobes), `azimuthal` the nodes on each ring's arc.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Rule {
    pub radial: usize,
    pub azimuthal: usize,
}

impl Rule {
    pub const fn new(radial: usize, azimuthal: usize) -> Rule {
        Rule { radial, azimuthal }
    }

    /// Half the nodes in each dimension (at least 1): the rule the error estimate compares with.
    pub fn halved(self) -> Rule {
        Rule {
            radial: (self.radial / 2).max(1),
            azimuthal: (self.azimuthal / 2).max(1),
        }
    }

    /// The larger node count in each dimension.
    pub fn max(self, other: Rule) -> Rule {
        Rule {
            radial: self.radial.max(other.radial),
            azimuthal: self.azimuthal.max(other.azimuthal),
        }
    }

    pub fn doubled(self) -> Rule {
        Rule {
            radial: self.radial * 2,
            azimuthal: self.azimuthal * 2,
        }
    }

    /// Integrand evaluations of one estimate (the rule and its halved companion), an upper
    /// bound used for work limits.
    pub fn evaluations(self) -> u64 {
        let h = self.halved();
        (self.radial * self.azimuthal + h.radial * h.azimuthal) as u64
    }
}

/// A value per channel with its error estimate.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Estimate {
    pub value: [f64; 3],
    pub error: [f64; 3],
}

impl Estimate {
    pub fn max_error(&self) -> f64 {
        self.error.iter().fold(0.0, |m, e| m.max(*e))
    }

    pub fn add(&mut self, other: &Estimate) {
        for c in 0..3 {
            self.value[c] += other.value[c];
            self.error[c] += other.error[c];
        }
    }
}

/// Which geometry the outer variable describes.
#[derive(Clone, Copy)]
enum Space {
    /// v itself, in polar coordinates about `axis`.
    Direct { axis: DVec3 },
    /// The half vector h of (u, v) about the normal; v = 2(u·h)h − u, dωv = 4(u·h) dωh.
    Half,
}

/// How the outer variable's nodes are placed.
#[derive(Clone, Copy)]
enum Radial<'a> {
    /// t = cos²β on [0, 1] (dω = dt dψ / (2 cos β)).
    CosSquared,
    /// u = sin²(πt/2), tan²θh = D⁻¹(u): D cos θh dωh = area·du dφ/(2π). The sin² map keeps
    /// both ends of u smooth (√u and √(1 − u) are analytic in t). `v_cavity`: the lobe has
    /// V-cavity kinks, whose panels take the lower floors of [`panel_nodes`].
    InverseCdf {
        d: &'a dyn Distribution,
        v_cavity: bool,
    },
    /// β on panels [0, w], [w, 2w], [2w, 4w], … up to `max`.
    Graded { width: f64, max: f64 },
}

/// One ring of the outer rule: the polar angle (as cos, sin) and the weight of the ring
/// including the Jacobian dω/(d(outer) dψ).
#[derive(Clone, Copy, Debug)]
struct Ring {
    cos: f64,
    sin: f64,
    weight: f64,
}

/// The outer rule's rings. `partial` and `end` are polar angles of the outer variable: rings
/// beyond `partial` are only partly above the horizon and rings beyond `end` not at all. The
/// ring integral has an algebraic kink at each, so both are panel edges.
fn rings(
    radial: Radial<'_>,
    n: usize,
    partial: f64,
    end: f64,
    memo: &mut RingMemo,
    mut out: Vec<Ring>,
) -> Vec<Ring> {
    // Room for the most rings the rule can place: no reallocation while placing them.
    out.clear();
    out.reserve(max_rings(n));
    match radial {
        Radial::CosSquared => {
            let gl = GaussLegendre::get(n);
            for (t, w) in gl.on(0.0, 1.0) {
                let cos = t.sqrt();
                out.push(Ring {
                    cos,
                    sin: (1.0 - t).sqrt(),
                    weight: w / (2.0 * cos),
                });
            }
        }
        Radial::InverseCdf { d, v_cavity } => {
            let area = d.projected_area();
            let kinks = &memo.kink_edges;
            let cdf_edges = memo.cdf_edges.get_or_insert_with(|| {
                let mut e = vec![cdf_at(d, partial), cdf_at(d, end)];
                e.extend(kinks.iter().map(|&theta| cdf_at(d, theta)));
                e
            });
            let u_end = cdf_edges[1];
            // Breakpoints: the horizon transitions, the rings where an azimuth kink enters
            // (`RingMemo::kink_edges`), and the tail, [`TAIL_START`] to [`TAIL_END`]:
            // heavy-tailed D (GGX) keep the far part of the lobe, where grazing light enters,
            // in a sliver of u next to 1. The tail is one panel in ln(1 − u) where the ring map
            // is analytic in it ([`Distribution::log_tail`]), else graded geometrically in
            // 1 − u (factors of 8).
            let log_tail = d.log_tail();
            let edges = &mut memo.edges;
            edges.clear();
            edges.push(0.0);
            edges.extend(cdf_edges.iter().copied().filter(|&e| e <= u_end));
            if log_tail {
                edges.extend([TAIL_START, TAIL_END].into_iter().filter(|&e| e < u_end));
            } else {
                let mut tail = 1.0 - TAIL_START;
                while tail >= 1.0 - TAIL_END {
                    if 1.0 - tail < u_end {
                        edges.push(1.0 - tail);
                    }
                    tail *= 0.125;
                }
            }
            edges.sort_by(|a, b| a.total_cmp(b));
            edges.dedup();
            let count = edges.len() - 1;
            for (lo, hi) in edges.windows(2).map(|w| (w[0], w[1])) {
                if hi <= lo || hi.is_nan() || lo.is_nan() {
                    continue;
                }
                let in_log_tail = log_tail && lo >= TAIL_START && hi <= TAIL_END;
                // ln(1 − u) at the panel's ends, in the log tail.
                let (s_lo, s_hi) = if in_log_tail {
                    ((1.0 - lo).ln(), (1.0 - hi).ln())
                } else {
                    (0.0, 0.0)
                };
                let k = if in_log_tail {
                    log_tail_nodes(n)
                } else {
                    panel_nodes(n, hi - lo, u_end, count, lo >= TAIL_START, v_cavity)
                };
                let gl = GaussLegendre::get(k);
                let map = panel_sin_cos(k);
                for ((_, w), &(s, c)) in gl.on(0.0, 1.0).zip(map.iter()) {
                    // x = lo + (hi − lo) sin²(πt/2) for x = u, or x = ln(1 − u) in the log
                    // tail: nodes cluster at both panel ends, where a horizon edge puts a
                    // square-root kink, and √u, √(1 − u) stay analytic in t on the outer panels.
                    let (u, du_dt) = if in_log_tail {
                        let one_minus_u = (s_lo + (s_hi - s_lo) * s * s).exp();
                        (1.0 - one_minus_u, one_minus_u * (s_lo - s_hi) * PI * s * c)
                    } else {
                        (lo + (hi - lo) * s * s, (hi - lo) * PI * s * c)
                    };
                    let map = d.ring_map(u);
                    let tan2 = map.map_or_else(|| d.sample_tan2(u), |(tan2, _)| tan2);
                    let cos = 1.0 / (1.0 + tan2).sqrt();
                    // dωh = sin θh dθh dφ = ½ cos³θh (d tan²θh/du) du dφ; for the exact
                    // inverse CDF d tan²θh/du = area/(π D cos⁴θh).
                    let weight = match map {
                        Some((_, dtan2_du)) => w * du_dt * 0.5 * dtan2_du * cos * cos * cos,
                        None => w * area * du_dt / (2.0 * PI * (d.d(tan2) * cos)),
                    };
                    if !tan2.is_finite() || tan2 < 0.0 || !weight.is_finite() || weight <= 0.0 {
                        continue;
                    }
                    out.push(Ring {
                        cos,
                        sin: (tan2 / (1.0 + tan2)).sqrt(),
                        weight,
                    });
                }
            }
        }
        Radial::Graded { width, max } => {
            let end = end.min(max);
            let mut edges = vec![0.0];
            let mut e = width.max(1e-9);
            while e < end * 0.75 {
                edges.push(e);
                e *= 2.0;
            }
            edges.push(end);
            if partial > 0.0 && partial < end {
                // Replace the nearest edge by the breakpoint when they are close, else insert.
                let k = edges.partition_point(|x| *x < partial);
                let near = |x: f64| (x - partial).abs() < 0.1 * partial;
                if k < edges.len() - 1 && k > 0 && near(edges[k]) {
                    edges[k] = partial;
                } else if k > 1 && near(edges[k - 1]) {
                    edges[k - 1] = partial;
                } else {
                    edges.insert(k, partial);
                }
            }
            let panels = edges.len() - 1;
            let per_panel = n.div_ceil(panels).max(2);
            let gl = GaussLegendre::get(per_panel);
            for p in 0..panels {
                for (beta, w) in gl.on(edges[p], edges[p + 1]) {
                    let (sin, cos) = beta.sin_cos();
                    out.push(Ring {
                        cos,
                        sin,
                        weight: w * sin,
                    });
                }
            }
        }
    }
    out
}

/// Nodes for an inverse-CDF panel holding `len` of the total `total` probability: its share of
/// `n`, but at least a floor (a thin panel can still hold the lobe's shoulder or the grazing
/// part of its tail): n/4, and n/3 on the geometric tail panels (`tail`, beyond
/// [`TAIL_START`]), where a heavy-tailed D (GGX) keeps the light from grazing directions. With
/// n/8 on every panel the ladder had to raise n for the tail's sake over the whole lobe: the
/// default GGX DFG table took 1.6× the evaluations for the same tolerance. A V-cavity lobe
/// keeps n/8 (n/4 with two panels or fewer): its kinks add panels, and with the higher floors
/// (and the larger share of a row's budget an unchecked texel then needs,
/// `lut::texel::LobeRules::unchecked_share`) its f32 default table ran out of budget on a
/// third of its rows (estimates up to 5.6e-4 against 1e-5). Doubling n doubles every panel,
/// so the error estimate compares like with like. Panels of the log tail take
/// [`log_tail_nodes`] instead.
fn panel_nodes(n: usize, len: f64, total: f64, panels: usize, tail: bool, v_cavity: bool) -> usize {
    let share = (n as f64 * len / total.max(1e-300)).ceil() as usize;
    let floor = if panels <= 2 {
        n / 4
    } else if v_cavity {
        n / 8
    } else if tail {
        n / 3
    } else {
        n / 4
    };
    share.max(floor).clamp(1, n.max(1))
}

/// Nodes for a panel of the log tail ([`Distribution::log_tail`]): n/2, the tail's whole
/// share when the horizon leaves it one panel. Nine geometric panels of n/3 each gave the tail
/// 3n; the default GGX DFG tables took the fewest evaluations at n/2 per panel (f16: 3.68 M,
/// against 3.98 M for a 3n/4 share of the tail by log length with at least n/3 per panel and
/// 4.15 M for n/4 with n/3; f32: 6.85 M, 7.30 M and 8.07 M), every estimate honest. Sharing
/// by length over the whole tail instead of the part the horizon leaves, a near-normal view's
/// tail (cut at θh ≈ π/4) kept n/4 nodes and its texels came out 3× less accurate than with
/// geometric panels. Proportional to n, as [`panel_nodes`].
fn log_tail_nodes(n: usize) -> usize {
    (n / 2).max(1)
}

/// Where the tail of an inverse-CDF rule starts, in u: its geometric panels end at 1 − 8⁻ᵏ.
const TAIL_START: f64 = 0.875;

/// Where the tail ends, in u: 1 − 8⁻⁹ (the last geometric edge above 1 − 1e-9); one more
/// panel reaches u = 1.
const TAIL_END: f64 = 1.0 - 7.450_580_596_923_828e-9;

/// The u of the polar angle θ: the inverse of the distribution's ring map where it has one,
/// else its CDF (closed form, or by bisection on the sampler, monotone in u).
fn cdf_at(d: &dyn Distribution, theta: f64) -> f64 {
    if theta >= FRAC_PI_2 {
        return 1.0;
    }
    if theta <= 0.0 {
        return 0.0;
    }
    let target = theta.tan().powi(2);
    if let Some(u) = d.ring_map_inverse(target) {
        return u.clamp(0.0, 1.0);
    }
    if let Some(u) = d.cdf_tan2(target) {
        return u.clamp(0.0, 1.0);
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..64 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        let t = d.sample_tan2(mid);
        if t < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The arc {ψ : A + B cos ψ + C sin ψ > 0}, as (start, length). With `symmetric` the caller has
/// C = 0 and integrates over [0, π] only.
fn arc(a: f64, b: f64, c: f64, symmetric: bool) -> Option<(f64, f64)> {
    let full = if symmetric { PI } else { 2.0 * PI };
    let r = if symmetric { b.abs() } else { b.hypot(c) };
    if a >= r {
        return Some((0.0, full));
    }
    if a <= -r {
        return None;
    }
    let delta = (-a / r).clamp(-1.0, 1.0).acos();
    if symmetric {
        if b >= 0.0 {
            Some((0.0, delta))
        } else {
            Some((PI - delta, delta))
        }
    } else {
        let psi0 = c.atan2(b);
        Some((psi0 - delta, 2.0 * delta))
    }
}

/// The geometry and outer rule of a lobe seen from u; None for [`Lobe::Slopes`] near the
/// normal, which has a rule of its own ([`slopes_nodes`]).
fn layout<'a>(lobe: &Lobe<'a>, u: DVec3) -> Option<(Space, Radial<'a>)> {
    let layout = match *lobe {
        // The star-shaped slope domain grows a sharp feature in ψ towards grazing u, where
        // the polar rule about n with horizon arcs is both more accurate and more honest
        // (measured on anisotropic Ward and Ashikhmin–Shirley lobes); below 30° the stretched
        // rule wins by orders of magnitude.
        Lobe::Slopes { .. } if u.z >= SLOPES_MIN_COS => return None,
        Lobe::Slopes { width_x, width_y } => (
            Space::Half,
            Radial::Graded {
                width: width_x.min(width_y).atan(),
                max: FRAC_PI_2,
            },
        ),
        Lobe::Diffuse => (Space::Direct { axis: DVec3::Z }, Radial::CosSquared),
        Lobe::Microfacet(d) => (Space::Half, Radial::InverseCdf { d, v_cavity: false }),
        Lobe::VCavity(d) => (Space::Half, Radial::InverseCdf { d, v_cavity: true }),
        Lobe::Peaked { axis, width } => match axis {
            LobeAxis::Mirror => (
                Space::Direct {
                    axis: DVec3::new(-u.x, -u.y, u.z).normalize(),
                },
                Radial::Graded { width, max: PI },
            ),
            LobeAxis::Retro => (
                Space::Direct {
                    axis: u.normalize(),
                },
                Radial::Graded { width, max: PI },
            ),
            LobeAxis::Half => (
                Space::Half,
                Radial::Graded {
                    width,
                    max: FRAC_PI_2,
                },
            ),
        },
    };
    Some(layout)
}

/// Polar angles of the outer variable where rings start to be cut by the horizon (`partial`)
/// and where they have left it (`end`).
fn horizon_edges(space: Space, u: DVec3) -> (f64, f64) {
    match space {
        Space::Direct { axis } => {
            let theta_a = axis.x.hypot(axis.y).atan2(axis.z);
            (FRAC_PI_2 - theta_a, FRAC_PI_2 + theta_a)
        }
        Space::Half => {
            let theta_u = u.x.hypot(u.y).atan2(u.z);
            (
                0.25 * PI - 0.5 * theta_u,
                (0.25 * PI + 0.5 * theta_u).min(FRAC_PI_2),
            )
        }
    }
}

/// Every node of one rule for ∫ g(v) v_z dωv over the upper hemisphere, as `visit(v, weight)`
/// with the integral ≈ Σ weight·g(v) (the weight holds v_z, the Jacobian and the symmetry
/// factor; v_z > 0 always). `fixed` is u, the direction held fixed. `symmetric` may be set when
/// u_y = 0 and g is even in v_y: the azimuth then runs over half the circle, doubled. None once
/// `cancel` is raised (polled once per ring, at most `rule.azimuthal` nodes apart); else the
/// rings placed (each visits at most `rule.azimuthal` nodes), or [`NO_RINGS`] for the slope
/// rule of [`Lobe::Slopes`].
#[inline(always)]
fn visit_nodes<V>(
    lobe: &Lobe<'_>,
    fixed: DVec3,
    symmetric: bool,
    rule: Rule,
    cancel: Option<&AtomicBool>,
    memo: &mut RingMemo,
    visit: &mut V,
) -> Option<usize>
where
    V: FnMut(DVec3, f64),
{
    // Polled once per ring (at most `rule.azimuthal` evaluations apart).
    let cancelled = || cancel.is_some_and(|c| c.load(Ordering::Relaxed));
    let u = fixed;
    let Some((space, radial)) = layout(lobe, u) else {
        let Lobe::Slopes { width_x, width_y } = *lobe else {
            return Some(0);
        };
        slopes_nodes(u, width_x, width_y, symmetric, rule, cancel, visit)?;
        return Some(NO_RINGS);
    };
    let symmetry_factor = if symmetric { 2.0 } else { 1.0 };
    let gl_phi = GaussLegendre::get(rule.azimuthal);
    let placed;
    match space {
        Space::Direct { axis } => {
            // t2 ⟂ the plane of axis and y-ish so that t2 = +y when the axis is in the x–z
            // plane; then ψ → −ψ is v_y → −v_y.
            let mut t1 = DVec3::Y.cross(axis);
            if t1.length_squared() < 1e-24 {
                t1 = DVec3::X;
            }
            let t1 = t1.normalize();
            let t2 = axis.cross(t1);
            // Rings about the axis are whole up to π/2 − θa and gone beyond π/2 + θa.
            let (partial, end) = horizon_edges(space, u);
            let rings = memo.rings(radial, rule.radial, partial, end);
            placed = rings.len();
            for ring in rings.iter() {
                if cancelled() {
                    return None;
                }
                // v_z = cos β a_z + sin β (cos ψ t1_z + sin ψ t2_z).
                let a = ring.cos * axis.z;
                let b = ring.sin * t1.z;
                let c = if symmetric { 0.0 } else { ring.sin * t2.z };
                let Some((start, len)) = arc(a, b, c, symmetric) else {
                    continue;
                };
                let ring_weight = ring.weight * symmetry_factor;
                for (psi, w) in gl_phi.on(start, start + len) {
                    let (sp, cp) = sin_cos(psi);
                    let v = axis * ring.cos + (t1 * cp + t2 * sp) * ring.sin;
                    if v.z <= 0.0 {
                        continue;
                    }
                    visit(v, w * v.z * ring_weight);
                }
            }
        }
        Space::Half => {
            // v above the horizon for every φ up to θh = π/4 − θu/2, for none beyond π/4 + θu/2.
            let (partial, end) = horizon_edges(space, u);
            let half_circle = half_circle_sin_cos(rule.azimuthal);
            // An arc's sines and cosines, and a cut arc's azimuths and weights (its pieces
            // share the ring's nodes): buffers kept in the memo between rules.
            let mut arcs = std::mem::take(&mut memo.arcs);
            arcs.resize(rule.azimuthal);
            let ArcBuffers {
                sin_cos: arc_sin_cos,
                phi: arc_phi,
                weight: arc_w,
            } = &mut arcs;
            let mut arc_pieces = [(0.0, 0.0, 0usize); 4];
            let v_cavity = matches!(lobe, Lobe::VCavity(_));
            if v_cavity && symmetric && !memo.kinks_found {
                memo.kink_edges = v_cavity_ring_edges(u, end);
                memo.kinks_found = true;
            }
            let rings = memo.rings(radial, rule.radial, partial, end);
            let cut = v_cavity && symmetric;
            let cuts = if cut {
                memo.arc_cuts(rule.radial, &rings, u)
            } else {
                Arc::default()
            };
            placed = rings.len();
            for (r, ring) in rings.iter().enumerate() {
                if cancelled() {
                    return None;
                }
                let (start, len) = if cut {
                    match cuts[r] {
                        Some(c) => (c.start, c.len),
                        None => continue,
                    }
                } else {
                    match ring_arc(ring, u, symmetric) {
                        Some(a) => a,
                        None => continue,
                    }
                };
                let ring_weight = ring.weight * symmetry_factor;
                if let Some(Some(ring_cuts)) = cut.then(|| cuts[r]) {
                    let pieces = share_nodes(&ring_cuts, rule.azimuthal, &mut arc_pieces);
                    if pieces > 1 {
                        // The pieces' azimuths and weights first, then their sines and cosines
                        // in one loop (it vectorises), then the visits.
                        let mut count = 0;
                        for &(a, b, k) in &arc_pieces[..pieces] {
                            let large;
                            let gl_k = match GaussLegendre::small(k) {
                                Some(rule) => rule,
                                None => {
                                    large = GaussLegendre::get(k);
                                    &large
                                }
                            };
                            for (phi, w) in gl_k.on(a, b) {
                                (arc_phi[count], arc_w[count]) = (phi, w);
                                count += 1;
                            }
                        }
                        let (phis, ws) = (&arc_phi[..count], &arc_w[..count]);
                        for (slot, &phi) in arc_sin_cos.iter_mut().zip(phis) {
                            *slot = sin_cos(phi);
                        }
                        for (&sin_cos_phi, &w) in arc_sin_cos.iter().zip(ws) {
                            visit_half(u, ring, sin_cos_phi, w, ring_weight, visit);
                        }
                        continue;
                    }
                }
                // A whole half circle (the common case near the normal) reuses the rule's
                // cached sines and cosines; an arc's are computed for all its nodes in one
                // loop, apart from the visits, so that it vectorises.
                let whole = symmetric && start == 0.0 && len == PI;
                let (mid, half) = (start + 0.5 * len, 0.5 * len);
                let sin_cos_phi: &[(f64, f64)] = if whole {
                    &half_circle
                } else {
                    for (slot, x) in arc_sin_cos.iter_mut().zip(&gl_phi.nodes) {
                        *slot = sin_cos(mid + half * x);
                    }
                    &arc_sin_cos[..]
                };
                for (&sin_cos_phi, w) in sin_cos_phi.iter().zip(&gl_phi.weights) {
                    visit_half(u, ring, sin_cos_phi, half * w, ring_weight, visit);
                }
            }
            memo.arcs = arcs;
        }
    }
    Some(placed)
}

/// The arc of azimuths of a ring of h whose v = 2(u·h)h − u is above the horizon, as
/// (start, length); None when there is none.
#[inline(always)]
fn ring_arc(ring: &Ring, u: DVec3, symmetric: bool) -> Option<(f64, f64)> {
    // v_z > 0 ⇔ u_z cos 2θh + 2 cos θh sin θh (u_x cos φ + u_y sin φ) > 0.
    let cos2 = ring.cos * ring.cos - ring.sin * ring.sin;
    let s2 = 2.0 * ring.cos * ring.sin;
    let a = u.z * cos2;
    let b = s2 * u.x;
    let c = if symmetric { 0.0 } else { s2 * u.y };
    arc(a, b, c, symmetric)
}

/// One node of a half-vector rule: h on `ring` at the azimuth of (sin φ, cos φ), visited as
/// the free direction v = 2(u·h)h − u with dωv = 4(u·h) dωh, when both h and v face their
/// sides (`w_phi`: the azimuth rule's weight on its arc).
#[inline(always)]
fn visit_half<V: FnMut(DVec3, f64)>(
    u: DVec3,
    ring: &Ring,
    (sp, cp): (f64, f64),
    w_phi: f64,
    ring_weight: f64,
    visit: &mut V,
) {
    let h = DVec3::new(ring.sin * cp, ring.sin * sp, ring.cos);
    if let Some((v, u_dot_h)) = reflected(u, h) {
        visit(v, w_phi * v.z * 4.0 * u_dot_h * ring_weight);
    }
}

/// The free direction v = 2(u·h)h − u of a half vector h, with u·h, when both h and v face
/// their sides (u·h > 0, v above the horizon); dωv = 4(u·h) dωh.
#[inline(always)]
fn reflected(u: DVec3, h: DVec3) -> Option<(DVec3, f64)> {
    let u_dot_h = u.dot(h);
    if u_dot_h <= 0.0 {
        return None;
    }
    let v = h * (2.0 * u_dot_h) - u;
    (v.z > 0.0).then_some((v, u_dot_h))
}

/// The polar angles θh in (0, `end`) where a V-cavity kink
/// ([`crate::microfacet::shadowing::v_cavity_kinks`]) reaches φ = 0 or φ = π on its ring of h
/// (u in the x–z plane, u·h = cos(θh ∓ θu) there), i.e. enters or leaves the ring: the roots
/// of c_k(θh) − cos(θh ∓ θu). Two of the three kinks have them in closed form: u_z/cos θh
/// meets cos(θh − θu) at θh = θu, 2 cos θh u_z meets cos(θh + θu) at θh = 90° − θu, each a kink
/// only on its side of 45°. The third, 2 cos θh u_z/(4 cos²θh − 1) (below 45°), is bracketed
/// on a scan of 64 steps and bisected.
fn v_cavity_ring_edges(u: DVec3, end: f64) -> Vec<f64> {
    let mut out = Vec::new();
    if u.x <= 1e-9 || end <= 0.0 {
        return out;
    }
    // u is a unit vector in the x–z plane: (sin θu, 0, cos θu).
    let (sin_u, cos_u) = (u.x, u.z);
    let theta_u = sin_u.atan2(cos_u);
    if theta_u > FRAC_PI_4 {
        out.extend(
            [theta_u, FRAC_PI_2 - theta_u]
                .into_iter()
                .filter(|&t| t < end),
        );
    }
    const SIGNS: [f64; 2] = [-1.0, 1.0];
    // g_s(θ) = c_2(θ) − cos(θ + s θu) for both signs; c_2's pole (4 cos²θh = 1) is at 60°,
    // outside the scan, so every sign change is a root.
    let both = |theta: f64| -> [f64; 2] {
        let (sin_t, cos_t) = sin_cos(theta);
        let c = crate::microfacet::shadowing::v_cavity_kinks(cos_t, cos_u)[2];
        SIGNS.map(|sign| c - (cos_t * cos_u - sign * sin_t * sin_u))
    };
    const STEPS: usize = 64;
    let top = end.min(FRAC_PI_4);
    let at = |i: usize| top * (i as f64 + 0.5) / (STEPS as f64 + 1.0);
    let mut prev = (at(0), both(at(0)));
    for i in 1..=STEPS {
        let x = at(i);
        let gx = both(x);
        for (j, (&g0, &g1)) in prev.1.iter().zip(&gx).enumerate() {
            if !(g0.is_finite() && g1.is_finite()) || g0.signum() == g1.signum() {
                continue;
            }
            let g = |theta: f64| both(theta)[j];
            let (mut lo, mut hi) = (prev.0, x);
            for _ in 0..50 {
                let mid = 0.5 * (lo + hi);
                if g(mid).signum() == g0.signum() {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            out.push(0.5 * (lo + hi));
        }
        prev = (x, gx);
    }
    // At 45° the kinks trade places (`v_cavity_kinks`): the arc's pieces change there too.
    if FRAC_PI_4 < end {
        out.push(FRAC_PI_4);
    }
    out.sort_by(|a, b| a.total_cmp(b));
    out.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    out.truncate(MAX_KINK_EDGES);
    out
}

/// The most kink edges a radial rule takes ([`v_cavity_ring_edges`]; [`max_rings`] counts
/// them).
const MAX_KINK_EDGES: usize = 4;

/// Where the arc [start, start + len] ⊂ [0, π] of a ring of h (symmetric case: u in the x–z
/// plane) is cut by the V-cavity kinks inside it: its piece edges, the arc's ends included.
/// It depends on the ring and u only, so the rules that share a ring share it
/// ([`RingMemo::arc_cuts`]).
#[derive(Clone, Copy, Debug)]
struct ArcCuts {
    /// The arc, as `arc` gave it.
    start: f64,
    len: f64,
    edges: [f64; 5],
    /// Pieces (edges − 1); 1 when nothing cuts the arc.
    pieces: usize,
}

fn arc_cuts(ring: &Ring, u: DVec3, start: f64, len: f64) -> ArcCuts {
    let mut edges = [start; 5];
    edges[1] = start + len;
    let uncut = ArcCuts {
        start,
        len,
        edges,
        pieces: 1,
    };
    // On the ring u·h = sin θh u_x cos φ + cos θh u_z.
    let slope = ring.sin * u.x;
    if slope <= 1e-12 || len <= 0.0 {
        return uncut;
    }
    let end = start + len;
    let mut cuts = [0.0f64; 3];
    let mut count = 0;
    for c in crate::microfacet::shadowing::v_cavity_kinks(ring.cos, u.z) {
        let cos_phi = (c - ring.cos * u.z) / slope;
        if c > 0.0 && cos_phi.abs() < 1.0 {
            let phi = cos_phi.acos();
            // Cuts within 1e-9 of an end or of each other would make pieces of no width.
            if phi > start + 1e-9 && phi < end - 1e-9 {
                cuts[count] = phi;
                count += 1;
            }
        }
    }
    let cuts = &mut cuts[..count];
    cuts.sort_by(|a, b| a.total_cmp(b));
    let mut n_edges = 1;
    for &c in cuts.iter() {
        if c > edges[n_edges - 1] + 1e-9 {
            edges[n_edges] = c;
            n_edges += 1;
        }
    }
    edges[n_edges] = end;
    ArcCuts {
        start,
        len,
        edges,
        pieces: n_edges,
    }
}

/// The arc [start, start + len] ⊂ [0, π] of a ring of h (symmetric case: u in the x–z
/// plane), cut at the V-cavity kinks that fall inside it, as up to four pieces (from, to,
/// nodes) written into `pieces`; returns how many. The ring's `nodes` are shared out: a
/// floor of nodes/(2·pieces) each (at least one), the rest in proportion to the pieces'
/// lengths (largest remainders first), so the ring visits exactly as many nodes as an uncut one and every bound on a rule's work holds.
/// Returns 1 (not cut) when there is no kink inside or fewer nodes than pieces.
#[cfg(test)]
fn kinked_arc(
    ring: &Ring,
    u: DVec3,
    start: f64,
    len: f64,
    nodes: usize,
    pieces: &mut [(f64, f64, usize); 4],
) -> usize {
    share_nodes(&arc_cuts(ring, u, start, len), nodes, pieces)
}

/// [`kinked_arc`] from the arc's cuts: the pieces and their nodes.
#[inline]
fn share_nodes(cuts: &ArcCuts, nodes: usize, pieces: &mut [(f64, f64, usize); 4]) -> usize {
    let (edges, len) = (cuts.edges, cuts.len);
    let n_pieces = cuts.pieces;
    if n_pieces < 2 || nodes < n_pieces {
        return 1;
    }
    // Shares: a floor each that grows with the ring's nodes (a thin piece next to the horizon
    // can hold all of G's fall, and the azimuthal check must refine it too), the rest by
    // length (largest remainder).
    let floor = (nodes / (2 * n_pieces)).max(1);
    // One division per ring, not per piece (this runs for every ring of every rule).
    let spare_per_length = (nodes - floor * n_pieces) as f64 / len;
    let mut given = 0;
    let mut remainders = [(0.0f64, 0usize); 4];
    for k in 0..n_pieces {
        let share = spare_per_length * (edges[k + 1] - edges[k]);
        // share ≥ 0: truncation is its floor.
        let whole = share as usize;
        pieces[k] = (edges[k], edges[k + 1], floor + whole);
        given += floor + whole;
        remainders[k] = (share - whole as f64, k);
    }
    // Largest remainder first, ties to the earlier piece (an insertion sort of ≤ 4).
    let remainders = &mut remainders[..n_pieces];
    for i in 1..remainders.len() {
        let mut j = i;
        while j > 0 && remainders[j].0.total_cmp(&remainders[j - 1].0).is_gt() {
            remainders.swap(j, j - 1);
            j -= 1;
        }
    }
    for &(_, k) in remainders.iter().take(nodes - given) {
        pieces[k].2 += 1;
    }
    n_pieces
}

/// (sin x, cos x) for |x| ≤ 4π (the azimuths of the rules), within about 1 ulp: x is reduced
/// by the nearest multiple k of π/2 (π/2 in two parts, Cody–Waite, so the reduction adds
/// below 1e-20 here), and the Taylor series of sin and cos on |r| ≤ π/4 stop at r¹⁷ and r¹⁸,
/// whose next terms are below 1e-19. Several times faster than the library's, which
/// dominated node placement.
#[inline(always)]
fn sin_cos(x: f64) -> (f64, f64) {
    const PIO2_HI: f64 = FRAC_PI_2; // π/2 rounded to f64
    const PIO2_LO: f64 = 6.123_233_995_736_766e-17; // π/2 − PIO2_HI
                                                    // 1/3!, 1/5!, …, 1/17! and 1/2!, 1/4!, …, 1/18!.
    const SIN: [f64; 8] = [
        1.0 / 6.0,
        1.0 / 120.0,
        1.0 / 5_040.0,
        1.0 / 362_880.0,
        1.0 / 39_916_800.0,
        1.0 / 6_227_020_800.0,
        1.0 / 1_307_674_368_000.0,
        1.0 / 355_687_428_096_000.0,
    ];
    const COS: [f64; 9] = [
        1.0 / 2.0,
        1.0 / 24.0,
        1.0 / 720.0,
        1.0 / 40_320.0,
        1.0 / 3_628_800.0,
        1.0 / 479_001_600.0,
        1.0 / 87_178_291_200.0,
        1.0 / 20_922_789_888_000.0,
        1.0 / 6_402_373_705_728_000.0,
    ];
    // Round to nearest by adding and removing 1.5·2⁵² (exact for |k| < 2⁵¹): no library call,
    // so a ring's loop over its nodes stays inline and vectorises.
    const ROUND: f64 = 6_755_399_441_055_744.0;
    let shifted = x * std::f64::consts::FRAC_2_PI + ROUND;
    let k = shifted - ROUND;
    let r = (x - k * PIO2_HI) - k * PIO2_LO;
    let r2 = r * r;
    let mut s = 0.0;
    for coefficient in SIN.iter().rev() {
        s = coefficient - r2 * s;
    }
    let mut c = 0.0;
    for coefficient in COS.iter().rev() {
        c = coefficient - r2 * c;
    }
    let sin_r = r - r * r2 * s;
    let cos_r = 1.0 - r2 * c;
    // The quadrant k mod 4 is in the low bits of `shifted` (its last place is 1 and 1.5·2⁵² ≡
    // 0 mod 4), so no float-to-integer conversion (AVX2 has none for f64 lanes); then
    // selects and sign flips, not a jump table: (s, c), (c, −s), (−s, −c), (−c, s).
    let q = shifted.to_bits() & 3;
    let (s_q, c_q) = if q & 1 == 1 {
        (cos_r, sin_r)
    } else {
        (sin_r, cos_r)
    };
    let s_flip = (q & 2) << 62;
    let c_flip = ((q + 1) & 2) << 62;
    (
        f64::from_bits(s_q.to_bits() ^ s_flip),
        f64::from_bits(c_q.to_bits() ^ c_flip),
    )
}

/// (sin φ, cos φ) per node of a rule.
type SinCosTable = Arc<Vec<(f64, f64)>>;

/// Rules below this many nodes have their [`SinCosTable`]s in lock-free arrays (the rules
/// tables use, as in `GaussLegendre::get`).
const SMALL_TABLES: usize = 1025;

/// (sin x, cos x) at the nodes x of the n-point Gauss–Legendre rule on [0, `span`], from
/// `cache` when n is small, computed once per n.
fn sin_cos_table(
    cache: &'static [OnceLock<SinCosTable>; SMALL_TABLES],
    n: usize,
    span: f64,
) -> SinCosTable {
    let compute = || -> SinCosTable {
        Arc::new(
            GaussLegendre::get(n)
                .on(0.0, span)
                .map(|(x, _)| x.sin_cos())
                .collect(),
        )
    };
    match cache.get(n) {
        Some(slot) => slot.get_or_init(compute).clone(),
        None => compute(),
    }
}

/// (sin φ, cos φ) of the n-point Gauss–Legendre rule on [0, π].
fn half_circle_sin_cos(n: usize) -> SinCosTable {
    static CACHE: [OnceLock<SinCosTable>; SMALL_TABLES] = [const { OnceLock::new() }; SMALL_TABLES];
    sin_cos_table(&CACHE, n, PI)
}

/// (sin(πt/2), cos(πt/2)) at the nodes t of the n-point rule on [0, 1]: the sin² map of an
/// inverse-CDF panel of n nodes, the same for every panel of every ring.
fn panel_sin_cos(n: usize) -> SinCosTable {
    static CACHE: [OnceLock<SinCosTable>; SMALL_TABLES] = [const { OnceLock::new() }; SMALL_TABLES];
    sin_cos_table(&CACHE, n, FRAC_PI_2)
}

/// ∫ g(v) v_z dωv with one rule (no error estimate), through [`visit_nodes`].
fn integrate_once<G>(
    lobe: &Lobe<'_>,
    fixed: DVec3,
    symmetric: bool,
    rule: Rule,
    g: &G,
    cancel: Option<&AtomicBool>,
) -> Option<[f64; 3]>
where
    G: Fn(DVec3) -> [f64; 3] + ?Sized,
{
    let mut sum = [0.0f64; 3];
    visit_nodes(
        lobe,
        fixed,
        symmetric,
        rule,
        cancel,
        &mut RingMemo::default(),
        &mut |v, w| {
            let val = g(v);
            for ch in 0..3 {
                sum[ch] += val[ch] * w;
            }
        },
    )?;
    Some(sum)
}

/// The nodes of [`integrate_rule`]'s rule, for callers that evaluate them in batches:
/// `visit(v, weight)` with ∫ g(v) cos θv dωv ≈ Σ weight·g(v). Same arguments and cancellation
/// as [`integrate_rule`]; returns the rings placed ([`NO_RINGS`] for the slope rule). With
/// twice the radial nodes a rule places at most twice the rings plus one per panel
/// ([`MAX_PANELS`]): every panel's share and floor at most double, rounded up.
#[inline(always)]
pub fn rule_nodes<V>(
    lobe: &Lobe<'_>,
    fixed: DVec3,
    symmetric: bool,
    rule: Rule,
    cancel: &AtomicBool,
    memo: &mut RingMemo,
    mut visit: V,
) -> Option<usize>
where
    V: FnMut(DVec3, f64),
{
    let symmetric = symmetric && fixed.y == 0.0;
    visit_nodes(lobe, fixed, symmetric, rule, Some(cancel), memo, &mut visit)
}

/// What the rules of one lobe seen from one fixed direction share, kept between calls of
/// [`rule_nodes`] with the same lobe and direction: the CDF of the horizon edges (a bisection
/// on the sampler for distributions without a closed-form CDF). Start each lobe and direction
/// with a new one.
#[derive(Clone, Debug, Default)]
pub struct RingMemo {
    cdf_edges: Option<Vec<f64>>,
    /// Polar angles of h where a kink of the integrand's azimuth enters or leaves a ring's arc
    /// (V-cavity, [`v_cavity_ring_edges`]): the ring integral has an algebraic singularity
    /// there, so each is a panel edge of the radial rule.
    kink_edges: Vec<f64>,
    /// Whether `kink_edges` has been set for this lobe and direction.
    kinks_found: bool,
    /// The rings placed so far, by radial node count (a rule and its azimuthal check share
    /// them).
    rings: Vec<(usize, Arc<Vec<Ring>>)>,
    /// Per ring of those (same order), the V-cavity cuts of its arc (None: no arc).
    cuts: Vec<(usize, Arc<Vec<Option<ArcCuts>>>)>,
    /// Buffers, kept with their room from one direction to the next ([`RingMemo::reset`]):
    /// a rule's panel edges, rings and arcs.
    edges: Vec<f64>,
    spare_rings: Vec<Vec<Ring>>,
    arcs: ArcBuffers,
}

/// The most ring vectors a [`RingMemo`] keeps for reuse, and the most rings each may hold
/// room for (a 1024-node radial rule's bound, [`max_rings`]): at most 8 × 6,400 rings of
/// 24 bytes, 1.2 MB per thread.
const SPARE_RINGS: usize = 8;
const SPARE_RING_ROOM: usize = 6_400;

/// Per-node buffers of one ring's arc: its sines and cosines, and a cut arc's azimuths and
/// weights.
#[derive(Clone, Debug, Default)]
struct ArcBuffers {
    sin_cos: Vec<(f64, f64)>,
    phi: Vec<f64>,
    weight: Vec<f64>,
}

impl ArcBuffers {
    /// `n` slots each (values left from an earlier arc are overwritten before they are read).
    fn resize(&mut self, n: usize) {
        self.sin_cos.resize(n, (0.0, 0.0));
        self.phi.resize(n, 0.0);
        self.weight.resize(n, 0.0);
    }
}

impl RingMemo {
    /// Starts a new lobe or direction, keeping the buffers' room (no allocation per texel).
    pub fn reset(&mut self) {
        self.cdf_edges = None;
        self.kink_edges.clear();
        self.kinks_found = false;
        self.cuts.clear();
        for (_, rings) in self.rings.drain(..) {
            // A few vectors of a table's usual size are kept; one of a huge rule is let go,
            // so that what a thread keeps stays small.
            if let Ok(rings) = Arc::try_unwrap(rings) {
                if self.spare_rings.len() < SPARE_RINGS && rings.capacity() <= SPARE_RING_ROOM {
                    self.spare_rings.push(rings);
                }
            }
        }
    }

    /// The rings of `n` radial nodes, placed once.
    fn rings(&mut self, radial: Radial<'_>, n: usize, partial: f64, end: f64) -> Arc<Vec<Ring>> {
        if let Some((_, r)) = self.rings.iter().find(|(m, _)| *m == n) {
            return r.clone();
        }
        let room = self.spare_rings.pop().unwrap_or_default();
        let placed = Arc::new(rings(radial, n, partial, end, self, room));
        self.rings.push((n, placed.clone()));
        placed
    }

    /// The cut arcs of `rings` (the rings of `n` radial nodes, symmetric case), found once.
    fn arc_cuts(&mut self, n: usize, rings: &[Ring], u: DVec3) -> Arc<Vec<Option<ArcCuts>>> {
        if let Some((_, c)) = self.cuts.iter().find(|(m, _)| *m == n) {
            return c.clone();
        }
        let found: Vec<Option<ArcCuts>> = rings
            .iter()
            .map(|ring| {
                let (start, len) = ring_arc(ring, u, true)?;
                Some(arc_cuts(ring, u, start, len))
            })
            .collect();
        let found = Arc::new(found);
        self.cuts.push((n, found.clone()));
        found
    }
}

/// An upper bound of the rings (outer nodes) of a rule with `radial` outer nodes, for the
/// lobes tables integrate ([`Lobe::Microfacet`], [`Lobe::Diffuse`]) and graded ones: an
/// inverse-CDF rule has at most 15 panels (0, two horizon edges, [`MAX_KINK_EDGES`] kink
/// edges, 9 tail edges), each with its share of the nodes rounded up (n + 15 together) or its
/// floor (at most n/3, [`panel_nodes`]); a graded rule at most [`MAX_PANELS`] panels of at
/// least 2 nodes.
pub fn max_rings(radial: usize) -> usize {
    const PANELS: usize = 11 + MAX_KINK_EDGES;
    let inverse_cdf = radial + PANELS + PANELS * (radial / 3);
    let graded = (radial + 33).max(66);
    inverse_cdf.max(graded)
}

/// The slope rule of [`Lobe::Slopes`] has rays, not rings ([`rule_nodes`]).
pub const NO_RINGS: usize = usize::MAX;

/// The most panels of an outer rule (a graded one; an inverse-CDF rule has at most 15).
pub const MAX_PANELS: usize = 33;

/// cos 30°: the fixed direction's polar angle up to which [`Lobe::Slopes`] uses the stretched
/// slope rule.
const SLOPES_MIN_COS: f64 = 0.866_025_403_784_438_6;

/// The slope-space rule of [`Lobe::Slopes`]. The half vector is h ∝ (s_x, s_y, 1) with
/// s = ρ (w_x cos ψ, w_y sin ψ), dωh = cos³θh ds_x ds_y = w_x w_y ρ cos³θh dρ dψ. The free
/// direction v = 2(u·h)h − u is above the horizon exactly for s in the disk
/// |s − (u_x, u_y)/u_z| < 1/u_z, which contains s = 0, so every ray ψ runs from ρ = 0 to its
/// exit ρ_max(ψ), on panels [0, ½], [½, 1], [1, 2], … (the lobe's scale is ρ = 1).
fn slopes_nodes<V>(
    u: DVec3,
    width_x: f64,
    width_y: f64,
    symmetric: bool,
    rule: Rule,
    cancel: Option<&AtomicBool>,
    visit: &mut V,
) -> Option<()>
where
    V: FnMut(DVec3, f64),
{
    let (wx, wy) = (width_x.clamp(1e-9, 1e3), width_y.clamp(1e-9, 1e3));
    let center = (u.x / u.z, u.y / u.z);
    let r2 = 1.0 / (u.z * u.z);
    let c2_minus_r2 = center.0 * center.0 + center.1 * center.1 - r2;
    let (psi_end, factor) = if symmetric {
        (PI, 2.0)
    } else {
        (2.0 * PI, 1.0)
    };
    let gl_psi = GaussLegendre::get(rule.azimuthal);
    let gl_rho = GaussLegendre::get(rule.radial.div_ceil(8).max(1));
    for (psi, w_psi) in gl_psi.on(0.0, psi_end) {
        if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
            return None;
        }
        let (sp, cp) = psi.sin_cos();
        let e = (wx * cp, wy * sp);
        let ee = e.0 * e.0 + e.1 * e.1;
        let ec = e.0 * center.0 + e.1 * center.1;
        let rho_max = (ec + (ec * ec - ee * c2_minus_r2).max(0.0).sqrt()) / ee;
        let mut lo = 0.0;
        let mut hi = 0.5f64.min(rho_max);
        while lo < rho_max {
            for (rho, w_rho) in gl_rho.on(lo, hi) {
                let s = (rho * e.0, rho * e.1);
                let n2 = 1.0 + s.0 * s.0 + s.1 * s.1;
                let inv_n = 1.0 / n2.sqrt();
                let h = DVec3::new(s.0 * inv_n, s.1 * inv_n, inv_n);
                let Some((v, u_dot_h)) = reflected(u, h) else {
                    continue;
                };
                let w = w_rho * v.z * 4.0 * u_dot_h * wx * wy * rho * inv_n * inv_n * inv_n;
                visit(v, w * w_psi * factor);
            }
            lo = hi;
            hi = (hi * 2.0).min(rho_max);
        }
    }
    Some(())
}

/// ∫ g(v) cos θv dωv over the upper hemisphere of v, with u = `fixed` held fixed, nodes placed
/// for `lobe`, and the error estimate |rule − halved rule| per channel.
///
/// `g` must be 0 wherever the lobe's geometry is invalid only through the horizon (it is
/// never called with v_z ≤ 0). Set `symmetric` only when u_y = 0 and g(v) is even in v_y
/// (isotropic models with u in the x–z plane).
pub fn integrate<G>(lobe: &Lobe<'_>, fixed: DVec3, symmetric: bool, rule: Rule, g: &G) -> Estimate
where
    G: Fn(DVec3) -> [f64; 3] + ?Sized,
{
    let never = AtomicBool::new(false);
    integrate_cancellable(lobe, fixed, symmetric, rule, g, &never).unwrap_or_default()
}

/// [`integrate`], giving up (None) once `cancel` is raised; it is polled once per ring of
/// the outer rule, i.e. at most `rule.azimuthal` integrand evaluations apart.
pub fn integrate_cancellable<G>(
    lobe: &Lobe<'_>,
    fixed: DVec3,
    symmetric: bool,
    rule: Rule,
    g: &G,
    cancel: &AtomicBool,
) -> Option<Estimate>
where
    G: Fn(DVec3) -> [f64; 3] + ?Sized,
{
    let fine = integrate_rule(lobe, fixed, symmetric, rule, g, cancel)?;
    let coarse = integrate_rule(lobe, fixed, symmetric, rule.halved(), g, cancel)?;
    let mut error = [0.0; 3];
    for c in 0..3 {
        error[c] = (fine[c] - coarse[c]).abs();
    }
    Some(Estimate { value: fine, error })
}

/// The integral of [`integrate`] with this one rule and no error estimate (callers that
/// compare several rules themselves); None once `cancel` is raised (polled once per ring).
pub fn integrate_rule<G>(
    lobe: &Lobe<'_>,
    fixed: DVec3,
    symmetric: bool,
    rule: Rule,
    g: &G,
    cancel: &AtomicBool,
) -> Option<[f64; 3]>
where
    G: Fn(DVec3) -> [f64; 3] + ?Sized,
{
    let symmetric = symmetric && fixed.y == 0.0;
    integrate_once(lobe, fixed, symmetric, rule, g, Some(cancel))
}

/// ∫ D(h) cos θh dωh over the upper hemisphere of h on the rings tables use (D's inverse CDF, or
/// its ring map): `projected_area()` for a correct sampler or map, up to the rule's error. The normalisation test of `docs/models/README.md`
/// §5, test 4.
pub fn projected_area(d: &dyn Distribution, rule: Rule) -> Estimate {
    let once = |rule: Rule| -> f64 {
        let mut sum = 0.0;
        let gl_phi = GaussLegendre::get(rule.azimuthal);
        let phi_sum: f64 = gl_phi.on(0.0, 2.0 * PI).map(|(_, w)| w).sum();
        // Rings from the sampler: weight = dωh/(dt dφ); the integrand is D cos θh.
        for ring in rings(
            Radial::InverseCdf { d, v_cavity: false },
            rule.radial,
            FRAC_PI_2,
            FRAC_PI_2,
            &mut RingMemo::default(),
            Vec::new(),
        ) {
            let tan2 = ring.sin * ring.sin / (ring.cos * ring.cos);
            sum += d.d(tan2) * ring.cos * ring.weight * phi_sum;
        }
        sum
    };
    let fine = once(rule);
    let coarse = once(rule.halved());
    Estimate {
        value: [fine; 3],
        error: [(fine - coarse).abs(); 3],
    }
}

/// ∫ D(h) cos θh dωh over θh ∈ [0, θmax] on a plain graded θh grid, independent of the
/// sampler: with θmax = π/2 it checks D's normalisation, and with θmax = θ(u) from
/// `sample_tan2(u)` it checks the sampler (the result must be u·area). `width` is where D has
/// fallen to 1/e (about the roughness).
pub fn projected_area_direct(
    d: &dyn Distribution,
    width: f64,
    theta_max: f64,
    rule: Rule,
) -> Estimate {
    let once = |rule: Rule| -> f64 {
        let mut sum = 0.0;
        for ring in rings(
            Radial::Graded {
                width,
                max: theta_max,
            },
            rule.radial,
            theta_max,
            theta_max,
            &mut RingMemo::default(),
            Vec::new(),
        ) {
            if ring.cos <= 0.0 {
                continue;
            }
            let tan2 = ring.sin * ring.sin / (ring.cos * ring.cos);
            sum += d.d(tan2) * ring.cos * ring.weight * 2.0 * PI;
        }
        sum
    };
    let fine = once(rule);
    let coarse = once(rule.halved());
    Estimate {
        value: [fine; 3],
        error: [(fine - coarse).abs(); 3],
    }
}

/// ∫ D(h) max(0, u·h) dωh over the upper hemisphere of h (through D's inverse CDF, the azimuth
/// on the arc where u·h > 0). For a normalised D with Smith Λ it equals cos θu (1 + Λ(u)): the
/// visible-area identity behind the weak white furnace test (Heitz 2014).
pub fn visible_projected_area(d: &dyn Distribution, u: DVec3, rule: Rule) -> Estimate {
    let theta_u = u.x.hypot(u.y).atan2(u.z);
    let symmetric = u.y == 0.0;
    let once = |rule: Rule| -> f64 {
        let gl_phi = GaussLegendre::get(rule.azimuthal);
        let factor = if symmetric { 2.0 } else { 1.0 };
        let mut sum = 0.0;
        for ring in rings(
            Radial::InverseCdf { d, v_cavity: false },
            rule.radial,
            FRAC_PI_2 - theta_u,
            FRAC_PI_2,
            &mut RingMemo::default(),
            Vec::new(),
        ) {
            let tan2 = ring.sin * ring.sin / (ring.cos * ring.cos);
            let dval = d.d(tan2);
            let a = u.z * ring.cos;
            let b = u.x * ring.sin;
            let c = if symmetric { 0.0 } else { u.y * ring.sin };
            let Some((start, len)) = arc(a, b, c, symmetric) else {
                continue;
            };
            let mut ring_sum = 0.0;
            for (phi, w) in gl_phi.on(start, start + len) {
                let (sp, cp) = phi.sin_cos();
                let h = DVec3::new(ring.sin * cp, ring.sin * sp, ring.cos);
                ring_sum += w * u.dot(h).max(0.0);
            }
            sum += ring_sum * dval * ring.weight * factor;
        }
        sum
    };
    let fine = once(rule);
    let coarse = once(rule.halved());
    Estimate {
        value: [fine; 3],
        error: [(fine - coarse).abs(); 3],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed-form kink edges and the shortened scan find the edges the full scan of all
    /// three kinks finds (the former method, kept here as the independent reference: 128 steps
    /// over (0, end), bisection, poles told apart by their residual), within 1e-9, for views
    /// from the normal to grazing.
    #[test]
    fn kink_edges_match_a_scan_of_every_kink() {
        fn scanned(u: DVec3, end: f64) -> Vec<f64> {
            let mut out = Vec::new();
            if u.x <= 1e-9 || end <= 0.0 {
                return out;
            }
            let (sin_u, cos_u) = (u.x, u.z);
            let all = |theta: f64| -> [[f64; 2]; 3] {
                let (sin_t, cos_t) = theta.sin_cos();
                let kinks = crate::microfacet::shadowing::v_cavity_kinks(cos_t, cos_u);
                kinks.map(|c| [-1.0, 1.0].map(|sign| c - (cos_t * cos_u - sign * sin_t * sin_u)))
            };
            let steps = 128;
            let at = |i: usize| end * (i as f64 + 0.5) / (steps as f64 + 1.0);
            for i in 1..=steps {
                let (a, b) = (at(i - 1), at(i));
                let (ga, gb) = (all(a), all(b));
                for k in 0..3 {
                    for j in 0..2 {
                        let (g0, g1) = (ga[k][j], gb[k][j]);
                        if !(g0.is_finite() && g1.is_finite()) || g0.signum() == g1.signum() {
                            continue;
                        }
                        let (mut lo, mut hi) = (a, b);
                        for _ in 0..60 {
                            let mid = 0.5 * (lo + hi);
                            if all(mid)[k][j].signum() == g0.signum() {
                                lo = mid;
                            } else {
                                hi = mid;
                            }
                        }
                        let root = 0.5 * (lo + hi);
                        if all(root)[k][j].abs() < 1e-6 {
                            out.push(root);
                        }
                    }
                }
            }
            if FRAC_PI_4 < end {
                out.push(FRAC_PI_4);
            }
            out.sort_by(|a, b| a.total_cmp(b));
            out.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
            out
        }
        let mut compared = 0;
        for i in 0..400 {
            let mu = (i as f64 + 0.5) / 400.0;
            let u = DVec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            let (_, end) = horizon_edges(Space::Half, u);
            let got = v_cavity_ring_edges(u, end);
            // The scan cannot bracket a root outside its first and last points, nor one within
            // a step of 45° (where the kinks trade places and theirs starts or stops): the
            // closed forms find those too. And the edges are cut at the fourth.
            let step = end / 129.0;
            let (first, last) = (0.5 * step, end - 0.5 * step);
            let near_45 = |t: f64| t != FRAC_PI_4 && (t - FRAC_PI_4).abs() < step;
            let cut = if got.len() == MAX_KINK_EDGES {
                got[MAX_KINK_EDGES - 1]
            } else {
                f64::INFINITY
            };
            let got: Vec<f64> = got
                .into_iter()
                .filter(|&t| t > first && t < last && !near_45(t))
                .collect();
            let want: Vec<f64> = scanned(u, end)
                .into_iter()
                .filter(|&t| t <= cut + 1e-9 && !near_45(t))
                .collect();
            assert_eq!(got.len(), want.len(), "μ {mu}: {got:?} against {want:?}");
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() < 1e-9, "μ {mu}: {got:?} against {want:?}");
                compared += 1;
            }
        }
        assert!(compared > 400);
    }

    #[test]
    fn five_point_rule_matches_the_tables() {
        // Abramowitz & Stegun, table 25.4 (n = 5).
        let gl = GaussLegendre::compute(5);
        let x = [
            -0.906_179_845_938_664,
            -0.538_469_310_105_683,
            0.0,
            0.538_469_310_105_683,
            0.906_179_845_938_664,
        ];
        let w = [
            0.236_926_885_056_189,
            0.478_628_670_499_366,
            0.568_888_888_888_889,
            0.478_628_670_499_366,
            0.236_926_885_056_189,
        ];
        for i in 0..5 {
            assert!((gl.nodes[i] - x[i]).abs() < 1e-14, "{i}");
            assert!((gl.weights[i] - w[i]).abs() < 1e-14, "{i}");
        }
    }

    #[test]
    fn exact_for_polynomials_up_to_degree_2n_minus_1() {
        for n in [1usize, 2, 3, 7, 20, 64, 301, 1536] {
            let gl = GaussLegendre::compute(n);
            let total: f64 = gl.weights.iter().sum();
            assert!((total - 2.0).abs() < 1e-13, "n = {n}: {total}");
            let deg = (2 * n - 2).min(40);
            let approx: f64 = gl
                .nodes
                .iter()
                .zip(&gl.weights)
                .map(|(x, w)| w * x.powi(deg as i32))
                .sum();
            let exact = 2.0 / (deg as f64 + 1.0);
            assert!(
                (approx - exact).abs() < 1e-13,
                "n = {n}: {approx} vs {exact}"
            );
        }
    }

    /// Against the library's sin_cos over the range the rules use.
    #[test]
    fn sin_cos_matches_the_library() {
        let mut worst: f64 = 0.0;
        for i in 0..=200_000 {
            let x = -4.0 * PI + 8.0 * PI * i as f64 / 200_000.0 + 1e-7 * (i % 7) as f64;
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        assert!(worst < 4e-16, "{worst:e}");
    }

    /// The V-cavity G on a ring of h, the partner being u mirrored about h (the term the
    /// DFG integrand holds), and which of its three forms is active (1, the u term, the
    /// partner's term).
    fn v_cavity_on_ring(u: DVec3, theta_h: f64, phi: f64) -> (f64, usize) {
        let h = DVec3::new(
            theta_h.sin() * phi.cos(),
            theta_h.sin() * phi.sin(),
            theta_h.cos(),
        );
        let c = u.dot(h);
        let l_z = 2.0 * c * h.z - u.z;
        let terms = [1.0, 2.0 * h.z * u.z / c, 2.0 * h.z * l_z / c];
        let mut k = 0;
        for j in 1..3 {
            if terms[j] < terms[k] {
                k = j;
            }
        }
        (terms[k], k)
    }

    /// The cuts of a ring's arc are where G's active form changes (checked on both sides of
    /// every cut, by evaluating G itself), every change inside the arc is cut, and the pieces
    /// share out exactly the ring's nodes.
    #[test]
    fn v_cavity_arcs_are_cut_at_the_kinks() {
        let mut cut_seen = 0;
        for theta_u in [0.2, 0.7, 1.2, 1.5] {
            let u = DVec3::new(f64::sin(theta_u), 0.0, f64::cos(theta_u));
            for theta_h in [0.05, 0.3, 0.6, 0.9, 1.1, 1.3] {
                let ring = Ring {
                    cos: f64::cos(theta_h),
                    sin: f64::sin(theta_h),
                    weight: 1.0,
                };
                let cos2 = ring.cos * ring.cos - ring.sin * ring.sin;
                let s2 = 2.0 * ring.cos * ring.sin;
                let Some((start, len)) = arc(u.z * cos2, s2 * u.x, 0.0, true) else {
                    continue;
                };
                for nodes in [4, 7, 16] {
                    let mut pieces = [(0.0, 0.0, 0usize); 4];
                    let n = kinked_arc(&ring, u, start, len, nodes, &mut pieces);
                    let pieces = if n > 1 {
                        &pieces[..n]
                    } else {
                        &[(start, start + len, nodes)][..]
                    };
                    assert_eq!(pieces.iter().map(|p| p.2).sum::<usize>(), nodes);
                    assert!((pieces[0].0 - start).abs() < 1e-15);
                    assert!((pieces[pieces.len() - 1].1 - (start + len)).abs() < 1e-12);
                    // Inside each piece G keeps one form (sampled finely); at each cut it
                    // changes form or value slope (here: the form).
                    for &(a, b, k) in pieces {
                        assert!(k >= 1 && b > a);
                        let forms: Vec<usize> = (1..200)
                            .map(|i| v_cavity_on_ring(u, theta_h, a + (b - a) * i as f64 / 200.0).1)
                            .collect();
                        assert!(
                            forms.windows(2).all(|w| w[0] == w[1]),
                            "θu {theta_u} θh {theta_h}: G changes form inside [{a}, {b}]"
                        );
                    }
                    if n > 1 {
                        cut_seen += 1;
                        for w in pieces.windows(2) {
                            let cut = w[0].1;
                            let before = v_cavity_on_ring(u, theta_h, cut - 1e-7).1;
                            let after = v_cavity_on_ring(u, theta_h, cut + 1e-7).1;
                            assert_ne!(before, after, "θu {theta_u} θh {theta_h}: cut at {cut}");
                        }
                    }
                }
            }
        }
        assert!(cut_seen > 10, "{cut_seen}");
    }

    /// The rings where a kink enters or leaves the arc: on either side of each edge the
    /// number of form changes inside the ring's arc differs.
    #[test]
    fn v_cavity_ring_edges_are_where_kinks_enter() {
        let changes = |u: DVec3, theta_h: f64| {
            let (c, s) = (theta_h.cos(), theta_h.sin());
            let Some((start, len)) = arc(u.z * (c * c - s * s), 2.0 * c * s * u.x, 0.0, true)
            else {
                return 0;
            };
            let forms: Vec<usize> = (1..4000)
                .map(|i| v_cavity_on_ring(u, theta_h, start + len * i as f64 / 4000.0).1)
                .collect();
            forms.windows(2).filter(|w| w[0] != w[1]).count()
        };
        let mut edges_seen = 0;
        for theta_u in [0.3, 0.8, 1.2, 1.45] {
            let u = DVec3::new(f64::sin(theta_u), 0.0, f64::cos(theta_u));
            let (_, end) = horizon_edges(Space::Half, u);
            // π/4 is an edge by construction (the kinks trade places there).
            for edge in v_cavity_ring_edges(u, end)
                .into_iter()
                .filter(|e| *e != FRAC_PI_4)
            {
                edges_seen += 1;
                let (below, above) = (changes(u, edge - 1e-4), changes(u, edge + 1e-4));
                assert_ne!(below, above, "θu {theta_u}: edge {edge}");
            }
        }
        assert!(edges_seen >= 4, "{edges_seen}");
    }

    #[test]
    fn arcs() {
        assert_eq!(arc(1.0, 0.5, 0.0, true), Some((0.0, PI)));
        assert_eq!(arc(-1.0, 0.5, 0.0, true), None);
        let (s, l) = arc(0.0, 1.0, 0.0, true).unwrap();
        assert!((s - 0.0).abs() < 1e-15 && (l - FRAC_PI_2).abs() < 1e-15);
        let (s, l) = arc(0.0, -1.0, 0.0, true).unwrap();
        assert!((s - FRAC_PI_2).abs() < 1e-15 && (l - FRAC_PI_2).abs() < 1e-15);
        let (s, l) = arc(0.0, 0.0, 1.0, false).unwrap();
        assert!((s - 0.0).abs() < 1e-15 && (l - PI).abs() < 1e-15);
    }

    /// D cos θh integrates to 1 over the hemisphere (the normalisation of
    /// `docs/models/README.md`) through rules whose tail is one panel in ln(1 − u)
    /// ([`Distribution::log_tail`]), from a narrow lobe to one wider than the hemisphere: the
    /// panel's map and Jacobian are exact.
    #[test]
    fn log_tail_rules_integrate_d_cos_to_one() {
        use crate::microfacet::ggx::Ggx;
        let mut worst = 0.0f64;
        for alpha in [1e-3, 0.05, 0.5, 1.0, 3.0] {
            let ggx = Ggx::new(alpha);
            assert!(ggx.log_tail());
            for n in [64, 128] {
                let area = projected_area(&ggx, Rule::new(n, 1)).value[0];
                worst = worst.max((area - 1.0).abs());
            }
        }
        // Measured 5.6e-16 (a coarse rule's log tail, n/2 nodes over nine decades of 1 − u,
        // is good to 2e-4 at 16 nodes: the error estimates see that and refine).
        assert!(worst < 1e-14, "worst |area − 1| {worst:e}");
    }

    #[test]
    fn cosine_integral_of_one_is_pi() {
        let u = DVec3::new(0.6, 0.0, 0.8);
        for lobe in [
            Lobe::Diffuse,
            Lobe::Peaked {
                axis: LobeAxis::Mirror,
                width: 0.1,
            },
            Lobe::Peaked {
                axis: LobeAxis::Retro,
                width: 0.01,
            },
            Lobe::Peaked {
                axis: LobeAxis::Half,
                width: 0.05,
            },
            Lobe::Slopes {
                width_x: 0.05,
                width_y: 0.5,
            },
        ] {
            for sym in [false, true] {
                let e = integrate(&lobe, u, sym, Rule::new(256, 128), &|_v: DVec3| [1.0; 3]);
                // A constant is the worst case for the stretched slope rule (its scale is the
                // lobe's, not the background's); there the error estimate must still hold.
                let tol = if matches!(lobe, Lobe::Slopes { .. }) {
                    e.error[0]
                } else {
                    1e-6
                };
                assert!((e.value[0] - PI).abs() < tol, "{lobe:?} sym {sym}: {:?}", e);
            }
        }
    }
}
