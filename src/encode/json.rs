//! JSON text written directly for the fixed parts of an answer (its metadata and timing),
//! byte for byte as serde_json writes them: going through serde's serializer costs every
//! one-pair answer about as much as the rest of its encoding (`bench/README.md`, "One-pair").
//! Numbers still go through serde_json's own formatting, so their text is its text.

/// Appends `s` as a JSON string. Names and keys need no escapes; anything that does is
/// written by serde_json.
pub fn push_str(out: &mut Vec<u8>, s: &str) {
    if s.bytes().all(|b| b >= 0x20 && b != b'"' && b != b'\\') {
        out.push(b'"');
        out.extend_from_slice(s.as_bytes());
        out.push(b'"');
    } else {
        // Writing into a Vec cannot fail, and a str always serialises.
        let _ = serde_json::to_writer(&mut *out, s);
    }
}

/// Appends `"key":`, after a comma unless it is the object's first key (a key of the
/// answer's own, escaped as it needs).
pub fn push_key(out: &mut Vec<u8>, key: &str, first: bool) {
    if !first {
        out.push(b',');
    }
    push_str(out, key);
    out.push(b':');
}

/// Appends `{"key":` or `,"key":` for a literal key that needs no escapes, as one piece.
macro_rules! json_key {
    ($out:expr, $before:literal, $key:literal) => {
        $out.extend_from_slice(concat!($before, "\"", $key, "\":").as_bytes())
    };
}
pub(crate) use json_key;

/// Appends a number as serde_json writes it (`null` for a non-finite one, as it does).
pub fn push_f64(out: &mut Vec<u8>, x: f64) {
    let _ = serde_json::to_writer(&mut *out, &x);
}

/// Appends an integer.
pub fn push_u64(out: &mut Vec<u8>, n: u64) {
    super::push_uint(out, n, 1);
}

/// Appends `true` or `false`.
pub fn push_bool(out: &mut Vec<u8>, b: bool) {
    out.extend_from_slice(if b { b"true" } else { b"false" });
}

/// Appends a JSON array of `items`, each written by `item`.
pub fn push_array<T>(
    out: &mut Vec<u8>,
    items: impl IntoIterator<Item = T>,
    item: impl Fn(&mut Vec<u8>, T),
) {
    out.push(b'[');
    for (k, x) in items.into_iter().enumerate() {
        if k > 0 {
            out.push(b',');
        }
        item(out, x);
    }
    out.push(b']');
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text(f: impl Fn(&mut Vec<u8>)) -> String {
        let mut out = Vec::new();
        f(&mut out);
        String::from_utf8(out).unwrap()
    }

    /// Each writer gives serde_json's text for the same value.
    #[test]
    fn writes_what_serde_json_writes() {
        for s in [
            "lambert",
            "",
            "a\"b",
            "back\\slash",
            "tab\there",
            "é ✓",
            "\u{1}",
        ] {
            assert_eq!(
                text(|o| push_str(o, s)),
                serde_json::to_string(s).unwrap(),
                "{s:?}"
            );
        }
        for x in [
            0.0,
            -0.0,
            1.0,
            0.1,
            1e-300,
            6.02e23,
            f64::MAX,
            0.06366197723675814,
            f64::NAN,
        ] {
            assert_eq!(
                text(|o| push_f64(o, x)),
                serde_json::to_string(&x).unwrap(),
                "{x}"
            );
        }
        for n in [0u64, 7, 10, 1_458_000, u64::MAX] {
            assert_eq!(text(|o| push_u64(o, n)), serde_json::to_string(&n).unwrap());
        }
        assert_eq!(text(|o| push_bool(o, true)), "true");
        assert_eq!(text(|o| push_bool(o, false)), "false");
        assert_eq!(
            text(|o| push_array(o, [1.5, 2.0], push_f64)),
            serde_json::to_string(&[1.5, 2.0]).unwrap()
        );
        assert_eq!(text(|o| push_array(o, Vec::<u64>::new(), push_u64)), "[]");
        assert_eq!(
            text(|o| {
                o.push(b'{');
                push_key(o, "a", true);
                push_u64(o, 1);
                push_key(o, "b\"", false);
                push_bool(o, true);
                o.push(b'}');
            }),
            serde_json::json!({"a": 1, "b\"": true}).to_string()
        );
    }
}
