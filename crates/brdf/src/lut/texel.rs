//! One texel of a table: a lobe's integrals at one rule, evaluated in batches (the model's
//! `eval_batch`, or its f32 `fast` path where the tolerance allows), the per-texel rule
//! selection with its error estimate, and a row's texels (on a wide row only some are
//! checked, and the others take the row's widest rule: [`CHECKS_PER_ROW`]).
//!
//! The estimate of a rule R = n × m (radial × azimuthal) compares it with the rules that double
//! one dimension each: e = [`RADIAL_FACTOR`]·|I(2n, m) − I(R)| + [`AZIMUTHAL_FACTOR`]·|I(n, 2m)
//! − I(R)| per stored channel. A product rule's error is close to the sum of its two
//! one-dimensional errors, and each doubled rule is more accurate than R in the dimension it
//! doubles, so each difference is close to that dimension's error of R: the estimate is tight,
//! and the factors cover what the doubled rules still miss. A smooth microfacet lobe checks
//! against the next rungs of its ladder instead ([`check_rules`]). A tolerance refines the
//! dimension whose difference is larger (GGX lobes need radial nodes, V-cavity shadowing
//! azimuthal ones), so each texel gets the shape of rule its integrand asks for.

use crate::evaluate::above_horizon;
use crate::geometry::COS_MIN;
use crate::model::{Brdf, Component, Components, FastBrdf};
use crate::quadrature::{max_rings, rule_nodes, Lobe, RingMemo, Rule, MAX_PANELS, NO_RINGS};
use crate::simd::{self, Isa};
use glam::DVec3;
use std::cell::RefCell;
use std::sync::atomic::AtomicBool;

/// The factor of the radial difference: after the inverse CDF the radial integrand is smooth
/// and Gauss–Legendre converges fast, so I(2n, m) is far closer than I(n, m).
pub const RADIAL_FACTOR: f64 = 2.0;
/// The factor of the azimuthal difference: V-cavity shadowing has a kink on each ring (its
/// min), where the error falls only algebraically and unevenly with the nodes; with 2 a
/// texel of the default `cook_torrance` table was 1.6× under its true error, and with 4 two
/// rows of the whole default table came out at 10.9× and 11.8× their true errors
/// (`bench/lut_rows_honest.py`; 3: 2.1–9.1×).
pub const AZIMUTHAL_FACTOR: f64 = 3.0;

/// Relative accuracy assumed for the f32 `fast` evaluation, per node (`docs/formats.md` §3:
/// about 1e-5; twice that here): the estimate adds this times ∫ |f| cos θi dωi when the
/// fast path is used.
pub const FAST_RELATIVE_ERROR: f64 = 2e-5;

/// The smallest tolerance integrated with the f32 `fast` evaluation: ten times its rounding,
/// so that it stays a small part of the error budget.
pub const FAST_MIN_TOLERANCE: f64 = 1e-4;

/// The integrand evaluations a row may spend per texel on a requested tolerance, over all its
/// lobes and on average (every rule its texels try and their checks): each lobe of each
/// texel first gets half of it divided by the lobes, and the lobes that have not met the
/// tolerance then share what the others left ([`row_lobes`]). A texel that has not met it
/// even then reports `converged: false` with its estimate. With it a 128 × 128 DFG table
/// stays under the server's default work limit (16384 · 360,000 = 5.9e9 < 6e9).
pub const TEXEL_BUDGET: u64 = 360_000;

/// [`TEXEL_BUDGET`] for the default tolerance (no `accuracy`): what a default table may spend,
/// so that it ends well inside the server's 30 s deadline on two cores (measured for 128 × 128
/// at f16, `bench/results/lut_speed.md`: every LUT model's default converges, the GGX
/// pipeline table in 0.4 s, V-cavity `cook_torrance` in 1.3 s, `bagher_sgd` in 2.0–2.2 s,
/// `low_microfacet` in 1.4 s, `guo_retro` in 0.9 s). Where it is not enough (f32 defaults of
/// some V-cavity rows) the table says `converged: false` with its honest estimate; a request
/// that wants the dtype's tolerance met there asks for it (`accuracy.tolerance`,
/// [`TEXEL_BUDGET`]).
pub const DEFAULT_TEXEL_BUDGET: u64 = 24_000;

/// Nodes per batch call: large enough for the vector loops, small enough for the cache and
/// for prompt cancellation.
const CHUNK: usize = 1024;

/// The most radial or azimuthal nodes a tolerance refines to.
const MAX_SIDE: usize = 8192;

/// What a lobe contributes to a texel: the unit-Fresnel specular split by
/// Fc = (1 − wo·h)⁵ into [∫ f(1 − Fc), ∫ f Fc] (Karis 2013), or a plain [∫ f, 0].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrand {
    SplitFresnel,
    Plain,
}

/// One lobe of a texel: which BRDF, component and colour channel, and how it is evaluated.
pub struct LobeEval<'a> {
    brdf: &'a dyn Brdf,
    fast: Option<&'a dyn FastBrdf>,
    component: Component,
    channel: usize,
    integrand: Integrand,
}

