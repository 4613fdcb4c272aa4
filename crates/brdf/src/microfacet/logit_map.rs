//! A smooth monotone stand-in for a costly inverse CDF: ln w as a cubic Hermite interpolant in
//! the logit y = ln(u/(1 − u)), from the exact values and slopes at evenly spaced knots.
//!
//! Two uses: its value starts an exact sampler's Newton iteration next to the root, and the
//! quadrature places its rings with it directly ([`super::Distribution::ring_map`]). For the
//! second, the map need not be the exact inverse CDF: any monotone C¹ map is an exact change
//! of variables when each node is weighted by the map's own derivative, which this returns.
//! Only the flatness of the integrand the rule sees depends on how close it is.
//!
//! ln w rather than w: near u → 0 a CDF grows like a power of w, so ln w is linear in y there,
//! and a cubic follows it across the many decades w spans in one cell.

/// Knots at y₀ + k·dy, k = 0 … n − 1, holding (ln w, d ln w/dy).
#[derive(Clone, Debug)]
pub struct LogitHermite {
    y0: f64,
    dy: f64,
    knots: Box<[(f64, f64)]>,
    /// Every cell's cubic is increasing (Fritsch–Carlson: both scaled slopes in [0, 3]), and so
    /// is the linear continuation beyond each end: the map is one-to-one.
    monotone: bool,
}

/// logit(u) = ln(u/(1 − u)), accurate for u near 0 and near 1.
#[inline]
pub fn logit(u: f64) -> f64 {
    u.ln() - (-u).ln_1p()
}

/// The inverse of [`logit`].
#[inline]
pub fn logistic(y: f64) -> f64 {
    1.0 / (1.0 + (-y).exp())
}

impl LogitHermite {
    /// From (w, dw/dy) at the knots y₀ + k·dy; w must be positive for the map to be usable.
    pub fn new(y0: f64, dy: f64, w_and_slope: impl Iterator<Item = (f64, f64)>) -> LogitHermite {
        let knots: Box<[(f64, f64)]> = w_and_slope.map(|(w, m)| (w.ln(), m / w)).collect();
        let finite = knots
            .iter()
            .all(|&(l, m)| l.is_finite() && m.is_finite() && m > 0.0);
        let cells_increase = knots.windows(2).all(|c| {
            let ((l0, m0), (l1, m1)) = (c[0], c[1]);
            let secant = (l1 - l0) / dy;
            secant > 0.0 && m0 <= 3.0 * secant && m1 <= 3.0 * secant
        });
        LogitHermite {
            y0,
            dy,
            monotone: finite && cells_increase && knots.len() >= 2,
            knots,
        }
    }

    /// Whether the map is one-to-one (its `ring_map` is None otherwise).
    #[cfg(test)]
    pub fn is_monotone(&self) -> bool {
        self.monotone
    }

    /// The cell holding y, if inside the knots: (index, position in [0, 1)).
    #[inline]
    fn cell(&self, y: f64) -> Option<(usize, f64)> {
        let pos = (y - self.y0) / self.dy;
        let last = (self.knots.len() - 1) as f64;
        (pos >= 0.0 && pos < last).then(|| {
            let k = pos as usize;
            (k, pos - k as f64)
        })
    }

    /// ln w and d ln w/dy at y: the cell's cubic, or the tangent line of the end knot beyond
    /// the knots (C¹ at the ends).
    #[inline]
    pub fn ln_w(&self, y: f64) -> (f64, f64) {
        let Some((k, t)) = self.cell(y) else {
            let end = if y < self.y0 { 0 } else { self.knots.len() - 1 };
            let (l, m) = self.knots[end];
            let y_end = self.y0 + self.dy * end as f64;
            return (l + m * (y - y_end), m);
        };
        let ((l0, m0), (l1, m1)) = (self.knots[k], self.knots[k + 1]);
        let (m0, m1) = (m0 * self.dy, m1 * self.dy);
        let (t2, t3) = (t * t, t * t * t);
        let value = (2.0 * t3 - 3.0 * t2 + 1.0) * l0
            + (t3 - 2.0 * t2 + t) * m0
            + (3.0 * t2 - 2.0 * t3) * l1
            + (t3 - t2) * m1;
        let slope = (6.0 * t2 - 6.0 * t) * l0
            + (3.0 * t2 - 4.0 * t + 1.0) * m0
            + (6.0 * t - 6.0 * t2) * l1
            + (3.0 * t2 - 2.0 * t) * m1;
        (value, slope / self.dy)
    }

