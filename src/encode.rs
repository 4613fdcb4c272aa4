//! Answer formats of `/v1/evaluate` (`formats.md`): JSON, NumPy `.npy` v1.0, raw bytes and
//! the MERL `.binary` file.
//!
//! Binary tables are evaluated straight into the response buffer: a `Vec` of the element type
//! whose first elements hold the `.npy` preamble (its length is a multiple of 64 bytes, so a
//! whole number of elements), handed to the body without a copy.

use brdf::geometry::merl;
use bytes::Bytes;
use half::f16;
use serde::Serialize;

/// Element type of binary answers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Dtype {
    F16,
    #[default]
    F32,
    F64,
}

impl Dtype {
    /// Names accepted in the request's `dtype`.
    pub const NAMES: [&'static str; 9] = [
        "float32", "float64", "float16", "<f4", "<f8", "<f2", "f32", "f64", "f16",
    ];

    pub fn parse(s: &str) -> Option<Dtype> {
        match s {
            "float32" | "<f4" | "f32" => Some(Dtype::F32),
            "float64" | "<f8" | "f64" => Some(Dtype::F64),
            "float16" | "<f2" | "f16" => Some(Dtype::F16),
            _ => None,
        }
    }

    /// The NumPy `descr` (little-endian IEEE binary float).
    pub fn descr(self) -> &'static str {
        match self {
            Dtype::F16 => "<f2",
            Dtype::F32 => "<f4",
            Dtype::F64 => "<f8",
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Dtype::F16 => "float16",
            Dtype::F32 => "float32",
            Dtype::F64 => "float64",
        }
    }

    pub fn size(self) -> usize {
        match self {
            Dtype::F16 => 2,
            Dtype::F32 => 4,
            Dtype::F64 => 8,
        }
    }
}

/// The answer format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Json,
    Npy,
    Raw,
    Merl,
}

impl Format {
    pub const NAMES: [&'static str; 4] = ["json", "npy", "raw", "merl"];

    pub fn parse(s: &str) -> Option<Format> {
        match s {
            "json" => Some(Format::Json),
            "npy" => Some(Format::Npy),
            "raw" => Some(Format::Raw),
            "merl" => Some(Format::Merl),
            _ => None,
        }
    }

    pub fn media_type(self) -> &'static str {
        match self {
            Format::Json => "application/json",
            Format::Npy => "application/x-npy",
            Format::Raw => "application/octet-stream",
            Format::Merl => "application/x-merl-binary",
        }
    }

    pub fn from_media_type(m: &str) -> Option<Format> {
        match m {
            "application/json" => Some(Format::Json),
            "application/x-npy" => Some(Format::Npy),
            "application/octet-stream" => Some(Format::Raw),
            "application/x-merl-binary" => Some(Format::Merl),
            _ => None,
        }
    }

    /// The format an `Accept` header asks for: the acceptable type with the highest q that
    /// this service produces (`*/*` and `application/*` mean JSON). `None` when nothing
    /// listed is produced (406). A missing header means JSON.
    pub fn negotiate(accept: Option<&str>) -> Option<Format> {
        let Some(accept) = accept else {
            return Some(Format::Json);
        };
        if accept.trim().is_empty() {
            return Some(Format::Json);
        }
        best_accepted(accept, |media| match media {
            "*/*" | "application/*" => Some(Format::Json),
            m => Format::from_media_type(m),
        })
    }
}

/// Content negotiation shared by the endpoints: among the media ranges of an `Accept` header
/// (lower-cased; q ≤ 0 and unparsable q skipped) that `pick` maps to a value, the one with
/// the highest q, the first listed among equals.
pub fn best_accepted<T>(accept: &str, pick: impl Fn(&str) -> Option<T>) -> Option<T> {
    let mut best: Option<(f32, T)> = None;
    for item in accept.split(',') {
        let mut parts = item.split(';');
        let media = parts.next().unwrap_or("").trim().to_ascii_lowercase();
        let mut q = 1.0f32;
        for p in parts {
            let p = p.trim();
            if let Some(v) = p.strip_prefix("q=").or_else(|| p.strip_prefix("Q=")) {
                q = v.trim().parse().unwrap_or(0.0);
            }
        }
        if q <= 0.0 || q.is_nan() {
            continue;
        }
        if let Some(value) = pick(&media) {
            if best.as_ref().is_none_or(|(bq, _)| q > *bq) {
                best = Some((q, value));
            }
        }
    }
    best.map(|(_, value)| value)
}

/// The `.npy` v1.0 preamble (magic, version, header length, header dict, padding and `\n`),
/// its total length a multiple of 64.
pub fn npy_preamble(dtype: Dtype, shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_text = match dims.len() {
        0 => "()".to_string(),
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let dict = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {}, }}",
        dtype.descr(),
        shape_text
    );
    // 10 bytes of magic, version and length, then the dict, spaces and a newline.
    let unpadded = 10 + dict.len() + 1;
    let total = unpadded.div_ceil(64) * 64;
    let header_len = total - 10;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header_len as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.resize(total - 1, b' ');
    out.push(b'\n');
    out
}

/// A table buffer whose bytes become a response body without a copy.
pub struct PodBytes<E: bytemuck::Pod>(pub Vec<E>);