impl<'a> LobeEval<'a> {
    /// `fast`: evaluate with the model's f32 path if it has one.
    pub fn new(
        brdf: &'a dyn Brdf,
        component: Component,
        channel: usize,
        integrand: Integrand,
        fast: bool,
    ) -> LobeEval<'a> {
        LobeEval {
            brdf,
            fast: if fast { brdf.fast() } else { None },
            component,
            channel,
            integrand,
        }
    }

    /// Whether the f32 path is in use (the table says `precision: "fast"`).
    pub fn is_fast(&self) -> bool {
        self.fast.is_some()
    }

    fn lobe(&self) -> Lobe<'a> {
        self.brdf.integration_lobe(self.component, self.channel)
    }
}

/// One rule's sums: the integrand's two parts, ∫ |f| cos θi dωi (for the f32 rounding bound),
/// the evaluations spent and the rings placed ([`rule_nodes`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct Sums {
    pub value: [f64; 2],
    pub magnitude: f64,
    pub evaluations: u64,
    pub rings: usize,
}

/// Per-thread buffers of one batch: [`CHUNK`] slots each, filled from the front by
/// [`lobe_sums`] (a count kept in a local, not a `Vec` length, so that the node loop keeps it
/// in a register).
struct Scratch {
    wi: Vec<DVec3>,
    /// The view, in the first `wo_filled` slots (the kernel takes one per node).
    wo: Vec<DVec3>,
    wo_filled: usize,
    weight: Vec<f64>,
    out64: Vec<[f64; 3]>,
    out32: Vec<[f32; 3]>,
    /// The f64 values of one channel of the batch.
    channel: Vec<f64>,
}

impl Default for Scratch {
    fn default() -> Scratch {
        Scratch {
            wi: vec![DVec3::Z; CHUNK],
            wo: vec![DVec3::Z; CHUNK],
            wo_filled: 0,
            weight: vec![0.0; CHUNK],
            out64: vec![[0.0; 3]; CHUNK],
            out32: vec![[0.0; 3]; CHUNK],
            channel: vec![0.0; CHUNK],
        }
    }
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
    /// This thread's ring memo: its buffers keep their room from texel to texel.
    static MEMO: RefCell<RingMemo> = RefCell::new(RingMemo::default());
}

/// Runs `f` with this thread's [`RingMemo`], reset: `f` integrates one lobe at one view.
fn with_fresh_memo<R>(f: impl FnOnce(&mut RingMemo) -> R) -> R {
    MEMO.with_borrow_mut(|memo| {
        memo.reset();
        f(memo)
    })
}

impl Scratch {
    /// Evaluates the first `n` buffered nodes (light directions, all seen from `wo`) and adds
    /// them to `sums`.
    #[inline(always)]
    fn flush(&mut self, eval: &LobeEval<'_>, n: usize, wo: DVec3, sums: &mut Sums) {
        if n == 0 {
            return;
        }
        // The view's slots are written as far as a batch reaches, once per view: a texel's
        // rules often fill only part of the buffer.
        if self.wo_filled < n {
            self.wo[self.wo_filled..n].fill(wo);
            self.wo_filled = n;
        }
        let only = Components::of(&[eval.component]);
        let ch = eval.channel;
        let (wi, wos, weight) = (&self.wi[..n], &self.wo[..n], &self.weight[..n]);
        let channel = &mut self.channel[..n];
        match eval.fast {
            Some(fast) => {
                let out = &mut self.out32[..n];
                fast.eval_batch_f32_channel(wi, wos, only, ch, out);
                for (c, o) in channel.iter_mut().zip(out.iter()) {
                    *c = f64::from(o[ch]);
                }
            }
            None => {
                let out = &mut self.out64[..n];
                eval.brdf.eval_batch_channel(wi, wos, only, ch, out);
                for (c, o) in channel.iter_mut().zip(out.iter()) {
                    *c = o[ch];
                }
            }
        }
        // Straight-line sums over the batch (no branch per node), four partial sums each.
        let (mut value0, mut value1, mut magnitude) = ([0.0f64; 4], [0.0f64; 4], [0.0f64; 4]);
        if eval.integrand == Integrand::SplitFresnel {
            // Node k adds to partial sum k % 4: four nodes at a time, lane by lane, so that
            // the loop runs in vector registers (the tail keeps the same partials).
            let mut add = |lane: usize, f: f64, w: f64, v: DVec3| {
                let wf = w * f;
                // Fc = (1 − wo·h)⁵ with wo·h = |wi + wo|/2 for unit vectors.
                let c = (0.5 * (v + wo).length()).min(1.0);
                let m = 1.0 - c;
                let fc = m * m * m * m * m;
                value0[lane] += wf * (1.0 - fc);
                value1[lane] += wf * fc;
                magnitude[lane] += wf.abs();
            };
            let whole = n / 4 * 4;
            let quads = channel[..whole]
                .chunks_exact(4)
                .zip(weight[..whole].chunks_exact(4))
                .zip(wi[..whole].chunks_exact(4));
            for ((f, w), v) in quads {
                for lane in 0..4 {
                    add(lane, f[lane], w[lane], v[lane]);
                }
            }
            for k in whole..n {
                add(k % 4, channel[k], weight[k], wi[k]);
            }
        } else {
            for (k, (f, w)) in channel.iter().zip(weight).enumerate() {
                let wf = w * f;
                value0[k % 4] += wf;
                magnitude[k % 4] += wf.abs();
            }
        }
        let total = |a: [f64; 4]| (a[0] + a[1]) + (a[2] + a[3]);
        sums.value[0] += total(value0);
        sums.value[1] += total(value1);
        sums.magnitude += total(magnitude);
        sums.evaluations += n as u64;
    }
}

