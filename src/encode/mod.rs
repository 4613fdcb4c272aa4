//! Table encodings (`docs/formats.md`): JSON values, NumPy `.npy` v1.0 and raw bytes
//! ([`npy`]), the MERL `.binary` file ([`merl`]) and OpenEXR ([`exr`]).
//!
//! Binary tables of `/v1/evaluate` are evaluated straight into the response buffer: a `Vec`
//! of the element type whose first elements hold the `.npy` preamble (its length is a
//! multiple of 64 bytes, so a whole number of elements), handed to the body without a copy.

pub mod exr;
pub mod json;
pub mod merl;
pub mod npy;

use crate::pool::Failure;
use crate::problem::Problem;
use brdf::Dtype;
use half::f16;
use serde::Serialize;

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

/// An element type of tables: how the core writes it (and checks it finite), how it is sent,
/// and its dtype.
pub trait TableElement:
    brdf::evaluate::Element + crate::buffers::Shelved + Send + Sync + 'static
{
    const DTYPE: Dtype;
}

impl TableElement for f64 {
    const DTYPE: Dtype = Dtype::F64;
}

impl TableElement for f32 {
    const DTYPE: Dtype = Dtype::F32;
}

impl TableElement for f16 {
    const DTYPE: Dtype = Dtype::F16;
}

/// The core guarantees finite values; the server still checks before sending any (the
/// evaluate driver checks as it stores, see [`brdf::Written`]; this is for other tables).
pub fn all_finite<E: TableElement>(v: &[E]) -> bool {
    // Branch-free within a block, so that the check vectorises (an early exit per element
    // does not, and cost 3 ms on a MERL table); blocks still stop at the first bad one.
    v.chunks(4096)
        .all(|block| block.iter().fold(true, |ok, x| ok & x.is_finite()))
}

/// The refusal of a table with a non-finite value: a bug in the core (logged with what
/// produced it), never sent.
pub fn non_finite(model: &str, params: &dyn std::fmt::Display) -> Failure {
    tracing::error!(
        model,
        params = %params,
        "core bug: non-finite value in a table; refusing to send it"
    );
    Failure::Problem(Problem::new(
        "internal",
        "the computation produced a non-finite value (a bug in the model, logged); nothing was sent",
    ))
}

/// The 500 of a failed encoding.
pub fn failed(what: &str) -> Failure {
    Failure::Problem(Problem::internal(&format!("table encoding failed: {what}")))
}

/// `n` in decimal, zero-padded to at least `width` digits (the formatter's machinery costs
/// more than the digits).
pub fn push_uint(out: &mut Vec<u8>, mut n: u64, width: usize) {
    let mut digits = [b'0'; 20];
    let mut at = digits.len();
    while n > 0 || digits.len() - at < width {
        at -= 1;
        digits[at] = b'0' + (n % 10) as u8;
        n /= 10;
    }
    out.extend_from_slice(&digits[at..]);
}

/// `1,3` from a list of counts (a table's shape), without the formatter.
pub fn join_counts(counts: &[usize]) -> String {
    let mut text = Vec::with_capacity(8 * counts.len());
    for (k, &n) in counts.iter().enumerate() {
        if k > 0 {
            text.push(b',');
        }
        push_uint(&mut text, n as u64, 1);
    }
    // Digits and commas only.
    String::from_utf8(text).unwrap_or_default()
}

/// `a,b,c` from a list.
pub fn join<T: std::fmt::Display>(v: &[T]) -> String {
    use std::fmt::Write;
    let mut text = String::with_capacity(8 * v.len());
    for (k, x) in v.iter().enumerate() {
        if k > 0 {
            text.push(',');
        }
        // Writing into a String cannot fail.
        let _ = write!(text, "{x}");
    }
    text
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
    fn counts_are_joined_as_the_formatter_joins_them() {
        for shape in [&[][..], &[3], &[1, 3], &[90, 90, 180, 3], &[usize::MAX, 0]] {
            assert_eq!(join_counts(shape), join(shape));
        }
    }
}
