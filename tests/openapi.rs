//! The contract, the served copy and the router agree, and the model-derived parts of the
//! document match the registry.

use axum::body::Body;
use axum::http::{Method, Request, StatusCode};
use reflectance::app::{router, ROUTES};
use reflectance::config::Config;
use reflectance::state::AppState;
use serde_json::Value;
use tower::ServiceExt;

fn document() -> Value {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi/openapi.json"))
            .expect("openapi/openapi.json");
    serde_json::from_str(&text).expect("the document is JSON")
}

fn documented_operations(doc: &Value) -> Vec<(String, String)> {
    let mut ops = Vec::new();
    for (path, item) in doc["paths"].as_object().expect("paths") {
        for (method, _) in item.as_object().expect("path item") {
            ops.push((method.clone(), path.clone()));
        }
    }
    ops.sort();
    ops
}

/// What `GET /openapi.json` answers is the file in the repository, byte for byte.
#[test]
fn served_copy_is_the_file() {
    let file = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi/openapi.json")).unwrap();
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let app = router(AppState::new(Config::default()));
    let req = Request::builder()
        .uri("/openapi.json")
        .body(Body::empty())
        .unwrap();
    let served = rt.block_on(async {
        let resp = app.oneshot(req).await.unwrap();
        assert_eq!(resp.status(), StatusCode::OK);
        assert_eq!(
            resp.headers().get("content-type").unwrap(),
            "application/json"
        );
        axum::body::to_bytes(resp.into_body(), usize::MAX)
            .await
            .unwrap()
    });
    assert!(
        served.as_ref() == file.as_slice(),
        "the served document differs from openapi/openapi.json (rebuild?)"
    );
    assert_eq!(document()["openapi"], "3.1.0");
}

#[test]
fn model_schemas_match_the_registry() {
    let doc = document();
    let mut synced = doc.clone();
    reflectance::openapi::sync_models(&mut synced);
    assert!(
        synced == doc,
        "openapi/openapi.json is out of date with the model registry: run `cargo run -- openapi`"
    );
    let names: Vec<&str> = brdf::models::MODELS.iter().map(|m| m.info().name).collect();
    let documented: Vec<&str> = doc["components"]["schemas"]["ModelName"]["enum"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(documented, names);
    for m in brdf::models::MODELS {
        let info = m.info();
        let props = &doc["components"]["schemas"][format!("Params_{}", info.name)]["properties"];
        for p in info.parameters {
            assert!(
                props.get(p.name).is_some(),
                "{}: {} undocumented",
                info.name,
                p.name
            );
        }
    }
}

#[test]
fn every_reference_resolves() {
    let doc = document();
    fn walk(v: &Value, doc: &Value, seen: &mut usize) {
        match v {
            Value::Object(m) => {
                if let Some(Value::String(r)) = m.get("$ref") {
                    let ptr = r.strip_prefix('#').expect("local reference");
                    assert!(doc.pointer(ptr).is_some(), "unresolved {r}");
                    *seen += 1;
                }
                m.values().for_each(|x| walk(x, doc, seen));
            }
            Value::Array(a) => a.iter().for_each(|x| walk(x, doc, seen)),
            _ => {}
        }
    }
    let mut seen = 0;
    walk(&doc, &doc, &mut seen);
    assert!(seen > 20);
}

#[test]
fn router_and_document_agree() {
    let doc = document();
    let documented = documented_operations(&doc);
    // The router is built from ROUTES, so this is the router's own list.
    let mut routed: Vec<(String, String)> = ROUTES
        .iter()
        .map(|r| (r.method.to_string(), r.path.to_string()))
        .collect();
    routed.sort();
    assert_eq!(
        documented, routed,
        "documented operations differ from the routes"
    );

    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let app = router(AppState::new(Config::default()));
    let model = brdf::models::MODELS[0].info().name;
    for (method, path) in &documented {
        let uri = path.replace("{name}", model);
        let m = Method::from_bytes(method.to_uppercase().as_bytes()).unwrap();
        let req = Request::builder()
            .method(m)
            .uri(&uri)
            .body(Body::empty())
            .unwrap();
        let status = rt.block_on(app.clone().oneshot(req)).unwrap().status();
        assert!(
            status != StatusCode::NOT_FOUND && status != StatusCode::METHOD_NOT_ALLOWED,
            "{method} {uri} answered {status}"
        );
        // Every documented status of the operation is a real status code.
        for code in doc["paths"][path][method]["responses"]
            .as_object()
            .unwrap()
            .keys()
        {
            let c: u16 = code.parse().expect("explicit status codes only");
            assert!(StatusCode::from_u16(c).is_ok());
        }
    }
}
