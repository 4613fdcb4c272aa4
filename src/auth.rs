//! Optional bearer-token authentication: off unless tokens are configured; the operational
//! routes stay open so that probes and scrapers need no secret.

use crate::problem::Problem;
use crate::state::SharedState;
use axum::extract::{Request, State};
use axum::http::{header, HeaderValue};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use subtle::ConstantTimeEq;

/// Routes that never need a token.
pub const OPEN_ROUTES: [&str; 4] = ["/healthz", "/readyz", "/metrics", "/version"];

/// Whether `presented` is one of `tokens`. Every token is compared, each in constant time, so
/// the time taken does not tell how much of a guess was right.
pub fn token_matches(tokens: &[String], presented: &str) -> bool {
    tokens.iter().fold(false, |ok, t| {
        ok | bool::from(t.as_bytes().ct_eq(presented.as_bytes()))
    })
}

pub async fn require_token(State(st): State<SharedState>, req: Request, next: Next) -> Response {
    let tokens = &st.config.auth_tokens;
    if tokens.is_empty() || OPEN_ROUTES.contains(&req.uri().path()) {
        return next.run(req).await;
    }
    let presented = req
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| {
            v.strip_prefix("Bearer ")
                .or_else(|| v.strip_prefix("bearer "))
        })
        .map(str::trim);
    match presented {
        Some(t) if token_matches(tokens, t) => next.run(req).await,
        found => {
            let detail = if found.is_some() {
                "the bearer token is not valid"
            } else {
                "this route needs `Authorization: Bearer <token>`"
            };
            let mut resp = Problem::new("unauthorized", detail).into_response();
            resp.headers_mut().insert(
                header::WWW_AUTHENTICATE,
                HeaderValue::from_static("Bearer realm=\"reflectance\""),
            );
            resp
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_match_exactly() {
        let tokens = vec!["s3cret".to_string(), "other-token".to_string()];
        assert!(token_matches(&tokens, "s3cret"));
        assert!(token_matches(&tokens, "other-token"));
        assert!(!token_matches(&tokens, "s3cre"));
        assert!(!token_matches(&tokens, "s3cret "));
        assert!(!token_matches(&tokens, ""));
        assert!(!token_matches(&[], "s3cret"));
    }
}