impl<E: bytemuck::Pod> AsRef<[u8]> for PodBytes<E> {
    fn as_ref(&self) -> &[u8] {
        bytemuck::cast_slice(&self.0)
    }
}

impl<E: bytemuck::Pod + Send + Sync> PodBytes<E> {
    pub fn into_bytes(self) -> Bytes {
        Bytes::from_owner(self)
    }
}

/// Writes the preamble into the first elements of `buf` (which must have room for it).
pub fn write_preamble<E: bytemuck::Pod>(buf: &mut [E], preamble: &[u8]) {
    let bytes: &mut [u8] = bytemuck::cast_slice_mut(buf);
    bytes[..preamble.len()].copy_from_slice(preamble);
}

/// The MERL `.binary` file from an interleaved (r, g, b) f64 table in the MERL layout:
/// the header 90, 90, 180, then the three channel blocks, scaled; invalid bins hold −1.
/// `valid(i)` says whether bin `i` was sampled.
pub fn merl_binary(table: &[f64], valid: impl Fn(usize) -> bool) -> Vec<u8> {
    let n = merl::LEN;
    let mut out = Vec::with_capacity(12 + 24 * n);
    for d in [merl::N_THETA_H, merl::N_THETA_D, merl::N_PHI_D] {
        out.extend_from_slice(&(d as i32).to_le_bytes());
    }
    for (ch, scale) in merl::SCALE.iter().enumerate() {
        for i in 0..n {
            let v = if valid(i) {
                table[3 * i + ch] / scale
            } else {
                -1.0
            };
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// JSON `values` of any element type, written through serde_json's float formatting without
/// building intermediate values.
pub struct JsonValues<'a, E>(pub &'a [E]);

impl Serialize for JsonValues<'_, f64> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.0.iter())
    }
}

impl Serialize for JsonValues<'_, f32> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.0.iter())
    }
}

impl Serialize for JsonValues<'_, f16> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.0.iter().map(|v| v.to_f32()))
    }
}

/// An element type of tables: how the core writes it, how it is sent, and its dtype.
pub trait TableElement: brdf::evaluate::Element + bytemuck::Pod + Send + Sync + 'static {
    const DTYPE: Dtype;
    /// The core guarantees finite values; the server still checks before sending any.
    fn is_finite(self) -> bool;
}

impl TableElement for f64 {
    const DTYPE: Dtype = Dtype::F64;
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
}

impl TableElement for f32 {
    const DTYPE: Dtype = Dtype::F32;
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
}

impl TableElement for f16 {
    const DTYPE: Dtype = Dtype::F16;
    fn is_finite(self) -> bool {
        f16::is_finite(self)
    }
}

pub fn all_finite<E: TableElement>(v: &[E]) -> bool {
    // Branch-free within a block, so that the check vectorises (an early exit per element
    // does not, and cost 3 ms on a MERL table); blocks still stop at the first bad one.
    v.chunks(4096)
        .all(|block| block.iter().fold(true, |ok, x| ok & x.is_finite()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_finite_finds_any_bad_value() {
        let mut v = vec![1.0f32; 10_000];
        assert!(all_finite(&v));
        for (k, bad) in [
            (0, f32::NAN),
            (4095, f32::INFINITY),
            (4096, f32::NEG_INFINITY),
            (9_999, f32::NAN),
        ] {
            v[k] = bad;
            assert!(!all_finite(&v), "{bad} at {k}");
            v[k] = 1.0;
        }
        assert!(all_finite::<f64>(&[]));
        assert!(!all_finite(&[f16::from_f32(1.0), f16::INFINITY]));
    }

    #[test]
    fn npy_preamble_is_aligned_and_well_formed() {
        for shape in [vec![], vec![5], vec![90, 90, 180, 3], vec![1, 2, 3, 4, 3]] {
            let p = npy_preamble(Dtype::F32, &shape);
            assert_eq!(p.len() % 64, 0);
            assert_eq!(&p[..8], b"\x93NUMPY\x01\x00");
            let hl = u16::from_le_bytes([p[8], p[9]]) as usize;
            assert_eq!(10 + hl, p.len());
            assert_eq!(*p.last().unwrap(), b'\n');
        }
        let p = npy_preamble(Dtype::F64, &[5]);
        let text = std::str::from_utf8(&p[10..]).unwrap();
        assert!(text.starts_with("{'descr': '<f8', 'fortran_order': False, 'shape': (5,), }"));
        let p = npy_preamble(Dtype::F16, &[]);
        assert!(std::str::from_utf8(&p[10..])
            .unwrap()
            .contains("'shape': ()"));
    }

    #[test]
    fn accept_negotiation() {
        assert_eq!(Format::negotiate(None), Some(Format::Json));
        assert_eq!(Format::negotiate(Some("*/*")), Some(Format::Json));
        assert_eq!(
            Format::negotiate(Some("application/x-npy")),
            Some(Format::Npy)
        );
        assert_eq!(
            Format::negotiate(Some("application/json;q=0.5, application/octet-stream")),
            Some(Format::Raw)
        );
        assert_eq!(Format::negotiate(Some("text/html")), None);
        assert_eq!(
            Format::negotiate(Some("application/x-npy;q=0, */*;q=0.1")),
            Some(Format::Json)
        );
    }
}
