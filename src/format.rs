//! The answer formats of the table endpoints and how a request picks one: `?format=` wins
//! over `Accept`, and each endpoint offers its own subset.

use crate::problem::Problem;
use axum::http::{header, HeaderMap};

/// An answer format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Json,
    Npy,
    Raw,
    /// The MERL `.binary` file (`/v1/evaluate` with the MERL layout).
    Merl,
    /// OpenEXR (`/v1/lut`).
    Exr,
    /// Pictures (`/v1/plot`).
    Svg,
    Png,
}

impl Format {
    pub const ALL: [Format; 7] = [
        Format::Json,
        Format::Npy,
        Format::Raw,
        Format::Merl,
        Format::Exr,
        Format::Svg,
        Format::Png,
    ];

    /// The name `?format=` takes.
    pub fn name(self) -> &'static str {
        match self {
            Format::Json => "json",
            Format::Npy => "npy",
            Format::Raw => "raw",
            Format::Merl => "merl",
            Format::Exr => "exr",
            Format::Svg => "svg",
            Format::Png => "png",
        }
    }

    pub fn parse(s: &str) -> Option<Format> {
        Format::ALL.into_iter().find(|f| f.name() == s)
    }

    pub fn media_type(self) -> &'static str {
        match self {
            Format::Json => "application/json",
            Format::Npy => "application/x-npy",
            Format::Raw => "application/octet-stream",
            Format::Merl => "application/x-merl-binary",
            Format::Exr => "image/x-exr",
            Format::Svg => "image/svg+xml",
            Format::Png => "image/png",
        }
    }

    /// A media range of an `Accept` header (lower-cased), among `offered`: `*/*` means the
    /// endpoint's first format, `application/*` JSON, `image/*` its first image format.
    fn from_media_range(m: &str, offered: &[Format]) -> Option<Format> {
        let first = |pick: &dyn Fn(&Format) -> bool| offered.iter().copied().find(|f| pick(f));
        match m {
            "*/*" => offered.first().copied(),
            "application/*" => first(&|f| *f == Format::Json),
            "image/*" => first(&|f| f.media_type().starts_with("image/")),
            "image/aces" => first(&|f| *f == Format::Exr),
            m => first(&|f| f.media_type() == m),
        }
    }
}

/// The format an `Accept` header asks for among `offered`: the listed type with the highest
/// q (first among equals; q ≤ 0 and unparsable q skipped). A missing or empty header means
/// the endpoint's first (default) format; `None` when nothing listed is offered (406).
pub fn negotiate(accept: Option<&str>, offered: &[Format]) -> Option<Format> {
    let accept = match accept {
        None => return offered.first().copied(),
        Some(a) if a.trim().is_empty() => return offered.first().copied(),
        Some(a) => a,
    };
    let mut best: Option<(f32, Format)> = None;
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
        let Some(format) = Format::from_media_range(&media, offered) else {
            continue;
        };
        if best.is_none_or(|(bq, _)| q > bq) {
            best = Some((q, format));
        }
    }
    best.map(|(_, f)| f)
}

