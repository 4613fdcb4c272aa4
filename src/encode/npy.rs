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
