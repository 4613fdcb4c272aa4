//! The router and the layer every request passes through ([`crate::observe`]: request id,
//! log line, metrics, problem bodies for bare error statuses, panic catcher).

use crate::observe::{ObserveLayer, RouteLabels};
use crate::problem::Problem;
use crate::routes::{albedo, evaluate, fit, lut, meta, plot};
use crate::state::SharedState;
use axum::http::StatusCode;
use axum::middleware;
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post, MethodRouter};
use axum::Router;
use tower::Layer;

/// A route: method (lower case, as OpenAPI writes it), path template, handler.
pub struct Route {
    pub method: &'static str,
    pub path: &'static str,
    pub handler: fn() -> MethodRouter<SharedState>,
}

/// Every route of the service; the router is built from this list, and
/// `openapi/openapi.json` documents exactly these (a test checks both ways).
pub const ROUTES: &[Route] = &[
    Route {
        method: "get",
        path: "/v1/models",
        handler: || get(meta::list_models),
    },
    Route {
        method: "get",
        path: "/v1/models/{name}",
        handler: || get(meta::one_model),
    },
    Route {
        method: "post",
        path: "/v1/evaluate",
        handler: || post(evaluate::evaluate),
    },
    Route {
        method: "post",
        path: "/v1/albedo",
        handler: || post(albedo::albedo),
    },
    Route {
        method: "post",
        path: "/v1/lut",
        handler: || post(lut::lut),
    },
    Route {
        method: "post",
        path: "/v1/fit",
        handler: || post(fit::fit),
    },
    Route {
        method: "post",
        path: "/v1/plot",
        handler: || post(plot::plot),
    },
    Route {
        method: "get",
        path: "/healthz",
        handler: || get(meta::healthz),
    },
    Route {
        method: "get",
        path: "/readyz",
        handler: || get(meta::readyz),
    },
    Route {
        method: "get",
        path: "/metrics",
        handler: || get(meta::metrics),
    },
    Route {
        method: "get",
        path: "/version",
        handler: || get(meta::version),
    },
    Route {
        method: "get",
        path: "/openapi.json",
        handler: || get(meta::openapi),
    },
];

/// The service: the router inside [`Observe`](crate::observe::Observe).
pub type App = <ObserveLayer as Layer<Router>>::Service;

pub fn router(state: SharedState) -> App {
    let routes = ROUTES.iter().fold(Router::new(), |r, route| {
        r.route(route.path, (route.handler)())
    });
    with_layers(
        routes,
        state,
        RouteLabels::new(ROUTES.iter().map(|r| r.path)),
    )
}

/// The fallback, the token check and [`ObserveLayer`]'s service around it all (separate so
/// that tests can wrap routes of their own, e.g. one that panics; `labels` are their
/// templates).
///
/// Each layer axum stacks costs every request a boxed clone of the service inside it and a
/// boxed future, so there are few: the token check only when tokens are configured (they
/// are fixed before the router is built), and the observe service (request id, panic
/// catcher, problem bodies for bare errors, metrics, log line) around the router, not
/// stacked on each route.
fn with_layers(routes: Router<SharedState>, state: SharedState, labels: RouteLabels) -> App {
    let routes = routes.fallback(not_found);
    let routes = if state.config.auth_tokens.is_empty() {
        routes
    } else {
        routes.layer(middleware::from_fn_with_state(
            state,
            crate::auth::require_token,
        ))
    };
    ObserveLayer::new(state, labels).layer(routes.with_state(state))
}

async fn not_found() -> Response {
    Problem::for_status(StatusCode::NOT_FOUND).into_response()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::problem::PROBLEM_JSON;
    use crate::state::AppState;
    use axum::body::Body;
    use axum::extract::Request;
    use axum::http::header;
    use tower::ServiceExt;

    #[test]
    fn a_panicking_handler_gives_a_problem_500() {
        async fn boom() -> Response {
            panic!("deliberate")
        }
        let state = AppState::new(Config::default());
        let app = with_layers(
            Router::new().route("/boom", get(boom)),
            state,
            RouteLabels::new(["/boom"]),
        );
        let rt = tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap();
        let resp = rt
            .block_on(app.oneshot(Request::builder().uri("/boom").body(Body::empty()).unwrap()))
            .unwrap();
        assert_eq!(resp.status(), StatusCode::INTERNAL_SERVER_ERROR);
        assert_eq!(
            resp.headers().get(header::CONTENT_TYPE).unwrap(),
            PROBLEM_JSON
        );
        assert!(resp.headers().get("x-request-id").is_some());
        assert!(state
            .metrics
            .render()
            .contains("reflectance_http_requests_total{route=\"/boom\",status=\"500\"} 1"));
    }
}
