//! OpenEXR files of lookup tables (`docs/formats.md` §3): the metadata as attributes, the
//! bytes reproducible.

use brdf::lut::{LutKind, LutTable};
use brdf::Dtype;
use exr::prelude::*;
use std::io::Cursor;

/// EXR channel names, by table channel: renderers upload DFG tables as RG(B) textures.
pub const EXR_CHANNELS: [&str; 3] = ["R", "G", "B"];

/// The table as a single-part scan-line OpenEXR file: W × H pixels (albedo_average: 1 × N),
/// line 0 = row 0 = the smallest roughness, written first (INCREASING_Y), channels R, G, B
/// holding the table's channels in order, f32 or f16 samples, ZIP compression. The metadata
/// goes in as text attributes (each also as part of the whole JSON in `metadata`); the file
/// is byte-for-byte reproducible.
pub fn encode(
    table: &LutTable,
    metadata: &serde_json::Value,
) -> std::result::Result<Vec<u8>, String> {
    let (height, width, channels) = match table.kind {
        LutKind::AlbedoAverage => (table.shape[0], 1, 1),
        _ => (table.shape[0], table.shape[1], table.shape[2]),
    };
    let texels = width * height;
    let list: Vec<AnyChannel<FlatSamples>> = (0..channels)
        .map(|c| {
            let column = table.values.iter().skip(c).step_by(channels).copied();
            let samples = match table.dtype {
                Dtype::F16 => FlatSamples::F16(column.map(f16::from_f32).collect()),
                _ => FlatSamples::F32(column.collect()),
            };
            AnyChannel::new(EXR_CHANNELS[c], samples)
        })
        .collect();
    debug_assert!(list.iter().all(|c| c.sample_data.len() == texels));

    let mut attributes = LayerAttributes::named(table.kind.name());
    attributes.software_name = Some(Text::from(concat!(
        "reflectance ",
        env!("CARGO_PKG_VERSION")
    )));
    attributes.comments = Some(text(&format!(
        "{} {} lookup table of {}; see the attribute `metadata`",
        table.kind.name(),
        table
            .shape
            .iter()
            .map(|d| d.to_string())
            .collect::<Vec<_>>()
            .join("x"),
        table.model
    )));
    let field = |key: &str| -> String {
        match metadata.get(key) {
            Some(serde_json::Value::String(s)) => s.clone(),
            Some(v) => v.to_string(),
            None => String::new(),
        }
    };
    let channel_map: Vec<String> = table
        .channels
        .iter()
        .enumerate()
        .map(|(i, c)| format!("{}={c}", EXR_CHANNELS[i]))
        .collect();
    let mut add = |name: &str, value: String| {
        attributes
            .other
            .insert(Text::from(name), AttributeValue::Text(text(&value)));
    };
    add("kind", table.kind.name().to_string());
    add("model", table.model.to_string());
    add("params", field("params"));
    add("component", table.component.to_string());
    if table.layout.is_some() {
        add("layout", field("layout"));
    }
    add("tableChannels", channel_map.join(","));
    add("colourChannel", table.colour_channel.to_string());
    add("axes", field("axes"));
    add(
        "rowOrder",
        format!("line 0 first (INCREASING_Y): {}", table.row_order),
    );
    add("dtype", field("dtype"));
    add("integration", table.integration.to_string());
    add("rule", field("rule"));
    add("precision", table.precision.to_string());
    add("fresnel", table.fresnel.to_string());
    add("metadata", metadata.to_string());
    attributes.other.insert(
        Text::from("maxError"),
        AttributeValue::F32(table.max_error as f32),
    );

    let encoding = Encoding {
        compression: Compression::ZIP16,
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    };
    let layer = Layer::new(
        (width, height),
        attributes,
        encoding,
        AnyChannels::sort(list.into()),
    );
    let image = Image::from_layer(layer);
    let mut out = Cursor::new(Vec::new());
    image
        .write()
        .to_buffered(&mut out)
        .map_err(|e| format!("EXR encoding failed: {e}"))?;
    let mut bytes = out.into_inner();
    sort_header_attributes(&mut bytes)?;
    Ok(bytes)
}

