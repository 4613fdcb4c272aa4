//! Measured materials: the MERL `.binary` reader and its refusals, the nearest lookup against
//! an independent transcription of the MERL reference formulas (`docs/formats.md` §1), trilinear
//! interpolation, the unmeasured mask, the albedo, and the MERL bin weights against closed
//! forms.

use brdf::geometry::merl::{self, LEN};
use brdf::measured::weights::merl_bin_weight;
use brdf::measured::{read_merl, write_merl, Interpolation, MeasuredMaterial, MerlError};
use brdf::Directions;
use glam::DVec3;
use std::f64::consts::{FRAC_PI_2, PI};

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e3779b97f4a7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
    z ^ (z >> 31)
}

fn uniform(k: u64) -> f64 {
    (splitmix(k) >> 11) as f64 / (1u64 << 53) as f64
}

/// A table whose value in bin `ind` is (ind, ind + 0.25, ind + 0.5): a lookup's value names
/// its bin.
fn index_table() -> MeasuredMaterial {
    MeasuredMaterial {
        values: (0..LEN)
            .map(|i| [i as f64, i as f64 + 0.25, i as f64 + 0.5])
            .collect(),
        measured: vec![true; LEN],
    }
}

// ---------------------------------------------------------------------------------------
// The MERL reference lookup, transcribed from the formulas of BRDFRead.cpp (© 2005 MERL) as
// `docs/formats.md` §1 states them, independently of `brdf::geometry`: angles → vectors,
// normalised half vector from the averaged vectors, the incoming vector rotated by −φh about
// z and by −θh about y with the term-by-term Rodrigues formula, and the index mappings.
mod reference {
    use std::f64::consts::PI;

    fn normalize(v: [f64; 3]) -> [f64; 3] {
        let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        [v[0] / len, v[1] / len, v[2] / len]
    }

    fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    }

    fn rotate(v: [f64; 3], axis: [f64; 3], angle: f64) -> [f64; 3] {
        let (c, s) = (angle.cos(), angle.sin());
        let mut out = [v[0] * c, v[1] * c, v[2] * c];
        let t = (axis[0] * v[0] + axis[1] * v[1] + axis[2] * v[2]) * (1.0 - c);
        for k in 0..3 {
            out[k] += axis[k] * t;
        }
        let x = cross(axis, v);
        for k in 0..3 {
            out[k] += x[k] * s;
        }
        out
    }

    /// (θh, θd, φd) of (θi, φi, θo, φo).
    pub fn half_diff(ti: f64, pi: f64, to: f64, po: f64) -> (f64, f64, f64) {
        let vin = [ti.sin() * pi.cos(), ti.sin() * pi.sin(), ti.cos()];
        let vout = [to.sin() * po.cos(), to.sin() * po.sin(), to.cos()];
        let vin_n = normalize(vin);
        let half = normalize([
            (vin[0] + vout[0]) / 2.0,
            (vin[1] + vout[1]) / 2.0,
            (vin[2] + vout[2]) / 2.0,
        ]);
        let theta_h = half[2].clamp(-1.0, 1.0).acos();
        let phi_h = half[1].atan2(half[0]);
        let tmp = rotate(vin_n, [0.0, 0.0, 1.0], -phi_h);
        let diff = rotate(tmp, [0.0, 1.0, 0.0], -theta_h);
        (
            theta_h,
            diff[2].clamp(-1.0, 1.0).acos(),
            diff[1].atan2(diff[0]),
        )
    }

    pub fn index(ti: f64, pi: f64, to: f64, po: f64) -> usize {
        let (th, td, pd) = half_diff(ti, pi, to, po);
        let ih = if th <= 0.0 {
            0
        } else {
            let deg = th / (PI / 2.0) * 90.0;
            ((deg * 90.0).sqrt() as i64).clamp(0, 89) as usize
        };
        let id = ((td / (PI * 0.5) * 90.0) as i64).clamp(0, 89) as usize;
        let pd = if pd < 0.0 { pd + PI } else { pd };
        let ip = ((pd / PI * 360.0 / 2.0) as i64).clamp(0, 179) as usize;
        ip + 180 * id + 180 * 90 * ih
    }
}

