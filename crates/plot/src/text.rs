//! The embedded font, number formatting for labels and titles, and "nice" axis ticks.

use brdf::ParamValue;
use plotters::style::FontStyle;
use std::sync::Once;

/// The font family every text element uses. It is also the registration key of the embedded
/// font, so the SVG's `font-family` attribute carries this CSS list as it is: viewers draw
/// DejaVu Sans where they have it and their sans-serif otherwise, while layout (label sizes)
/// is always measured with the embedded DejaVu Sans, so the bytes never depend on the machine.
pub const FONT_FAMILY: &str = "DejaVu Sans, sans-serif";

/// DejaVu Sans (Debian `fonts-dejavu-core`; licence in `fonts/DejaVuSans.LICENSE`).
static DEJAVU_SANS: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

/// Registers the embedded font with plotters once per process.
pub(crate) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType file shipped with the crate; a failure here is a
        // build defect, reported by the first render as a missing font, not a panic.
        let _ = plotters::style::register_font(FONT_FAMILY, FontStyle::Normal, DEJAVU_SANS);
    });
}

/// A number with at most `digits` significant digits, trailing zeros trimmed; exponent form
/// outside [1e-3, 1e5).
pub fn number(v: f64, digits: usize) -> String {
    if v == 0.0 {
        return "0".to_string();
    }
    if !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor() as i32;
    if !(-3..5).contains(&mag) {
        let s = format!("{:.*e}", digits.saturating_sub(1), v);
        // Trim the mantissa's trailing zeros: 1.50e-4 -> 1.5e-4.
        if let Some((m, e)) = s.split_once('e') {
            let m = if m.contains('.') {
                m.trim_end_matches('0').trim_end_matches('.')
            } else {
                m
            };
            return format!("{m}e{e}");
        }
        return s;
    }
    let decimals = (digits as i32 - 1 - mag).max(0) as usize;
    let s = format!("{:.*}", decimals, v);
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" {
        "0".to_string()
    } else {
        s
    }
}

/// An angle given in radians, written in degrees ("45°").
pub fn degrees(rad: f64) -> String {
    format!("{}°", number((rad.to_degrees() * 10.0).round() / 10.0, 4))
}

/// A parameter value as a title shows it (an rgb triple with equal channels as one number).
pub fn param_value(v: &ParamValue) -> String {
    match v {
        ParamValue::Scalar(x) => number(*x, 4),
        ParamValue::Rgb([r, g, b]) if r == g && g == b => number(*r, 4),
        ParamValue::Rgb(c) => format!(
            "[{}, {}, {}]",
            number(c[0], 4),
            number(c[1], 4),
            number(c[2], 4)
        ),
        ParamValue::Enum(name) => (*name).to_string(),
    }
}

/// `name = value` pairs joined by ", ".
pub fn param_list<'a, 'b>(params: impl IntoIterator<Item = (&'a str, &'b ParamValue)>) -> String {
    params
        .into_iter()
        .map(|(k, v)| format!("{k} = {}", param_value(v)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Splits `text` at ", " separators into lines of at most about `max_chars` characters.
pub fn wrap(text: &str, max_chars: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut line = String::new();
    for item in text.split(", ") {
        let candidate = if line.is_empty() {
            item.to_string()
        } else {
            format!("{line}, {item}")
        };
        if candidate.chars().count() > max_chars && !line.is_empty() {
            lines.push(format!("{line},"));
            line = item.to_string();
        } else {
            line = candidate;
        }
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

/// A step of 1, 2 or 5 times a power of ten giving about `target` intervals over `span`.
pub fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span / target.max(1) as f64;
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(raw.log10().floor());
    let m = raw / p;
    let nice = if m <= 1.0 {
        1.0
    } else if m <= 2.0 {
        2.0
    } else if m <= 5.0 {
        5.0
    } else {
        10.0
    };
    nice * p
}

/// The smallest multiple of a nice step (about 4 intervals) that is at least `v` (> 0).
pub fn nice_ceil(v: f64) -> f64 {
    let step = nice_step(v, 4);
    (v / step - 1e-9).ceil() * step
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_short() {
        assert_eq!(number(0.2, 4), "0.2");
        assert_eq!(number(0.04, 4), "0.04");
        assert_eq!(number(1e7, 4), "1e7");
        assert_eq!(number(1.5e-4, 4), "1.5e-4");
        assert_eq!(number(12.0, 4), "12");
        assert_eq!(degrees(0.785), "45°");
    }

    #[test]
    fn nice_numbers() {
        assert_eq!(nice_step(1.0, 4), 0.5);
        assert!((nice_ceil(0.159) - 0.2).abs() < 1e-12);
        assert!((nice_ceil(3.2) - 4.0).abs() < 1e-12);
    }

    #[test]
    fn wrapping_keeps_items_whole() {
        let w = wrap("a = 1, bb = 2, ccc = 3", 14);
        assert_eq!(w, ["a = 1, bb = 2,", "ccc = 3"]);
    }
}
