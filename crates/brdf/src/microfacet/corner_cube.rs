//! Effective retroreflective area E(θt) of a metallised corner cube, averaged over the cube's
//! orientation (Guo, Guo & Pan 2018, the ERA of eqs. 12–14; the geometric-optics analysis of
//! Kim et al., Optical Engineering 46; `docs/models/guo_retro.md`, "E(θt)").
//!
//! The normative definition is the table `data/guo2018_corner_cube_era.csv`: E_k at
//! θt = k·0.1°, k = 0 … 550, linearly interpolated in θt (degrees) and 0 from 55° on. It is
//! parsed once per process.

use std::sync::OnceLock;

/// The embedded table (written by exact polygon clipping, 12 significant digits).
const CSV: &str = include_str!("../../data/guo2018_corner_cube_era.csv");

/// Number of table entries (θt = 0°, 0.1°, …, 55°).
pub const ENTRIES: usize = 551;

/// Table spacing in degrees.
pub const STEP_DEG: f64 = 0.1;

/// Table positions per radian of θt (1/STEP in degrees per radian).
const STEPS_PER_RADIAN: f64 = 1800.0 / std::f64::consts::PI;

static TABLE: OnceLock<Vec<f64>> = OnceLock::new();

fn parse(csv: &str) -> Vec<f64> {
    let mut values = Vec::with_capacity(ENTRIES);
    for (k, line) in csv
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .enumerate()
    {
        let (theta, era) = line
            .split_once(',')
            .expect("corner-cube table: every row is `theta_t_deg,era`");
        let theta: f64 = theta
            .trim()
            .parse()
            .expect("corner-cube table: θt is a number");
        let era: f64 = era
            .trim()
            .parse()
            .expect("corner-cube table: E is a number");
        // The rows must be exactly the grid k·0.1°, or interpolation by index would be wrong.
        assert!(
            (theta - k as f64 * STEP_DEG).abs() < 1e-9,
            "corner-cube table: row {k} is at {theta}°, expected {}°",
            k as f64 * STEP_DEG
        );
        values.push(era);
    }
    assert_eq!(
        values.len(),
        ENTRIES,
        "corner-cube table: wrong number of rows"
    );
    values
}

/// The tabulated E_k, k = 0 … 550 (θt = k·0.1°).
pub fn table() -> &'static [f64] {
    TABLE.get_or_init(|| parse(CSV))
}

/// Where θt (radians, ≥ 0) falls in the table: (k, weight of E_k, weight of E_{k+1}).
/// Both weights are 0 from 55° on. The two weights are formed separately so that each is
/// accurate relative to itself, which keeps E accurate where it falls to 0 near 54.7°.
#[inline]
pub fn position(theta_t: f64) -> (usize, f64, f64) {
    let x = theta_t * STEPS_PER_RADIAN;
    if x >= (ENTRIES - 1) as f64 || x.is_nan() {
        return (0, 0.0, 0.0);
    }
    let x = x.max(0.0);
    let k = x as usize;
    let below = (k + 1) as f64 - x;
    let above = x - k as f64;
    (k, below, above)
}

/// E(θt) for θt in radians: the linear interpolation of the table, 0 for θt ≥ 55°.
#[inline]
pub fn era(theta_t: f64) -> f64 {
    let t = table();
    let (k, below, above) = position(theta_t);
    if below == 0.0 && above == 0.0 {
        return 0.0;
    }
    t[k] * below + t[k + 1] * above
}

/// E(θt) for θt in degrees.
pub fn era_deg(theta_t_deg: f64) -> f64 {
    era(theta_t_deg.to_radians())
}
