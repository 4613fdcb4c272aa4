//! The optimiser's variables for one model: which parameter (and channel) each one is, how it
//! maps onto the parameter's range, and how a vector of them becomes a [`Params`].

use super::spec::{FitSpec, FreeParam, Map};
use crate::model::Model;
use crate::params::{ParamKind, ParamValue, Params};

/// One optimiser variable: a scalar parameter, or one channel of a colour parameter.
#[derive(Clone, Copy, Debug)]
pub struct Slot {
    pub name: &'static str,
    /// `Some(c)` for channel c of a colour parameter (it changes output channel c only).
    pub channel: Option<usize>,
    pub map: Map,
    pub lo: f64,
    pub hi: f64,
}

/// Starts are kept this far (relative to the mapped range) from the ends, where the sine map
/// has a zero derivative and the optimiser could not move the variable.
const INTERIOR: f64 = 1e-6;

impl Slot {
    fn ends(&self) -> (f64, f64) {
        match self.map {
            Map::Linear => (self.lo, self.hi),
            Map::Log => (self.lo.ln(), self.hi.ln()),
        }
    }

    /// The parameter value of optimiser variable u (always inside [lo, hi] and finite).
    pub fn x_of(&self, u: f64) -> f64 {
        let (a, b) = self.ends();
        let t = a + (b - a) * 0.5 * (1.0 + u.sin());
        let x = match self.map {
            Map::Linear => t,
            Map::Log => t.exp(),
        };
        x.clamp(self.lo, self.hi)
    }

    /// The variable of a parameter value, moved inside the range by [`INTERIOR`].
    pub fn u_of(&self, x: f64) -> f64 {
        let (a, b) = self.ends();
        let t = match self.map {
            Map::Linear => x,
            Map::Log => x.max(self.lo).ln(),
        };
        let s = (2.0 * (t - a) / (b - a) - 1.0).clamp(-1.0 + INTERIOR, 1.0 - INTERIOR);
        s.asin()
    }
}

/// The variables of one model fit and the fixed part of its parameters.
#[derive(Clone)]
pub struct Setup {
    pub model: &'static dyn Model,
    pub spec: &'static FitSpec,
    /// Every parameter at its fixed, start or default value.
    pub base: Params,
    pub slots: Vec<Slot>,
    /// Finite-difference groups: variables that can be perturbed in one evaluation because
    /// each changes a different output channel (the three channels of a colour parameter).
    pub groups: Vec<Vec<usize>>,
    /// (follower, leader) ties applied after the variables.
    pub ties: Vec<(&'static str, &'static str)>,
}

impl Setup {
    /// Variables for the `free` parameters of `spec` (catalogue names; the caller has checked
    /// them), ties for the followers.
    pub fn new(
        model: &'static dyn Model,
        spec: &'static FitSpec,
        base: Params,
        free: &[&'static FreeParam],
        ties: Vec<(&'static str, &'static str)>,
    ) -> Setup {
        let mut slots = Vec::new();
        let mut groups = Vec::new();
        for p in free {
            let kind = model
                .info()
                .parameters
                .iter()
                .find(|s| s.name == p.name)
                .map(|s| s.kind);
            let slot = |channel| Slot {
                name: p.name,
                channel,
                map: p.map,
                lo: p.lo,
                hi: p.hi,
            };
            if kind == Some(ParamKind::Rgb) {
                let first = slots.len();
                slots.extend((0..3).map(|c| slot(Some(c))));
                groups.push(vec![first, first + 1, first + 2]);
            } else {
                groups.push(vec![slots.len()]);
                slots.push(slot(None));
            }
        }
        Setup {
            model,
            spec,
            base,
            slots,
            groups,
            ties,
        }
    }

    /// The parameters of a variable vector.
    pub fn params(&self, u: &[f64]) -> Params {
        let mut p = self.base.clone();
        for (slot, &v) in self.slots.iter().zip(u) {
            let x = slot.x_of(v);
            match slot.channel {
                None => p.set(slot.name, ParamValue::Scalar(x)),
                Some(c) => {
                    let mut rgb = p.rgb(slot.name);
                    rgb[c] = x;
                    p.set(slot.name, ParamValue::Rgb(rgb));
                }
            }
        }
        for (follower, leader) in &self.ties {
            if let Some(v) = p.get(leader).cloned() {
                p.set(follower, v);
            }
        }
        p
    }

    /// The variables of a parameter set.
    pub fn u_of(&self, p: &Params) -> Vec<f64> {
        self.slots
            .iter()
            .map(|s| {
                let x = match s.channel {
                    None => p.scalar(s.name),
                    Some(c) => p.rgb(s.name)[c],
                };
                s.u_of(x)
            })
            .collect()
    }

    /// The slots of a parameter, by name.
    pub fn slots_of(&self, name: &str) -> Vec<usize> {
        (0..self.slots.len())
            .filter(|&i| self.slots[i].name == name)
            .collect()
    }
}