/// The lobe's integrals at view direction `wo` with one rule; None once `cancel` is raised.
/// `memo` is shared by the rules of one lobe and `wo` ([`RingMemo`]).
pub fn lobe_sums(
    eval: &LobeEval<'_>,
    wo: DVec3,
    rule: Rule,
    memo: &mut RingMemo,
    cancel: &AtomicBool,
) -> Option<Sums> {
    let lobe = eval.lobe();
    // The driver's horizon rule and cosine floor (as `eval_pair` applies them); the nodes
    // are above the horizon already.
    let Some((_, wo_floored)) = above_horizon(DVec3::Z, wo) else {
        return Some(Sums::default());
    };
    // The node placement and the sums compiled for the widest instruction set (same
    // operations, same bits: `crate::simd`); the model's kernel dispatches on its own.
    let isa = Isa::best();
    SCRATCH.with_borrow_mut(
        #[inline(always)]
        |scratch| {
            simd::dispatch(
                isa,
                #[inline(always)]
                || {
                    if scratch.wo[0] != wo_floored {
                        scratch.wo[0] = wo_floored;
                        scratch.wo_filled = 1;
                    }
                    let mut sums = Sums::default();
                    let mut filled = 0usize;
                    sums.rings = rule_nodes(
                        &lobe,
                        wo,
                        true,
                        rule,
                        cancel,
                        memo,
                        #[inline(always)]
                        |wi, weight| {
                            scratch.wi[filled] = DVec3::new(wi.x, wi.y, wi.z.max(COS_MIN));
                            scratch.weight[filled] = weight;
                            filled += 1;
                            if filled == CHUNK {
                                scratch.flush(eval, filled, wo_floored, &mut sums);
                                filled = 0;
                            }
                        },
                    )?;
                    scratch.flush(eval, filled, wo_floored, &mut sums);
                    Some(sums)
                },
            )
        },
    )
}

/// An upper bound of the evaluations of one rule ([`max_rings`] rings of `azimuthal` nodes).
pub fn rule_bound(rule: Rule) -> u64 {
    (max_rings(rule.radial) * rule.azimuthal) as u64
}

/// The next node count of a ladder: half as many again from a power of two (16 → 24), else
/// the next power of two (24 → 32).
fn grow(n: usize) -> usize {
    if n.is_power_of_two() {
        n + (n / 2).max(1)
    } else {
        n.next_power_of_two()
    }
}

/// The rung below n on the ladder of [`grow`] (24 → 16, 32 → 24).
fn shrink(n: usize) -> usize {
    if n.is_power_of_two() {
        n - n / 4
    } else {
        n / 3 * 2
    }
}

/// Where the next texel of a row starts its ladder after `t`: at `t`'s rule, or one rung
/// lower in the dimension that limited least when `t` met its tolerance with room to spare
/// (rules may then shrink along a row as well as grow), never below `floor`. After a
/// texel that ran out of its first-pass budget the next starts where that one stopped: it
/// needs at least as much, and its climb is not repeated.
fn next_start(t: &TexelLobe, floor: Rule) -> Rule {
    if !t.converged || t.slack > SHRINK_SLACK {
        return t.rule;
    }
    let r = t.rule;
    let shrunk = if t.radial_limits {
        Rule::new(r.radial, shrink(r.azimuthal))
    } else {
        Rule::new(shrink(r.radial), r.azimuthal)
    };
    shrunk.max(floor)
}

/// A texel whose estimate is below this share of its tolerance lets the next one try a
/// smaller rule.
const SHRINK_SLACK: f64 = 0.0625;

/// The rule with twice the radial nodes.
fn radial_doubled(r: Rule) -> Rule {
    Rule::new(r.radial * 2, r.azimuthal)
}

/// The rule with twice the azimuthal nodes.
fn azimuthal_doubled(r: Rule) -> Rule {
    Rule::new(r.radial, r.azimuthal * 2)
}