    /// w and dw/du at u ∈ (0, 1).
    #[inline]
    pub fn w_at(&self, u: f64) -> (f64, f64) {
        let (l, dl_dy) = self.ln_w(logit(u));
        let w = l.exp();
        (w, w * dl_dy / (u * (1.0 - u)))
    }

    /// [`Self::w_at`] for a quadrature's ring map ([`super::Distribution::ring_map`]): None
    /// when the map is not one-to-one; (0, 0) at u ≤ 0 and (∞, ∞) at u ≥ 1.
    pub fn ring_map(&self, u: f64) -> Option<(f64, f64)> {
        if !self.monotone {
            return None;
        }
        Some(if u <= 0.0 {
            (0.0, 0.0)
        } else if u >= 1.0 {
            (f64::INFINITY, f64::INFINITY)
        } else {
            self.w_at(u)
        })
    }

    /// [`Self::u_at`] for a ring map's inverse: None when the map is not one-to-one.
    pub fn ring_map_inverse(&self, w: f64) -> Option<f64> {
        self.monotone.then(|| self.u_at(w))
    }

    /// The exact w of the two knots around the logit y, if inside the knots: the cell's ends,
    /// for a safeguarded root search.
    pub fn bracket(&self, y: f64) -> Option<(f64, f64)> {
        let (k, _) = self.cell(y)?;
        Some((self.knots[k].0.exp(), self.knots[k + 1].0.exp()))
    }

    /// The u whose map value is w (the inverse of [`Self::w_at`]); needs a monotone map.
    pub fn u_at(&self, w: f64) -> f64 {
        if w <= 0.0 {
            return 0.0;
        }
        if w.is_infinite() {
            return 1.0;
        }
        let l = w.ln();
        let n = self.knots.len();
        let (first, last) = (self.knots[0], self.knots[n - 1]);
        let y = if l < first.0 {
            self.y0 + (l - first.0) / first.1
        } else if l >= last.0 {
            self.y0 + self.dy * (n - 1) as f64 + (l - last.0) / last.1
        } else {
            // The cell by bisection on the increasing knot values, then the cubic's root by
            // Newton steps kept inside the cell (bisection when a step leaves it).
            let k = self
                .knots
                .partition_point(|&(lk, _)| lk <= l)
                .saturating_sub(1);
            let y_lo = self.y0 + self.dy * k as f64;
            let (mut lo, mut hi) = (y_lo, y_lo + self.dy);
            let (l0, l1) = (self.knots[k].0, self.knots[k + 1].0);
            let mut y = y_lo + self.dy * (l - l0) / (l1 - l0);
            for _ in 0..100 {
                let (v, slope) = self.ln_w(y);
                let r = v - l;
                if r > 0.0 {
                    hi = y;
                } else {
                    lo = y;
                }
                let newton = y - r / slope;
                let next = if newton > lo && newton < hi {
                    newton
                } else {
                    0.5 * (lo + hi)
                };
                if (next - y).abs() <= 1e-15 * self.dy || hi - lo <= 1e-15 * self.dy {
                    y = next;
                    break;
                }
                y = next;
            }
            y
        };
        logistic(y)
    }
}

