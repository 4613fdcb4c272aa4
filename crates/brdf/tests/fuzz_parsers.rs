//! Property-based fuzzing of everything that reads client input in the core: the request
//! bodies of every endpoint (parsed as the server parses them, then validated) and the MERL
//! reader. Nothing may panic, whatever the bytes. The test command runs a short pass; a
//! dedicated run takes `PROPTEST_CASES=1000000 cargo test --release -p brdf --test fuzz_parsers`.

use brdf::albedo::AlbedoRequest;
use brdf::fit::FitRequest;
use brdf::lut::LutRequest;
use brdf::measured::read_merl;
use brdf::EvaluateRequest;
use proptest::prelude::*;

/// Valid requests of each endpoint, the seeds that mutations start from.
const SEEDS: &[&str] = &[
    r#"{"model": "cook_torrance", "params": {"roughness": 0.3, "kd": [0.1, 0.2, 0.3]}, "directions": {"pairs": {"wi": [[0, 0, 1]], "wo": [[0.6, 0, 0.8]]}}, "components": ["specular"], "precision": "fast", "dtype": "f16"}"#,
    r#"{"model": "ward", "directions": {"grid": {"theta_i": {"start": 0, "stop": 1, "count": 3}, "phi_i": {"values": [0]}, "theta_o": {"values": [0.5]}, "phi_o": {"start": 0, "stop": 3, "count": 2}}}}"#,
    r#"{"model": "lambert", "directions": {"rusinkiewicz": {"theta_h": {"values": [0.1]}, "theta_d": {"values": [0.2]}, "phi_d": {"values": [0.3]}}}}"#,
    r#"{"model": "bagher_sgd", "theta_o": {"start": 0, "stop": 1.5, "count": 4}, "accuracy": {"nodes": 8}, "dtype": "f16"}"#,
    r#"{"kind": "dfg", "model": "cook_torrance", "size": [4, 3], "roughness": {"mapping": "perceptual", "range": [0, 1]}, "accuracy": {"tolerance": 0.01}, "rows": {"start": 1, "stop": 2}}"#,
    r#"{"data": {"directions": {"pairs": {"wi": [[0, 0, 1]], "wo": [[0, 0, 1]]}}, "values": [[0.1, 0.2, 0.3]]}, "models": ["lambert", {"model": "ward", "fixed": {"variant": "duer"}}], "samples": 10, "tolerance": 0.1}"#,
];

fn parse_and_validate(bytes: &[u8]) {
    if let Ok(r) = serde_json::from_slice::<EvaluateRequest>(bytes) {
        // The server checks the work limit first; the fuzzer keeps allocations small too.
        if r.pairs() <= 10_000 {
            let _ = r.validate();
        }
    }
    if let Ok(r) = serde_json::from_slice::<AlbedoRequest>(bytes) {
        if r.max_work() <= 10_000_000 {
            let _ = r.validate();
        }
    }
    if let Ok(r) = serde_json::from_slice::<LutRequest>(bytes) {
        let _ = r.max_work();
        let _ = r.validate();
    }
    if let Ok(r) = serde_json::from_slice::<FitRequest>(bytes) {
        if let Ok(data) = r.measured_data(None) {
            let _ = r.validate(data);
        }
    }
}

/// A seed with a byte run replaced: most mutations stay near valid JSON, where parsers are
/// most interesting.
fn mutated() -> impl Strategy<Value = Vec<u8>> {
    (
        0..SEEDS.len(),
        any::<prop::sample::Index>(),
        prop::collection::vec(any::<u8>(), 0..12),
        0usize..12,
    )
        .prop_map(|(seed, at, insert, remove)| {
            let mut b = SEEDS[seed].as_bytes().to_vec();
            let at = at.index(b.len());
            let end = (at + remove).min(b.len());
            b.splice(at..end, insert);
            b
        })
}

/// A seed with one JSON token swapped for another of the grammar's interesting values.
fn token_swapped() -> impl Strategy<Value = Vec<u8>> {
    let tokens = prop::sample::select(vec![
        "null",
        "true",
        "-1",
        "0",
        "1e400",
        "-0",
        "1e-320",
        "[]",
        "{}",
        "\"\"",
        "\"x/y~z\"",
        "18446744073709551615",
        "[[0,0,0]]",
        "{\"values\": []}",
        "NaN",
        "\"ggx\"",
    ]);
    (0..SEEDS.len(), any::<prop::sample::Index>(), tokens).prop_map(|(seed, at, tok)| {
        let s = SEEDS[seed];
        // Replace the value after the chosen colon, up to the next comma or closing brace.
        let colons: Vec<usize> = s.match_indices(':').map(|(i, _)| i).collect();
        let c = colons[at.index(colons.len())] + 1;
        let end = s[c..].find([',', '}']).map_or(s.len(), |e| c + e);
        format!("{}{}{}", &s[..c], tok, &s[end..]).into_bytes()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(
        std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(2000)
    ))]

    #[test]
    fn request_parsers_never_panic_on_mutations(bytes in mutated()) {
        parse_and_validate(&bytes);
    }

    #[test]
    fn request_parsers_never_panic_on_swapped_values(bytes in token_swapped()) {
        parse_and_validate(&bytes);
    }

    #[test]
    fn request_parsers_never_panic_on_noise(bytes in prop::collection::vec(any::<u8>(), 0..256)) {
        parse_and_validate(&bytes);
    }

    #[test]
    fn the_merl_reader_never_panics(
        header in prop::array::uniform3(any::<i32>()),
        len in 0usize..64,
        fill in any::<u8>(),
    ) {
        let mut bytes = Vec::new();
        for d in header {
            bytes.extend_from_slice(&d.to_le_bytes());
        }
        bytes.extend(std::iter::repeat_n(fill, len));
        prop_assert!(read_merl(&bytes).is_err());
    }
}

/// A whole file with the right header and random contents: accepted or refused, no panic;
/// non-finite values are refused.
#[test]
fn the_merl_reader_refuses_non_finite_values() {
    let n = 90 * 90 * 180;
    let mut bytes = Vec::with_capacity(12 + 24 * n);
    for d in [90i32, 90, 180] {
        bytes.extend_from_slice(&d.to_le_bytes());
    }
    for i in 0..3 * n {
        let v = if i == 12_345 { f64::NAN } else { 0.5 };
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    assert!(read_merl(&bytes).is_err());
    bytes[12 + 8 * 12_345..12 + 8 * 12_346].copy_from_slice(&0.25f64.to_le_bytes());
    assert!(read_merl(&bytes).is_ok());
}