/// The two rules `rule`'s estimate compares it with, radial first: one dimension doubled
/// each, or for a smooth microfacet lobe ([`Lobe::Microfacet`]) one dimension grown to the
/// next rung of the ladder ([`grow`]: 16 → 24 → 32). After the inverse CDF its integrand is
/// analytic in both variables, so Gauss–Legendre's error falls geometrically and the next
/// rung is already far more accurate than `rule`; when the tolerance is not met, the rule
/// the ladder climbs to is one of them, computed already. Either is at most the doubled rule,
/// so the work bounds of doubled checks hold ([`fixed_bound`], the ladder's step). Lobes whose
/// integrands have kinks (V-cavity's min, the horizon of a graded rule) keep doubling: with
/// the next rung, `low_microfacet` at 8 × 4 and the `guo_retro` retro lobe at 32 × 16 came
/// out below their true errors (0.78 and 0.75 of them). Which a lobe uses:
/// [`LobeRules::next_rung_checks`].
fn check_rules(lobe: &LobeRules, rule: Rule) -> [Rule; 2] {
    if lobe.next_rung_checks {
        [
            Rule::new(grow(rule.radial), rule.azimuthal),
            Rule::new(rule.radial, grow(rule.azimuthal)),
        ]
    } else {
        [radial_doubled(rule), azimuthal_doubled(rule)]
    }
}

/// What differs between the kinds of lobe in how their texels pick and check rules, in one
/// place: smooth microfacet lobes ([`Lobe::Microfacet`]), V-cavity ones ([`Lobe::VCavity`],
/// whose shadowing has kinks) and the others (diffuse, peaked).
#[derive(Clone, Copy, Debug)]
struct LobeRules {
    /// Checks against the ladder's next rungs, not doubled rules ([`check_rules`]).
    next_rung_checks: bool,
    /// Where along a row texels are checked ([`CheckSpacing`]).
    spacing: CheckSpacing,
    /// The fewest azimuthal nodes the ladder starts from ([`V_CAVITY_MIN_AZIMUTHAL`]).
    min_azimuthal: usize,
    /// What an unchecked texel may cost, as a part of the share of the checked texel whose
    /// rule it takes: the ladder admits a rule R = n × m only when its step bound,
    /// 5·r·m + 66·m with r = ⌈k·(rings of the rule before)⌉ + 66 ≥ n + 66, fits the texel's
    /// share, and one evaluation of R places at most (6·n + 15)·m nodes for a smooth
    /// microfacet lobe (the floors of `quadrature::panel_nodes`, [`rule_bound`]), below 1.2
    /// times the step bound, and (2.875·n + 16)·m for the others, below 0.6 of it, when the
    /// rule before placed its nominal rings (every rule whose lobe the horizon does not end
    /// early). The first pass's rules fit its budget the same way, which is below any share
    /// the second pass gives ([`second_pass`]).
    unchecked_share: f64,
}

impl LobeRules {
    fn of(eval: &LobeEval<'_>) -> LobeRules {
        match eval.lobe() {
            Lobe::Microfacet(_) => LobeRules {
                next_rung_checks: true,
                spacing: MICROFACET_CHECKS,
                min_azimuthal: 1,
                unchecked_share: 1.2,
            },
            Lobe::VCavity(_) => LobeRules {
                next_rung_checks: false,
                spacing: DEFAULT_CHECKS,
                min_azimuthal: V_CAVITY_MIN_AZIMUTHAL,
                unchecked_share: 0.6,
            },
            _ => LobeRules {
                next_rung_checks: false,
                spacing: DEFAULT_CHECKS,
                min_azimuthal: 1,
                unchecked_share: 0.6,
            },
        }
    }

    /// The first rule of the ladder from the plan's `start`.
    fn start(&self, start: Rule) -> Rule {
        Rule::new(start.radial, start.azimuthal.max(self.min_azimuthal))
    }
}

/// An upper bound of the evaluations of a fixed rule with its estimate.
pub fn fixed_bound(rule: Rule) -> u64 {
    rule_bound(rule) + rule_bound(radial_doubled(rule)) + rule_bound(azimuthal_doubled(rule))
}

/// A texel's lobe after rule selection.
#[derive(Clone, Copy, Debug)]
pub struct TexelLobe {
    /// The lobe's two parts at `rule`.
    pub value: [f64; 2],
    /// The estimate of the largest error of the stored channels.
    pub error: f64,
    pub rule: Rule,
    pub converged: bool,
    pub evaluations: u64,
    /// The estimate over what the tolerance allowed (at most 1 when converged; 0 for a fixed
    /// rule), and whether the radial part of it was the larger: where the next texel of the
    /// row may start.
    pub slack: f64,
    pub radial_limits: bool,
}

/// How a texel's rule is chosen.
#[derive(Clone, Copy, Debug)]
pub struct Plan {
    /// The rule (fixed) or the first rule of the ladder (tolerance).
    pub start: Rule,
    /// None: `start` is the rule.
    pub tolerance: Option<f64>,
    /// The most evaluations the ladder may spend (not checked for `start` and its checks).
    pub budget: u64,
    /// The tolerance holds for stored values up to 1 in magnitude and scales with them above
    /// (times max(1, |value|)): a dtype's step grows with the value, and the default
    /// tolerance is half the f16 step at 1.
    pub scaled: bool,
}