fn dir(theta: f64, phi: f64) -> DVec3 {
    DVec3::new(
        theta.sin() * phi.cos(),
        theta.sin() * phi.sin(),
        theta.cos(),
    )
}

#[test]
fn nearest_lookup_matches_the_reference_formulas() {
    let table = index_table();
    let mut mismatches = 0;
    let n = 200_000u64;
    for k in 0..n {
        let ti = uniform(4 * k) * 0.999 * FRAC_PI_2;
        let pi = uniform(4 * k + 1) * 2.0 * PI - PI;
        let to = uniform(4 * k + 2) * 0.999 * FRAC_PI_2;
        let po = uniform(4 * k + 3) * 2.0 * PI - PI;
        let want = reference::index(ti, pi, to, po);
        let got = table
            .lookup(dir(ti, pi), dir(to, po), Interpolation::Nearest)
            .expect("measured");
        if got[0] as usize != want {
            mismatches += 1;
        }
    }
    assert_eq!(mismatches, 0, "of {n} random pairs");
}

#[test]
fn nearest_lookup_worked_examples() {
    // docs/formats.md §1: (θi, φi, θo, φo) in degrees → flat index.
    let table = index_table();
    let d = |x: f64| x.to_radians();
    for ((ti, pi, to, po), ind) in [
        ((0.0, 0.0, 0.0, 0.0), 0usize),
        ((30.0, 0.0, 30.0, 180.0), 5490),
        ((45.0, 0.0, 45.0, 90.0), 912510),
        ((60.0, 20.0, 10.0, 250.0), 799755),
    ] {
        let f = table
            .lookup(dir(d(ti), d(pi)), dir(d(to), d(po)), Interpolation::Nearest)
            .expect("measured");
        assert_eq!(f, [ind as f64, ind as f64 + 0.25, ind as f64 + 0.5]);
    }
}

/// A table affine in the continuous index coordinates is reproduced exactly by trilinear
/// interpolation; the coordinates are computed here from the reference half/difference
/// angles (θh through its square-root mapping, φd folded by π).
#[test]
fn linear_lookup_is_exact_on_affine_tables() {
    let affine = |ih: f64, id: f64, ip: f64| [1.0 + 0.5 * ih, 2.0 + 0.25 * id, 3.0 + 0.125 * ip];
    let table = MeasuredMaterial {
        values: (0..LEN)
            .map(|i| {
                let (a, b, c) = merl::unflat(i);
                affine(a as f64, b as f64, c as f64)
            })
            .collect(),
        measured: vec![true; LEN],
    };
    for k in 0..20_000u64 {
        let ti = uniform(4 * k) * 1.4;
        let pi = uniform(4 * k + 1) * 2.0 * PI;
        let to = uniform(4 * k + 2) * 1.4;
        let po = uniform(4 * k + 3) * 2.0 * PI;
        let (th, td, pd) = reference::half_diff(ti, pi, to, po);
        let pd = if pd < 0.0 { pd + PI } else { pd };
        let u = (
            (th / FRAC_PI_2).sqrt() * 90.0,
            td / FRAC_PI_2 * 90.0,
            pd / PI * 180.0,
        );
        // Stay inside the interpolation domain (no clamping at θ ends, no φd wrap).
        if u.0 > 89.0 || u.1 > 89.0 || u.2 > 179.0 {
            continue;
        }
        let want = affine(u.0, u.1, u.2);
        let got = table
            .lookup(dir(ti, pi), dir(to, po), Interpolation::Linear)
            .expect("measured");
        for c in 0..3 {
            assert!(
                (got[c] - want[c]).abs() < 1e-9 * want[c],
                "pair {k} channel {c}: {} vs {}",
                got[c],
                want[c]
            );
        }
    }
}

