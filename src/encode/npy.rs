//! NumPy `.npy` v1.0 files and raw little-endian bytes (`docs/formats.md`).

use brdf::Dtype;

/// The `.npy` v1.0 preamble (magic, version, header length, header dict, padding and `\n`),
/// its total length a multiple of 64.
pub fn preamble(dtype: Dtype, shape: &[usize]) -> Vec<u8> {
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

/// Writes the preamble into the first elements of `buf` (which must have room for it).
pub fn write_preamble<E: bytemuck::Pod>(buf: &mut [E], preamble: &[u8]) {
    let bytes: &mut [u8] = bytemuck::cast_slice_mut(buf);
    bytes[..preamble.len()].copy_from_slice(preamble);
}

/// f64 table values as [`encode`] writes them, through f32; refused at `/dtype` when the
/// dtype is f16 and a value exceeds its largest finite value (nothing is silently clipped).
pub fn encode_f64(
    values: &[f64],
    shape: &[usize],
    dtype: Dtype,
    npy: bool,
) -> Result<Vec<u8>, crate::pool::Failure> {
    let v32: Vec<f32> = values.iter().map(|v| *v as f32).collect();
    if dtype == Dtype::F16 {
        if let Some(v) = v32.iter().find(|v| v.abs() > 65504.0) {
            return Err(crate::pool::Failure::Problem(
                crate::problem::Problem::field(
                    "/dtype",
                    format!("a value ({v}) exceeds the largest f16 (65504); use dtype f32"),
                ),
            ));
        }
    }
    Ok(encode(&v32, shape, dtype, npy))
}

/// f32 values as little-endian bytes of `dtype` (f16 rounded to nearest even), after the
/// `.npy` preamble of `shape` when `npy`.
pub fn encode(values: &[f32], shape: &[usize], dtype: Dtype, npy: bool) -> Vec<u8> {
    let mut out = if npy {
        preamble(dtype, shape)
    } else {
        Vec::new()
    };
    out.reserve(dtype.size() * values.len());
    for v in values {
        match dtype {
            Dtype::F64 => out.extend_from_slice(&f64::from(*v).to_le_bytes()),
            Dtype::F32 => out.extend_from_slice(&v.to_le_bytes()),
            Dtype::F16 => out.extend_from_slice(&half::f16::from_f32(*v).to_le_bytes()),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn preamble_is_aligned_and_well_formed() {
        for shape in [vec![], vec![5], vec![90, 90, 180, 3], vec![1, 2, 3, 4, 3]] {
            let p = preamble(Dtype::F32, &shape);
            assert_eq!(p.len() % 64, 0);
            assert_eq!(&p[..8], b"\x93NUMPY\x01\x00");
            let hl = u16::from_le_bytes([p[8], p[9]]) as usize;
            assert_eq!(10 + hl, p.len());
            assert_eq!(*p.last().unwrap(), b'\n');
        }
        let p = preamble(Dtype::F64, &[5]);
        let text = std::str::from_utf8(&p[10..]).unwrap();
        assert!(text.starts_with("{'descr': '<f8', 'fortran_order': False, 'shape': (5,), }"));
        let p = preamble(Dtype::F16, &[]);
        assert!(std::str::from_utf8(&p[10..])
            .unwrap()
            .contains("'shape': ()"));
    }

    /// f16 cannot hold 70,000 (its largest finite value is 65,504): refused at `/dtype`, not
    /// written as infinity; f32 holds it, and a value at the limit passes at f16.
    #[test]
    fn f16_overflow_is_refused_not_clipped() {
        let over = encode_f64(&[1.0, 70_000.0], &[2], Dtype::F16, false);
        let Err(crate::pool::Failure::Problem(p)) = over else {
            panic!("not refused");
        };
        assert!(p.detail.contains("65504"), "{}", p.detail);
        let Ok(raw) = encode_f64(&[1.0, 70_000.0], &[2], Dtype::F32, false) else {
            panic!("f32 holds it");
        };
        assert_eq!(&raw[4..8], &70_000.0f32.to_le_bytes());
        let Ok(at_limit) = encode_f64(&[65_504.0], &[1], Dtype::F16, false) else {
            panic!("in range");
        };
        assert_eq!(at_limit, half::f16::from_f32(65_504.0).to_le_bytes());
    }

    #[test]
    fn binary_layouts() {
        let v = [1.0f32, 0.1, 65504.0];
        let raw = encode(&v, &[3], Dtype::F32, false);
        assert_eq!(raw.len(), 12);
        assert_eq!(&raw[4..8], &0.1f32.to_le_bytes());
        let npy = encode(&v, &[3], Dtype::F16, true);
        let pre = preamble(Dtype::F16, &[3]).len();
        assert_eq!(npy.len(), pre + 6);
        assert_eq!(
            &npy[pre + 2..pre + 4],
            &half::f16::from_f32(0.1).to_le_bytes()
        );
    }
}

/// A `.npy` file read back: its shape and its values as f64, in C order.
#[derive(Debug)]
pub struct Array {
    pub shape: Vec<usize>,
    pub values: Vec<f64>,
}

/// Reads a `.npy` file (versions 1 to 3) of little-endian floats (`<f8`, `<f4`, `<f2`) in C
/// order; anything else is refused with a sentence saying why.
pub fn decode(bytes: &[u8]) -> Result<Array, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not a .npy file (no \\x93NUMPY magic)".into());
    }
    let (header_len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(format!(".npy version {v} is not supported")),
    };
    let header = bytes
        .get(start..start + header_len)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or("the .npy header is truncated or not text")?;
    let field = |key: &str| -> Option<&str> {
        let at = header.find(&format!("'{key}':"))? + key.len() + 3;
        Some(header[at..].trim_start())
    };
    let descr = field("descr")
        .and_then(|r| r.strip_prefix('\''))
        .and_then(|r| r.split('\'').next())
        .ok_or("the .npy header has no descr")?;
    let size = match descr {
        "<f8" => 8,
        "<f4" => 4,
        "<f2" => 2,
        other => {
            return Err(format!(
                "dtype {other} is not supported; send <f8, <f4 or <f2"
            ))
        }
    };
    if field("fortran_order").is_some_and(|r| r.starts_with("True")) {
        return Err("Fortran-ordered arrays are not supported; send C order".into());
    }
    let shape_text = field("shape")
        .and_then(|r| r.strip_prefix('('))
        .and_then(|r| r.split(')').next())
        .ok_or("the .npy header has no shape")?;
    let shape: Vec<usize> = shape_text
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse()
                .map_err(|_| format!("bad dimension `{s}` in the .npy shape"))
        })
        .collect::<Result<_, _>>()?;
    let count = shape
        .iter()
        .try_fold(1usize, |n, d| n.checked_mul(*d))
        .ok_or("the .npy shape is too large")?;
    let data = &bytes[start + header_len..];
    if Some(data.len()) != count.checked_mul(size) {
        return Err(format!(
            "the .npy data holds {} bytes; its shape and dtype need {}",
            data.len(),
            count.saturating_mul(size)
        ));
    }
    let values = match size {
        8 => data
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect(),
        4 => data
            .chunks_exact(4)
            .map(|c| f64::from(f32::from_le_bytes(c.try_into().unwrap_or([0; 4]))))
            .collect(),
        _ => data
            .chunks_exact(2)
            .map(|c| half::f16::from_le_bytes([c[0], c[1]]).to_f64())
            .collect(),
    };
    Ok(Array { shape, values })
}

#[cfg(test)]
mod decode_tests {
    use super::*;

    #[test]
    fn reads_back_what_encode_writes() {
        let values = [1.0f32, -0.5, 0.25, 3.0, 7.5, 0.0];
        for dtype in [Dtype::F32, Dtype::F64, Dtype::F16] {
            let file = encode(&values, &[2, 3], dtype, true);
            let a = decode(&file).unwrap();
            assert_eq!(a.shape, [2, 3]);
            let back: Vec<f32> = a.values.iter().map(|v| *v as f32).collect();
            assert_eq!(back, values);
        }
        let file = encode(&values, &[2, 3], Dtype::F32, true);
        assert!(decode(&file[..file.len() - 1])
            .unwrap_err()
            .contains("bytes"));
        assert!(decode(b"nonsense-file").is_err());
    }
}