/// The texel's lobe at the rule `plan` picks, with its estimate. `stored` maps the lobe's two
/// parts to the stored channels they make (e.g. [A, B] → [B, A + B]), whose errors are
/// estimated.
pub fn texel_lobe(
    eval: &LobeEval<'_>,
    wo: DVec3,
    plan: Plan,
    stored: &dyn Fn([f64; 2]) -> [f64; 2],
    cancel: &AtomicBool,
) -> Option<TexelLobe> {
    with_fresh_memo(|memo| texel_ladder(eval, wo, plan, stored, cancel, memo))
}

/// [`texel_lobe`]'s ladder, its rules sharing `memo`.
fn texel_ladder(
    eval: &LobeEval<'_>,
    wo: DVec3,
    plan: Plan,
    stored: &dyn Fn([f64; 2]) -> [f64; 2],
    cancel: &AtomicBool,
    memo: &mut RingMemo,
) -> Option<TexelLobe> {
    // Every rule computed once: the ladder revisits checks as values.
    let mut done: Vec<(Rule, Sums)> = Vec::new();
    let mut spent = 0u64;
    let mut at = |rule: Rule, done: &mut Vec<(Rule, Sums)>, spent: &mut u64| -> Option<Sums> {
        if let Some((_, s)) = done.iter().find(|(r, _)| *r == rule) {
            return Some(*s);
        }
        let s = lobe_sums(eval, wo, rule, memo, cancel)?;
        *spent += s.evaluations;
        done.push((rule, s));
        Some(s)
    };
    let fast_term = |s: &Sums| {
        if eval.is_fast() {
            FAST_RELATIVE_ERROR * s.magnitude
        } else {
            0.0
        }
    };
    let lobe_rules = LobeRules::of(eval);
    let mut rule = plan.start;
    loop {
        let value = at(rule, &mut done, &mut spent)?;
        let [radial_check, azimuthal_check] = check_rules(&lobe_rules, rule);
        let radial = at(radial_check, &mut done, &mut spent)?;
        let azimuthal = at(azimuthal_check, &mut done, &mut spent)?;
        let (v, r, a) = (
            stored(value.value),
            stored(radial.value),
            stored(azimuthal.value),
        );
        let mut diff_r: f64 = 0.0;
        let mut diff_a: f64 = 0.0;
        let mut error: f64 = 0.0;
        for c in 0..2 {
            let dr = (r[c] - v[c]).abs();
            let da = (a[c] - v[c]).abs();
            diff_r = diff_r.max(dr);
            diff_a = diff_a.max(da);
            error = error.max(RADIAL_FACTOR * dr + AZIMUTHAL_FACTOR * da);
        }
        error += fast_term(&value);
        let scale = if plan.scaled {
            v.iter().fold(1.0f64, |m, x| m.max(x.abs()))
        } else {
            1.0
        };
        let allowed = plan.tolerance.map(|t| t * scale);
        let finish = |converged| TexelLobe {
            value: value.value,
            error,
            rule,
            converged,
            evaluations: spent,
            slack: allowed.map_or(0.0, |a| error / a),
            radial_limits: RADIAL_FACTOR * diff_r >= AZIMUTHAL_FACTOR * diff_a,
        };
        let Some(allowed) = allowed else {
            return Some(finish(true));
        };
        if error <= allowed {
            return Some(finish(true));
        }
        // Refine the dimension that limits, by half or a third of its nodes (16, 24, 32, 48,
        // …: doubling overshoots a tolerance by up to the rule's whole convergence factor).
        let radial_limits =
            (diff_r >= diff_a && rule.radial < MAX_SIDE) || rule.azimuthal >= MAX_SIDE;
        let next = if radial_limits {
            Rule::new(grow(rule.radial), rule.azimuthal)
        } else {
            Rule::new(rule.radial, grow(rule.azimuthal))
        };
        // The step's work (the new rule and its two checks, bounded as doubled ones,
        // [`check_rules`]), from the rings `rule` placed: k times the radial nodes place at
        // most k times the rings plus two per panel (every panel's share and floor scale by
        // k, each rounded up).
        let step = if value.rings == NO_RINGS {
            rule_bound(next)
                + rule_bound(radial_doubled(next))
                + rule_bound(azimuthal_doubled(next))
        } else {
            let k = next.radial as f64 / rule.radial as f64;
            let rings = (k * value.rings as f64).ceil() as usize + 2 * MAX_PANELS;
            let m = next.azimuthal;
            (rings * m + (2 * rings + 2 * MAX_PANELS) * m + rings * 2 * m) as u64
        };
        if next.radial > MAX_SIDE || spent + step > plan.budget {
            return Some(finish(false));
        }
        rule = next;
    }
}

/// The fewest azimuthal nodes a V-cavity lobe's ladder starts from: with 4, the kink of
/// V-cavity shadowing let 64 × 4 and 64 × 8 agree by chance on a texel 3.3e-4 off
/// (Beckmann, roughness 0.9, μ = 0.81).
pub const V_CAVITY_MIN_AZIMUTHAL: usize = 8;