#[test]
fn unmeasured_bins_are_masked_never_filled() {
    let mut table = index_table();
    // Mark the bin of one configuration unmeasured.
    let (wi, wo) = (dir(0.5, 0.0), dir(0.7, 2.5));
    let (a, b, c) = merl::index_of(wi, wo);
    let ind = merl::flat(a, b, c);
    table.measured[ind] = false;
    assert_eq!(table.lookup(wi, wo, Interpolation::Nearest), None);
    assert_eq!(table.lookup(wi, wo, Interpolation::Linear), None);
    // Direction sets report the row-major index and carry 0 there; below the horizon is 0.
    let dirs = brdf::DirectionsInput::Pairs(brdf::directions::PairsInput {
        wi: vec![[0.0, 0.0, 1.0], wi.to_array(), [0.6, 0.0, -0.8]],
        wo: vec![[0.0, 0.0, 1.0], wo.to_array(), [0.0, 0.0, 1.0]],
    })
    .validate()
    .expect("valid");
    let mut out = vec![f64::NAN; 9];
    let mut missing = Vec::new();
    table.evaluate(&dirs, Interpolation::Nearest, false, &mut out, &mut missing);
    assert_eq!(missing, [1]);
    assert_eq!(&out[3..6], &[0.0; 3]);
    assert_eq!(&out[6..9], &[0.0; 3]);
    assert_eq!(&out[0..3], &[0.0, 0.25, 0.5]);
}

#[test]
fn evaluate_on_the_merl_layout_reads_bin_centres_back() {
    // At bin centres (which map back to their own bin) the nearest lookup returns the bin.
    let table = index_table();
    let mut checked = 0;
    for ind in (0..LEN).step_by(997) {
        let (i, j, k) = merl::unflat(ind);
        let (th, td, pd) = merl::center_angles(i, j, k);
        let (wi, wo) = brdf::geometry::half_diff_to_std(th, td, pd);
        if wi.z <= 0.0 || wo.z <= 0.0 {
            continue;
        }
        let f = table
            .lookup(wi, wo, Interpolation::Nearest)
            .expect("measured");
        assert_eq!(f[0] as usize, ind);
        checked += 1;
    }
    assert!(checked > 500);
    let mut out = vec![0.0; 3 * LEN];
    let mut missing = Vec::new();
    table.evaluate(
        &Directions::Merl,
        Interpolation::Nearest,
        false,
        &mut out,
        &mut missing,
    );
    assert!(missing.is_empty());
}

// ---------------------------------------------------------------------------------------
// The reader.

fn lambertian_file(rho: f64) -> (MeasuredMaterial, Vec<u8>) {
    let measured: Vec<bool> = (0..LEN)
        .map(|i| merl::bin_directions(i).is_some())
        .collect();
    let values = measured
        .iter()
        .map(|m| if *m { [rho / PI; 3] } else { [0.0; 3] })
        .collect();
    let m = MeasuredMaterial { values, measured };
    let bytes = write_merl(&m);
    (m, bytes)
}

#[test]
fn reader_round_trips_and_masks_negative_values() {
    let (m, mut bytes) = lambertian_file(0.5);
    assert_eq!(bytes.len(), 34_992_012);
    let back = read_merl(&bytes).expect("valid file");
    assert_eq!(back.measured, m.measured);
    assert_eq!(back.measured_count(), 1_111_430);
    for (a, b) in back.values.iter().zip(&m.values) {
        for c in 0..3 {
            assert!((a[c] - b[c]).abs() <= 1e-15 * b[c].abs());
        }
    }
    // A negative green value of a measured bin masks the whole bin.
    let bin = 5490;
    assert!(m.measured[bin]);
    let off = 12 + LEN * 8 + bin * 8;
    bytes[off..off + 8].copy_from_slice(&(-0.5f64).to_le_bytes());
    let back = read_merl(&bytes).expect("valid file");
    assert!(!back.measured[bin]);
    assert_eq!(back.values[bin], [0.0; 3]);
}