/// The format a request to `path` (offering `offered`) asks for: `?format=` first, then
/// `Accept`.
pub fn choose(
    path: &str,
    offered: &[Format],
    query: Option<&str>,
    headers: &HeaderMap,
) -> Result<Format, Problem> {
    let asked = query.and_then(|q| {
        q.split('&')
            .map(|pair| pair.split_once('=').unwrap_or((pair, "")))
            .find(|(k, _)| *k == "format")
            .map(|(_, v)| v)
    });
    if let Some(name) = asked {
        return Format::parse(name)
            .filter(|f| offered.contains(f))
            .ok_or_else(|| {
                let names: Vec<&str> = offered.iter().map(|f| f.name()).collect();
                Problem::new(
                    "bad-request",
                    format!(
                        "query parameter `format` of {path} must be one of: {}",
                        names.join(", ")
                    ),
                )
            });
    }
    // A header that is not visible ASCII matches nothing.
    let accept = headers
        .get(header::ACCEPT)
        .map(|v| v.to_str().unwrap_or("\u{0}"));
    negotiate(accept, offered).ok_or_else(|| {
        let types: Vec<&str> = offered.iter().map(|f| f.media_type()).collect();
        Problem::new(
            "not-acceptable",
            format!(
                "the Accept header names no format {path} produces: {} (or use ?format=)",
                types.join(", ")
            ),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const EVALUATE: &[Format] = &[Format::Json, Format::Npy, Format::Raw, Format::Merl];
    const LUT: &[Format] = &[Format::Json, Format::Npy, Format::Raw, Format::Exr];
    const ALBEDO: &[Format] = &[Format::Json, Format::Npy, Format::Raw];

    #[test]
    fn accept_negotiation() {
        assert_eq!(negotiate(None, EVALUATE), Some(Format::Json));
        assert_eq!(negotiate(Some(" "), EVALUATE), Some(Format::Json));
        assert_eq!(negotiate(Some("*/*"), EVALUATE), Some(Format::Json));
        assert_eq!(
            negotiate(Some("application/x-npy"), EVALUATE),
            Some(Format::Npy)
        );
        assert_eq!(
            negotiate(
                Some("application/json;q=0.5, application/octet-stream"),
                EVALUATE
            ),
            Some(Format::Raw)
        );
        assert_eq!(negotiate(Some("text/html"), EVALUATE), None);
        assert_eq!(
            negotiate(Some("application/x-npy;q=0, */*;q=0.1"), EVALUATE),
            Some(Format::Json)
        );
        assert_eq!(negotiate(Some("image/x-exr"), LUT), Some(Format::Exr));
        assert_eq!(negotiate(Some("image/aces"), LUT), Some(Format::Exr));
        assert_eq!(negotiate(Some("image/x-exr"), ALBEDO), None);
        assert_eq!(negotiate(Some("image/x-exr"), EVALUATE), None);
        assert_eq!(
            negotiate(Some("image/x-exr, application/x-npy;q=0.5"), ALBEDO),
            Some(Format::Npy)
        );
        assert_eq!(
            negotiate(Some("application/json;q=0.2, image/x-exr"), LUT),
            Some(Format::Exr)
        );
        const PLOT: &[Format] = &[Format::Svg, Format::Png];
        assert_eq!(negotiate(None, PLOT), Some(Format::Svg));
        assert_eq!(negotiate(Some("*/*"), PLOT), Some(Format::Svg));
        assert_eq!(negotiate(Some("image/png"), PLOT), Some(Format::Png));
        assert_eq!(negotiate(Some("image/*"), PLOT), Some(Format::Svg));
        assert_eq!(negotiate(Some("application/json"), PLOT), None);
        // Equal q: the first listed wins.
        assert_eq!(
            negotiate(Some("application/octet-stream, application/x-npy"), LUT),
            Some(Format::Raw)
        );
    }

    #[test]
    fn query_wins_and_is_checked_against_the_endpoint() {
        let mut headers = HeaderMap::new();
        headers.insert(header::ACCEPT, "application/x-npy".parse().unwrap());
        assert_eq!(
            choose("/v1/lut", LUT, Some("a=1&format=exr"), &headers).unwrap(),
            Format::Exr
        );
        assert_eq!(choose("/v1/lut", LUT, None, &headers).unwrap(), Format::Npy);
        let p = choose("/v1/albedo", ALBEDO, Some("format=exr"), &headers).unwrap_err();
        assert_eq!(p.status, 400);
        assert!(p
            .detail
            .contains("/v1/albedo must be one of: json, npy, raw"));
        headers.insert(header::ACCEPT, "text/html".parse().unwrap());
        let p = choose("/v1/evaluate", EVALUATE, None, &headers).unwrap_err();
        assert_eq!(p.status, 406);
        assert!(p.detail.contains("application/x-merl-binary"));
    }
}