/// A lobe of a row's texels and the stored channels its two parts make.
pub type RowLobe<'a, 'b> = (&'a LobeEval<'b>, &'a (dyn Fn([f64; 2]) -> [f64; 2] + Sync));

/// Under a tolerance (a fixed rule checks every texel, [`row_lobes`]), along a row, the texels
/// at most 1/[`CHECKS_PER_ROW`] apart in μ (counted from the last, μ = 1; for a smooth
/// microfacet lobe [`MICROFACET_CHECKS`]), the first, and every texel below
/// [`DENSE_BELOW_MU`] pick their rules with their own estimates (the ladder and its two
/// checks, three to five times a rule's work); the texels between take the row's widest rule
/// (the largest of its checked texels' in each dimension; for a smooth microfacet lobe that of
/// its nearest checked texels, [`CheckSpacing::rule_from`]), without checks of their own, and
/// the row's estimate is the largest of its checked texels'. A texel's error at a fixed rule
/// can change by 100× between neighbouring μ where the rule is coarse (measured:
/// `cook_torrance` GGX near μ = 1 at 16 × 8, 1e-6 to 1.3e-4 within four texels, as the
/// horizon panels move), so a texel between does not take its two neighbours' rules but a
/// wider one, at which a harder checked texel met the tolerance. Below [`DENSE_BELOW_MU`]
/// horizon cuts move fast and every texel is checked.
/// Tested against rules four times finer on full-width rows of every LUT model
/// (`tests/lut.rs`).
pub const CHECKS_PER_ROW: usize = 32;

/// How a lobe's checked texels are spaced along a row ([`CHECKS_PER_ROW`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CheckSpacing {
    /// Checks per row: at most n/`per_row` texels apart, counted from the last.
    pub per_row: usize,
    /// The largest step in θo = acos μ between checked texels that are not neighbours.
    pub max_angle: f64,
    /// A texel between takes the largest rule (in each dimension) of the nearest this many
    /// checked texels on each side; None: the row's widest.
    pub rule_from: Option<usize>,
}

/// The spacing of every lobe but a smooth microfacet one ([`CHECKS_PER_ROW`]; no step in
/// angle).
pub const DEFAULT_CHECKS: CheckSpacing = CheckSpacing {
    per_row: CHECKS_PER_ROW,
    max_angle: f64::INFINITY,
    rule_from: None,
};

/// The spacing of a smooth microfacet lobe ([`Lobe::Microfacet`]): 16 per row and at most
/// π/32 apart in θo, 29 checked texels of a 128-texel row instead of 38 (13 % fewer
/// evaluations for the default GGX table with doubled checks). Evenly spaced μ are far apart
/// in angle near μ = 1 (the last two texels of 128 are 7.2° apart), where the horizon edges
/// of the half-vector rings (π/4 ± θo/2) move with θo: with 16 per row and no step in angle,
/// a `bagher_sgd` Smith albedo texel at μ = 0.97 was over its row's f32 default estimate.
/// With 8 per row and the step, the `guo_retro` f32 default table's first row was 3.1× over
/// its estimate just above [`DENSE_BELOW_MU`]. A texel between takes the largest rule of the
/// two checked texels on each side, not the row's widest: most of a GGX row meets the
/// tolerance at 16 × 4 while its grazing texels need 24 × 6 (7 % fewer evaluations for the
/// default GGX table; every row still within its estimate, `bench/lut_rows_honest.py`).
pub const MICROFACET_CHECKS: CheckSpacing = CheckSpacing {
    per_row: 16,
    max_angle: std::f64::consts::PI / 32.0,
    rule_from: Some(2),
};

/// Below this μ every texel of a row is checked ([`CHECKS_PER_ROW`]).
pub const DENSE_BELOW_MU: f64 = 0.05;

/// The indices of the checked texels of a row (views `wos`, in order of μ), increasing
/// ([`CHECKS_PER_ROW`]).
fn checked_texels(wos: &[DVec3], spacing: CheckSpacing) -> Vec<usize> {
    let n = wos.len();
    let stride = (n / spacing.per_row).max(1);
    let theta = |i: usize| wos[i].z.clamp(-1.0, 1.0).acos();
    let mut out = Vec::new();
    // From the last texel down: a texel is checked when the one below it would be more than
    // the angle step from the last checked.
    let mut last_theta = f64::NAN;
    for i in (0..n).rev() {
        let checked = i == 0
            || (n - 1 - i).is_multiple_of(stride)
            || wos[i].z < DENSE_BELOW_MU
            || theta(i - 1) - last_theta > spacing.max_angle;
        if checked {
            out.push(i);
            last_theta = theta(i);
        }
    }
    out.reverse();
    out
}