/// For the ring maps' tests: ∫ D cos θh dωh through `d`'s ring map, as an integral over
/// y = logit(u) on `cells` Gauss–Legendre panels of width `dy` from `from` (the map's cells
/// when aligned with its knots, where it is a cubic). Nodes where u rounds to 1 are left out
/// (a mass below 1e-16).
#[cfg(test)]
pub(crate) fn ring_map_integral(
    d: &dyn super::Distribution,
    from: f64,
    dy: f64,
    cells: usize,
) -> f64 {
    let rule = crate::quadrature::GaussLegendre::get(12);
    let mut total = 0.0;
    for cell in 0..cells {
        let a = from + dy * cell as f64;
        for (y, w) in rule.on(a, a + dy) {
            let (u, one_minus_u) = (logistic(y), logistic(-y));
            if u >= 1.0 {
                continue;
            }
            let (tan2, dtan2_du) = d.ring_map(u).expect("monotone map");
            let cos = 1.0 / (1.0 + tan2).sqrt();
            // dωh = ½ cos³θh (d tan²θh/du) du dφ, du = u(1 − u) dy, and 2π of azimuth.
            total += w
                * u
                * one_minus_u
                * d.d(tan2)
                * cos
                * 0.5
                * cos.powi(3)
                * dtan2_du
                * 2.0
                * std::f64::consts::PI;
        }
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The logistic distribution's own inverse CDF has w = u/(1 − u) = e^y, so ln w = y: the
    /// cubic reproduces a line exactly (closed form), and the inverse returns u.
    #[test]
    fn reproduces_an_exponential_and_inverts() {
        let map = LogitHermite::new(
            -10.0,
            0.5,
            (0..41).map(|k| {
                let w = (-10.0 + 0.5 * k as f64).exp();
                (w, w)
            }),
        );
        assert!(map.is_monotone());
        for j in 0..200 {
            let u = 1e-7 + (1.0 - 2e-7) * j as f64 / 199.0;
            let (w, dw_du) = map.w_at(u);
            let want = u / (1.0 - u);
            assert!((w / want - 1.0).abs() < 1e-12, "u {u}: {w} vs {want}");
            let want_slope = 1.0 / ((1.0 - u) * (1.0 - u));
            assert!((dw_du / want_slope - 1.0).abs() < 1e-12);
            assert!((map.u_at(w) - u).abs() < 1e-14 * u.max(1e-3), "u {u}");
        }
    }

    /// A curved ln w (w = y² + 1 shifted to stay positive): the derivative the map returns is
    /// the derivative of the value it returns (central differences), and u_at inverts w_at,
    /// inside the cells and beyond the knots.
    #[test]
    fn derivative_is_the_maps_own_and_the_inverse_holds() {
        let w_of = |y: f64| (0.3 * y).exp() * (2.0 + (0.7 * y).tanh());
        let dw_of = |y: f64| {
            let th = (0.7 * y).tanh();
            (0.3 * y).exp() * (0.3 * (2.0 + th) + 0.7 * (1.0 - th * th))
        };
        let map = LogitHermite::new(
            -12.0,
            0.5,
            (0..49).map(|k| {
                let y = -12.0 + 0.5 * k as f64;
                (w_of(y), dw_of(y))
            }),
        );
        assert!(map.is_monotone());
        for j in 0..300 {
            let y = -15.0 + 30.0 * j as f64 / 299.0 + 0.0123;
            let u = logistic(y);
            let (w, dw_du) = map.w_at(u);
            let h = 1e-4 * u.min(1.0 - u);
            let numeric = (map.w_at(u + h).0 - map.w_at(u - h).0) / (2.0 * h);
            assert!(
                (dw_du / numeric - 1.0).abs() < 1e-5,
                "y {y}: {dw_du} vs {numeric}"
            );
            // Close to the function it interpolates inside the knots.
            if (-12.0..12.0).contains(&y) {
                assert!((w / w_of(y) - 1.0).abs() < 1e-3, "y {y}");
            }
            let back = map.u_at(w);
            // u itself holds 1e-16 absolute: 1e-10 in logit at 1 − u ≈ 1e-6.
            assert!(
                (logit(back) - y).abs() < 1e-9,
                "y {y}: back {}",
                logit(back)
            );
        }
    }

    /// Slopes that overshoot (a cell's cubic would turn back) make the map unusable.
    #[test]
    fn refuses_a_non_monotone_cubic() {
        let knots = [(1.0, 10.0), (1.5, 10.0), (2.0, 1.0)];
        let map = LogitHermite::new(0.0, 1.0, knots.into_iter());
        assert!(!map.is_monotone());
    }
}
