//! The MERL `.binary` file (`docs/formats.md` §1).

use brdf::geometry::merl;
use std::sync::OnceLock;

/// The file from an interleaved (r, g, b) f64 table in the MERL layout: the header 90, 90,
/// 180, then the three channel blocks, scaled; bins the layout does not sample hold −1.
pub fn encode(table: &[f64]) -> Vec<u8> {
    let valid = valid_bins();
    let n = merl::LEN;
    let mut out = Vec::with_capacity(12 + 24 * n);
    for d in [merl::N_THETA_H, merl::N_THETA_D, merl::N_PHI_D] {
        out.extend_from_slice(&(d as i32).to_le_bytes());
    }
    for (ch, scale) in merl::SCALE.iter().enumerate() {
        for i in 0..n {
            let v = if valid[i] {
                table[3 * i + ch] / scale
            } else {
                -1.0
            };
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// The channel scales as the `X-Merl-Scale` header states them.
pub const SCALE_HEADER: &str = "1500,1304.3478260869565,903.6144578313254";

/// Which MERL bins are sampled, computed once per process.
fn valid_bins() -> &'static [bool] {
    static VALID: OnceLock<Vec<bool>> = OnceLock::new();
    VALID.get_or_init(|| {
        (0..merl::LEN)
            .map(|i| merl::bin_directions(i).is_some())
            .collect()
    })
}