/// A texel between two checked ones (`below`, `above` in μ), at `rule` (the row's widest or
/// its checked neighbours', [`CHECKS_PER_ROW`]) and with their larger estimate; None once
/// `cancel` is raised.
fn between_texel(
    eval: &LobeEval<'_>,
    wo: DVec3,
    rule: Rule,
    below: &TexelLobe,
    above: &TexelLobe,
    cancel: &AtomicBool,
) -> Option<TexelLobe> {
    let sums = with_fresh_memo(|memo| lobe_sums(eval, wo, rule, memo, cancel))?;
    Some(TexelLobe {
        value: sums.value,
        error: below.error.max(above.error),
        rule,
        converged: below.converged && above.converged,
        evaluations: sums.evaluations,
        slack: 0.0,
        radial_limits: below.radial_limits,
    })
}

/// Each lobe at every texel of a row (views `wos`). At a fixed rule every texel checks it.
/// Under a tolerance the checked texels ([`CHECKS_PER_ROW`]) pick their rules, and their work
/// is at most `wos.len()` · `plan.budget`: every lobe of every checked texel first climbs with
/// half of it divided by the lobes (in order from the last, each from its neighbour's rule,
/// [`next_start`]); then those that have not converged start again, in parallel, each with an
/// equal share of what is left (shared with the unchecked texels, which take at most the
/// widest rule). The texels between are then computed at the row's widest rule or their
/// checked neighbours' ([`CheckSpacing::rule_from`], [`between_texel`]). Every pass is
/// deterministic, so a band of rows gives the same values as the whole table. None once
/// `cancel` is raised.
pub fn row_lobes(
    lobes: &[RowLobe<'_, '_>],
    wos: &[DVec3],
    plan: Plan,
    cancel: &AtomicBool,
) -> Option<Vec<Vec<TexelLobe>>> {
    use rayon::prelude::*;
    let solve = |lobe: usize, wo: DVec3, plan: Plan| -> Option<TexelLobe> {
        if cancel.load(std::sync::atomic::Ordering::Relaxed) {
            return None;
        }
        let (eval, stored) = lobes[lobe];
        texel_lobe(eval, wo, plan, stored, cancel)
    };
    // Each lobe's rules, once per row.
    let lobe_rules: Vec<LobeRules> = lobes.iter().map(|&(eval, _)| LobeRules::of(eval)).collect();
    let first_plan = match plan.tolerance {
        Some(_) => Plan {
            budget: plan.budget / (2 * lobes.len() as u64).max(1),
            ..plan
        },
        None => plan,
    };
    // The checked texels of each lobe, by index (None: not checked).
    let mut out: Vec<Vec<Option<TexelLobe>>> = Vec::with_capacity(lobes.len());
    for (lobe, rules) in lobe_rules.iter().enumerate() {
        if plan.tolerance.is_none() {
            // A fixed rule checks itself at every texel: its error jumps between neighbouring
            // μ as the horizon panels' node counts step (`cook_torrance` GGX at 32 × 16 near
            // μ = 1: 2e-9 to 3.7e-8 within two texels), so no checked texel vouches for the
            // ones between. Its cost bound has always counted every texel's checks
            // ([`fixed_bound`]).
            let solved: Vec<Option<TexelLobe>> = wos
                .par_iter()
                .map(|&wo| solve(lobe, wo, first_plan).map(Some))
                .collect::<Option<_>>()?;
            out.push(solved);
            continue;
        }
        let checked_at = checked_texels(wos, rules.spacing);
        let mut texels: Vec<Option<TexelLobe>> = vec![None; wos.len()];
        // Along the row from its last texel (μ = 1: no horizon cuts, the easiest integrand)
        // to its first (grazing): each texel starts from the rule its neighbour converged at
        // (neighbouring μ need similar rules), which skips most of the climb, and rules
        // grow as the texels get harder instead of carrying the grazing texel's rule over
        // the whole row ([`next_start`]).
        let floor = rules.start(plan.start);
        let mut start = floor;
        for &i in checked_at.iter().rev() {
            let t = solve(
                lobe,
                wos[i],
                Plan {
                    start,
                    ..first_plan
                },
            )?;
            start = next_start(&t, floor);
            texels[i] = Some(t);
        }
        out.push(texels);
    }
    if plan.tolerance.is_some() {
        let shares: Vec<f64> = lobe_rules.iter().map(|r| r.unchecked_share).collect();
        second_pass(&mut out, wos, plan, first_plan.budget, &shares, &solve)?;
    }
    // The texels between the checked ones, at the row's widest rule or their checked
    // neighbours' ([`CheckSpacing::rule_from`]).
    let mut rows = Vec::with_capacity(lobes.len());
    for (lobe, texels) in out.into_iter().enumerate() {
        let eval = lobes[lobe].0;
        let widest_of =
            |rules: &mut dyn Iterator<Item = Rule>| rules.reduce(Rule::max).unwrap_or(plan.start);
        let widest = widest_of(&mut texels.iter().flatten().map(|t| t.rule));
        let rule_from = lobe_rules[lobe].spacing.rule_from;
        let filled: Vec<TexelLobe> = (0..wos.len())
            .into_par_iter()
            .map(|i| {
                if let Some(t) = texels[i] {
                    return Some(t);
                }
                // Texel 0 and the last are checked, so both neighbours exist.
                let below = texels[..i].iter().rev().find_map(|t| *t)?;
                let above = texels[i + 1..].iter().find_map(|t| *t)?;
                let rule = match rule_from {
                    Some(k) => widest_of(
                        &mut texels[..i]
                            .iter()
                            .rev()
                            .flatten()
                            .take(k)
                            .chain(texels[i + 1..].iter().flatten().take(k))
                            .map(|t| t.rule),
                    ),
                    None => widest,
                };
                between_texel(eval, wos[i], rule, &below, &above, cancel)
            })
            .collect::<Option<_>>()?;
        rows.push(filled);
    }
    Some(rows)
}