#[test]
fn reader_refuses_bad_files() {
    let (_, bytes) = lambertian_file(0.5);
    assert_eq!(
        read_merl(&bytes[..bytes.len() - 1]),
        Err(MerlError::Truncated { bytes: 34_992_011 })
    );
    assert_eq!(
        read_merl(&bytes[..5]),
        Err(MerlError::Truncated { bytes: 5 })
    );
    let mut long = bytes.clone();
    long.push(0);
    assert_eq!(
        read_merl(&long),
        Err(MerlError::Oversized { bytes: 34_992_013 })
    );
    let mut dims = bytes.clone();
    dims[8..12].copy_from_slice(&360i32.to_le_bytes());
    assert_eq!(
        read_merl(&dims),
        Err(MerlError::Dimensions {
            header: [90, 90, 360]
        })
    );
    let mut nan = bytes.clone();
    let off = 12 + 2 * LEN * 8 + 77 * 8;
    nan[off..off + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    assert_eq!(
        read_merl(&nan),
        Err(MerlError::NonFinite {
            channel: 2,
            bin: 77
        })
    );
    let mut inf = bytes.clone();
    inf[12..20].copy_from_slice(&f64::INFINITY.to_le_bytes());
    assert!(matches!(
        read_merl(&inf),
        Err(MerlError::NonFinite { channel: 0, bin: 0 })
    ));
    let none = write_merl(&MeasuredMaterial {
        values: vec![[0.0; 3]; LEN],
        measured: vec![false; LEN],
    });
    assert_eq!(read_merl(&none), Err(MerlError::NoValidMeasurement));
    // Every refusal says what is wrong.
    for e in [
        MerlError::Truncated { bytes: 5 },
        MerlError::Oversized { bytes: 34_992_013 },
        MerlError::Dimensions {
            header: [90, 90, 360],
        },
        MerlError::NonFinite { channel: 1, bin: 3 },
        MerlError::NoValidMeasurement,
    ] {
        assert!(e.to_string().len() > 30, "{e}");
    }
}

// ---------------------------------------------------------------------------------------
// Albedo.

/// A Lambertian table: ∫ ρ/π cos θi dωi = ρ over the measured part, so value / (1 − share)
/// gives ρ back (the closed form), whatever share fell in unmeasured bins near the horizon;
/// either direction can be integrated over.
#[test]
fn albedo_of_a_lambertian_table() {
    use brdf::measured::Integrate;
    let (m, _) = lambertian_file(0.6);
    for over in [Integrate::OverWi, Integrate::OverWo] {
        let points = [(0.0, 0.0), (0.7, 0.0), (1.3, 2.0)];
        let albedo = m.albedo(&points, over, Interpolation::Nearest);
        for a in &albedo {
            assert!(
                a.unmeasured_share >= 0.0 && a.unmeasured_share < 0.05,
                "{a:?}"
            );
            for c in 0..3 {
                let rho = a.value[c] / (1.0 - a.unmeasured_share);
                assert!((rho - 0.6).abs() < 1e-12, "{a:?}");
                assert!(a.error[c] < 0.05 && a.error[c].is_finite(), "{a:?}");
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Weights.

/// Σ over all bins of the bin measure equals the closed-form measure of the whole angle
/// domain: ∫ 4 cos θd sin θh sin θd over θh, θd ∈ [0, π/2], φh, φd ∈ [0, 2π)
/// = 4 · 1 · ½ · (2π)² = 8π².
#[test]
fn merl_weights_sum_to_the_domain_measure() {
    let mut total = 0.0;
    for i in 0..90 {
        for j in 0..90 {
            total += 180.0 * merl_bin_weight(i, j);
        }
    }
    assert!((total - 8.0 * PI * PI).abs() < 1e-12 * total, "{total}");
    // The bins whose sample lies above the horizon cover about (2π)², the measure of
    // (wi, wo) over two hemispheres. Bins that straddle the horizon count whole when their
    // lower edge (the smaller θd) is above it, so the sum exceeds (2π)² by a few percent.
    let valid: f64 = (0..LEN)
        .filter(|&i| merl::bin_directions(i).is_some())
        .map(|i| merl_bin_weight(i / 16200, (i / 180) % 90))
        .sum();
    let ratio = valid / (4.0 * PI * PI);
    assert!((1.0..1.05).contains(&ratio), "{ratio}");
}

/// Each bin's weight against composite Simpson quadrature of the density over the bin
/// (θh edges from the squared mapping), times 2π (φh) and 2 · π/180 (φd, both halves).
#[test]
fn merl_weights_match_quadrature_per_bin() {
    let simpson = |f: &dyn Fn(f64) -> f64, a: f64, b: f64| {
        let n = 64;
        let h = (b - a) / n as f64;
        let mut s = f(a) + f(b);
        for k in 1..n {
            s += f(a + k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0
    };
    for &(i, j) in &[
        (0usize, 0usize),
        (0, 45),
        (1, 10),
        (30, 80),
        (89, 89),
        (60, 3),
    ] {
        let a = (i as f64 / 90.0).powi(2) * FRAC_PI_2;
        let b = ((i + 1) as f64 / 90.0).powi(2) * FRAC_PI_2;
        let c = j as f64 / 90.0 * FRAC_PI_2;
        let d = (j + 1) as f64 / 90.0 * FRAC_PI_2;
        let th = simpson(&|t: f64| t.sin(), a, b);
        let td = simpson(&|t: f64| t.cos() * t.sin(), c, d);
        let want = 4.0 * th * td * 2.0 * PI * 2.0 * PI / 180.0;
        let got = merl_bin_weight(i, j);
        assert!(
            (got - want).abs() < 1e-10 * want,
            "bin ({i}, {j}): {got} vs {want}"
        );
    }
}

/// On the MERL layout itself each bin reads its own value (with either interpolation), so
/// evaluating a MERL material on `{"merl": {}}` gives its table back, masks included.
#[test]
fn the_merl_layout_reads_itself() {
    let mut table = index_table();
    table.measured[912510] = false;
    for interp in [Interpolation::Nearest, Interpolation::Linear] {
        let mut out = vec![0.0; 3 * LEN];
        let mut missing = Vec::new();
        table.evaluate(&Directions::Merl, interp, false, &mut out, &mut missing);
        assert_eq!(missing, [912510]);
        for ind in (0..LEN).step_by(7919) {
            if ind != 912510 {
                assert_eq!(out[3 * ind], ind as f64);
            }
        }
    }
}

#[test]
fn interpolation_parameter() {
    use brdf::ParamInput;
    let name = |s: &str| ParamInput::Name(s.into());
    let linear = [("interpolation".to_string(), name("linear"))];
    assert_eq!(
        Interpolation::from_params(linear.iter().map(|(k, v)| (k.as_str(), v))),
        Ok(Interpolation::Linear)
    );
    assert_eq!(
        Interpolation::from_params(std::iter::empty()),
        Ok(Interpolation::Nearest)
    );
    let bad = [
        ("interpolation".to_string(), name("cubic")),
        ("roughness".to_string(), ParamInput::Number(0.1)),
    ];
    let e = Interpolation::from_params(bad.iter().map(|(k, v)| (k.as_str(), v))).unwrap_err();
    let ptrs: Vec<&str> = e.iter().map(|e| e.pointer.as_str()).collect();
    assert_eq!(ptrs, ["/params/interpolation", "/params/roughness"]);
}