/// EXR text is Latin-1; anything else (not produced by this service) becomes `?`.
fn text(s: &str) -> Text {
    Text::new_or_none(s).unwrap_or_else(|| {
        let latin: String = s
            .chars()
            .map(|c| if (c as u32) < 256 { c } else { '?' })
            .collect();
        Text::new_or_panic(latin)
    })
}

/// The exr crate keeps custom attributes in a `HashMap`, so their order in the header varies
/// from process to process. The header of a single-part file is a list of (name, type, size,
/// value) records ended by a 0 byte; sorting the records by name changes neither the header's
/// length nor the offset table after it, and makes the file reproducible.
fn sort_header_attributes(bytes: &mut [u8]) -> std::result::Result<(), String> {
    let bad = || "EXR header not as expected".to_string();
    if bytes.len() < 8 || bytes[..4] != [0x76, 0x2f, 0x31, 0x01] {
        return Err(bad());
    }
    let flags = u32::from_le_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]);
    if flags & 0x1000 != 0 {
        return Err(bad()); // multi-part: not written here
    }
    let cstr_end = |from: usize| -> Option<usize> {
        bytes[from..].iter().position(|b| *b == 0).map(|p| from + p)
    };
    let mut records: Vec<(Vec<u8>, std::ops::Range<usize>)> = Vec::new();
    let mut p = 8;
    loop {
        if *bytes.get(p).ok_or_else(bad)? == 0 {
            break;
        }
        let name_end = cstr_end(p).ok_or_else(bad)?;
        let type_end = cstr_end(name_end + 1).ok_or_else(bad)?;
        let size_at = type_end + 1;
        let size_bytes: [u8; 4] = bytes
            .get(size_at..size_at + 4)
            .and_then(|s| s.try_into().ok())
            .ok_or_else(bad)?;
        let size = usize::try_from(i32::from_le_bytes(size_bytes)).map_err(|_| bad())?;
        let end = size_at + 4 + size;
        if end > bytes.len() {
            return Err(bad());
        }
        records.push((bytes[p..name_end].to_vec(), p..end));
        p = end;
    }
    let start = 8;
    let mut sorted = Vec::with_capacity(p - start);
    records.sort_by(|a, b| a.0.cmp(&b.0));
    for (_, range) in &records {
        sorted.extend_from_slice(&bytes[range.clone()]);
    }
    bytes[start..p].copy_from_slice(&sorted);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A header with attributes out of order: sorting keeps the length and the records.
    #[test]
    fn header_records_are_sorted_by_name() {
        let mut file = vec![0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0];
        let record = |name: &str, value: &[u8]| {
            let mut r = Vec::new();
            r.extend_from_slice(name.as_bytes());
            r.push(0);
            r.extend_from_slice(b"string\0");
            r.extend_from_slice(&(value.len() as i32).to_le_bytes());
            r.extend_from_slice(value);
            r
        };
        for (n, v) in [("zeta", &b"3"[..]), ("alpha", b"12"), ("mid", b"")] {
            file.extend(record(n, v));
        }
        file.push(0);
        file.extend_from_slice(&[9, 9, 9]); // the offset table and chunks
        let len = file.len();
        sort_header_attributes(&mut file).unwrap();
        assert_eq!(file.len(), len);
        let mut want = vec![0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0];
        for (n, v) in [("alpha", &b"12"[..]), ("mid", b""), ("zeta", b"3")] {
            want.extend(record(n, v));
        }
        want.push(0);
        want.extend_from_slice(&[9, 9, 9]);
        assert_eq!(file, want);
        assert!(sort_header_attributes(&mut [0u8; 4]).is_err());
    }
}