/// The second pass of [`row_lobes`] under a tolerance: the checked texels that have not
/// converged start again from where they stopped, in parallel, each with an equal share of
/// what the first pass left of the row's budget. Every unchecked texel counts as its lobe's
/// [`LobeRules::unchecked_share`] of a share (`unchecked_shares`, per lobe): it takes at most
/// the row's widest rule, whose work is at most that part of what the texel that reached it
/// was allowed.
fn second_pass<S>(
    out: &mut [Vec<Option<TexelLobe>>],
    wos: &[DVec3],
    plan: Plan,
    first_budget: u64,
    unchecked_shares: &[f64],
    solve: &S,
) -> Option<()>
where
    S: Fn(usize, DVec3, Plan) -> Option<TexelLobe> + Sync,
{
    use rayon::prelude::*;
    let failed: Vec<(usize, usize)> = (0..out.len())
        .flat_map(|l| (0..wos.len()).map(move |i| (l, i)))
        .filter(|&(l, i)| out[l][i].is_some_and(|t| !t.converged))
        .collect();
    if failed.is_empty() {
        return Some(());
    }
    let unchecked: f64 = out
        .iter()
        .zip(unchecked_shares)
        .map(|(texels, share)| share * texels.iter().filter(|t| t.is_none()).count() as f64)
        .sum();
    let spent: u64 = out.iter().flatten().flatten().map(|t| t.evaluations).sum();
    let left = (wos.len() as u64 * plan.budget).saturating_sub(spent);
    let share = (left as f64 / (failed.len() as f64 + unchecked)) as u64;
    if share <= first_budget {
        return Some(());
    }
    let second_plan = Plan {
        budget: share,
        ..plan
    };
    let again: Vec<TexelLobe> = failed
        .par_iter()
        .map(|&(l, i)| {
            // From the rule the first pass stopped at: its climb is not repeated.
            let start = out[l][i]?.rule;
            solve(
                l,
                wos[i],
                Plan {
                    start,
                    ..second_plan
                },
            )
        })
        .collect::<Option<_>>()?;
    for (&(l, i), mut t) in failed.iter().zip(again) {
        if let Some(first) = out[l][i] {
            t.evaluations += first.evaluations;
        }
        out[l][i] = Some(t);
    }
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The views of a row of `n` texels, μ = i/(n − 1) as `lut` places them.
    fn row_views(n: usize) -> Vec<DVec3> {
        (0..n)
            .map(|i| crate::lut::view(i as f64 / (n - 1) as f64))
            .collect()
    }

    /// The checked texels keep every spacing [`checked_texels`] promises: the first, the
    /// last and all below [`DENSE_BELOW_MU`], at most n/per_row texels apart, and at most
    /// the step in θo apart unless neighbours.
    #[test]
    fn checked_texels_keep_their_spacings() {
        for spacing in [DEFAULT_CHECKS, MICROFACET_CHECKS] {
            let per_row = spacing.per_row;
            let wos = row_views(128);
            let checked = checked_texels(&wos, spacing);
            assert_eq!(checked.first(), Some(&0));
            assert_eq!(checked.last(), Some(&127));
            let theta = |i: usize| wos[i].z.acos();
            for pair in checked.windows(2) {
                let (i, j) = (pair[0], pair[1]);
                assert!(j - i <= 128 / per_row, "{per_row}: {i} to {j}");
                assert!(
                    j == i + 1 || theta(i) - theta(j) <= spacing.max_angle,
                    "{per_row}: {i} to {j}, {} rad",
                    theta(i) - theta(j)
                );
            }
            for (i, wo) in wos.iter().enumerate() {
                if wo.z < DENSE_BELOW_MU {
                    assert!(checked.contains(&i), "{per_row}: {i} (μ = {})", wo.z);
                }
            }
        }
    }

    /// The counts for a 128-texel row, from an independent count of the same spacing rules
    /// (a few lines of Python over μ = i/127): 38 at 32 per row, 29 at 16 per row with the
    /// π/32 step; and a row of fewer texels than checks is checked everywhere.
    #[test]
    fn checked_texels_of_a_full_row() {
        assert_eq!(checked_texels(&row_views(128), DEFAULT_CHECKS).len(), 38);
        assert_eq!(checked_texels(&row_views(128), MICROFACET_CHECKS).len(), 29);
        assert_eq!(checked_texels(&row_views(16), DEFAULT_CHECKS).len(), 16);
    }
}
