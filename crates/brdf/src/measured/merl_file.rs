//! The MERL `.binary` file (`docs/formats.md` §1): a 12-byte header of three little-endian `int32`
//! (90, 90, 180), then three blocks of 1,458,000 little-endian `float64` (red, green, blue),
//! each stored value times its channel scale being the BRDF in 1/sr. Negative stored values
//! mark unmeasured bins.

use crate::geometry::merl::{LEN, N_PHI_D, N_THETA_D, N_THETA_H, SCALE};
use std::fmt;

/// Bytes of the header: three `int32`.
pub const HEADER_BYTES: usize = 12;
/// Bytes of a complete file: 34,992,012.
pub const FILE_BYTES: usize = HEADER_BYTES + 3 * LEN * 8;

/// Why a MERL file was refused.
#[derive(Clone, Debug, PartialEq)]
pub enum MerlError {
    /// Fewer bytes than a complete file.
    Truncated { bytes: usize },
    /// More bytes than a complete file.
    Oversized { bytes: usize },
    /// A header other than 90 × 90 × 180.
    Dimensions { header: [i32; 3] },
    /// A NaN or infinite stored value (block, flat bin index).
    NonFinite { channel: usize, bin: usize },
    /// Every bin is unmeasured.
    NoValidMeasurement,
}

impl fmt::Display for MerlError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MerlError::Truncated { bytes } => write!(
                f,
                "truncated MERL file: {bytes} bytes, a MERL .binary has exactly {FILE_BYTES}"
            ),
            MerlError::Oversized { bytes } => write!(
                f,
                "oversized MERL file: {bytes} bytes, a MERL .binary has exactly {FILE_BYTES}"
            ),
            MerlError::Dimensions { header } => write!(
                f,
                "MERL header gives dimensions {} x {} x {}; only {N_THETA_H} x {N_THETA_D} x {N_PHI_D} \
                 (theta_h, theta_d, phi_d) is supported",
                header[0], header[1], header[2]
            ),
            MerlError::NonFinite { channel, bin } => write!(
                f,
                "MERL file holds a non-finite value in the {} block at bin {bin}",
                ["red", "green", "blue"][*channel]
            ),
            MerlError::NoValidMeasurement => write!(
                f,
                "MERL file has no valid measurement: every bin is negative (unmeasured)"
            ),
        }
    }
}

impl std::error::Error for MerlError {}

/// A table in the MERL layout: the BRDF in 1/sr per bin and channel (channel scales applied),
/// and which bins were measured.
#[derive(Clone, Debug, PartialEq)]
pub struct MeasuredMaterial {
    /// `LEN` rows, C order [i_h][i_d][i_φ]; unmeasured bins hold 0.
    pub values: Vec<[f64; 3]>,
    /// `LEN` flags: the bin was measured (no channel negative).
    pub measured: Vec<bool>,
}

impl MeasuredMaterial {
    /// How many bins were measured.
    pub fn measured_count(&self) -> usize {
        self.measured.iter().filter(|m| **m).count()
    }
}

/// Reads a MERL `.binary` file. Refuses truncated and oversized files, other dimensions,
/// non-finite values and files without a measured bin. A bin with any negative channel is
/// unmeasured in all three.
pub fn read_merl(bytes: &[u8]) -> Result<MeasuredMaterial, MerlError> {
    if bytes.len() >= HEADER_BYTES {
        let dim = |k: usize| {
            i32::from_le_bytes([
                bytes[4 * k],
                bytes[4 * k + 1],
                bytes[4 * k + 2],
                bytes[4 * k + 3],
            ])
        };
        let header = [dim(0), dim(1), dim(2)];
        if header != [N_THETA_H as i32, N_THETA_D as i32, N_PHI_D as i32] {
            return Err(MerlError::Dimensions { header });
        }
    }
    if bytes.len() < FILE_BYTES {
        return Err(MerlError::Truncated { bytes: bytes.len() });
    }
    if bytes.len() > FILE_BYTES {
        return Err(MerlError::Oversized { bytes: bytes.len() });
    }
    let mut values = vec![[0.0f64; 3]; LEN];
    let mut measured = vec![true; LEN];
    for (channel, scale) in SCALE.iter().enumerate() {
        let block =
            &bytes[HEADER_BYTES + channel * LEN * 8..HEADER_BYTES + (channel + 1) * LEN * 8];
        for (bin, raw) in block.chunks_exact(8).enumerate() {
            let mut b = [0u8; 8];
            b.copy_from_slice(raw);
            let stored = f64::from_le_bytes(b);
            if !stored.is_finite() {
                return Err(MerlError::NonFinite { channel, bin });
            }
            if stored < 0.0 {
                measured[bin] = false;
            }
            values[bin][channel] = stored * scale;
        }
    }
    for (v, m) in values.iter_mut().zip(&measured) {
        if !m {
            *v = [0.0; 3];
        }
    }
    let table = MeasuredMaterial { values, measured };
    if table.measured_count() == 0 {
        return Err(MerlError::NoValidMeasurement);
    }
    Ok(table)
}

/// Writes a table as a MERL `.binary` file (the project's writer rule: −1.0 in all three
/// blocks of an unmeasured bin). Used to build test and benchmark inputs.
pub fn write_merl(table: &MeasuredMaterial) -> Vec<u8> {
    let mut out = Vec::with_capacity(FILE_BYTES);
    for d in [N_THETA_H, N_THETA_D, N_PHI_D] {
        out.extend_from_slice(&(d as i32).to_le_bytes());
    }
    for (channel, scale) in SCALE.iter().enumerate() {
        for (v, m) in table.values.iter().zip(&table.measured) {
            let stored = if *m { v[channel] / scale } else { -1.0 };
            out.extend_from_slice(&stored.to_le_bytes());
        }
    }
    out
}
