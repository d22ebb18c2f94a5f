//! The control API in process: its routes are the OpenAPI document's, which is committed, malformed requests
//! (seeded random methods, paths, headers and bodies) get a clear JSON 4xx and never crash
//! it, the token is checked, and the disk watch closes a session at the reserve.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::Arc;

use axum::body::Body;
use axum::http::{Request, StatusCode};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stretchcap_actors::SystemClock;
use stretchcap_sensor::Layout;
use stretchcap_settings::SessionConfig;
use tower::ServiceExt;

use super::*;
use crate::disk::FreeSpace;
use crate::service::ServiceSetup;
use crate::watch_disk;
use stretchcap_stages::lab::LabLayout;

async fn service(out: &std::path::Path) -> Arc<Service> {
    service_with(out, |_| {}).await
}

async fn service_with(out: &std::path::Path, change: impl FnOnce(&mut SessionConfig)) -> Arc<Service> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sensors/paper-3x2.toml");
    let toml = std::fs::read_to_string(&path).unwrap();
    let layout = Layout::from_toml(&toml, "paper-3x2.toml").unwrap();
    let mut config = SessionConfig::new("api", out);
    config.serve.disk_reserve_mb = 10;
    change(&mut config);
    let setup = ServiceSetup {
        config: Arc::new(config),
        layout: LabLayout { layout, toml },
        mocap: false,
        clock: SystemClock::shared(),
        token: None,
    };
    Arc::new(Service::start(setup).await)
}

async fn call(
    app: &Router,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: Vec<u8>,
) -> (StatusCode, Vec<u8>) {
    let mut req = Request::builder().method(method).uri(path);
    for (k, v) in headers {
        req = req.header(*k, *v);
    }
    let r = app.clone().oneshot(req.body(Body::from(body)).unwrap()).await.unwrap();
    let status = r.status();
    (status, axum::body::to_bytes(r.into_body(), usize::MAX).await.unwrap().to_vec())
}

fn json(bytes: &[u8]) -> serde_json::Value {
    serde_json::from_slice(bytes).unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(bytes)))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_documented_route_is_served() {
    let routes = routes();
    let expected = [
        ("get", "/health"),
        ("get", "/metrics"),
        ("get", "/openapi.json"),
        ("get", "/sessions"),
        ("get", "/sessions/{id}"),
        ("patch", "/sessions/{id}/annotations"),
        ("post", "/sessions"),
        ("post", "/sessions/{id}/rezero"),
        ("post", "/sessions/{id}/stop"),
    ];
    let expected: Vec<(String, String)> = expected.iter().map(|(m, p)| (m.to_string(), p.to_string())).collect();
    assert_eq!(routes.to_vec(), expected);
    let dir = tempfile::tempdir().unwrap();
    let app = router(ApiState { service: service(dir.path()).await, token: None, mocap: false });
    for (method, path) in routes {
        let path = path.replace("{id}", "current");
        let (status, body) = call(&app, &method.to_uppercase(), &path, &[], Vec::new()).await;
        let no_route = status == StatusCode::NOT_FOUND && String::from_utf8_lossy(&body).contains("no such endpoint");
        assert!(!no_route, "{method} {path}: {status}");
    }
    // The document served is the generated one.
    let (status, body) = call(&app, "GET", "/openapi.json", &[], Vec::new()).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(json(&body), serde_json::from_str::<serde_json::Value>(openapi_json()).unwrap());
}

/// `docs/openapi.json` is what the handlers generate, so a change of the API shows in review.
/// `STRETCHCAP_BLESS=1` rewrites it.
#[test]
fn the_committed_document_is_the_generated_one() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/openapi.json");
    let generated = format!("{}\n", openapi_json());
    if std::env::var_os("STRETCHCAP_BLESS").is_some() {
        std::fs::write(&path, &generated).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "{} is not what the handlers generate; run `STRETCHCAP_BLESS=1 cargo test -p stretchcap-service --lib committed_document` and review the diff",
        path.display()
    );
}

#[test]
fn the_document_carries_the_schemas_of_the_types() {
    let doc: serde_json::Value = serde_json::from_str(openapi_json()).unwrap();
    assert_eq!(doc["openapi"], "3.1.0");
    let schemas = &doc["components"]["schemas"];
    // From the types' serde attributes: unknown fields refused, options nullable.
    assert_eq!(schemas["StartRequest"]["additionalProperties"], false, "{}", schemas["StartRequest"]);
    assert_eq!(schemas["StartRequest"]["properties"]["name"]["pattern"], "^[A-Za-z0-9._-]{1,100}$");
    assert!(schemas["Annotations"]["properties"]["notes"]["type"].as_array().unwrap().contains(&"null".into()));
    let states: Vec<&str> =
        schemas["ListedState"]["enum"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert_eq!(states, ["recording", "closed", "recovered", "interrupted"]);
    assert!(schemas["Health"]["required"].as_array().unwrap().contains(&"sync_offset_ms".into()));
    assert!(schemas["StageState"]["enum"].as_array().unwrap().contains(&"failed".into()));
    assert_eq!(doc["components"]["securitySchemes"]["bearer"]["scheme"], "bearer");
    let start = &doc["paths"]["/sessions"]["post"]["requestBody"];
    assert_eq!(start["required"], false);
    assert_eq!(start["content"]["application/json"]["schema"]["$ref"], "#/components/schemas/StartRequest");
    assert_eq!(doc["paths"]["/sessions/{id}/annotations"]["patch"]["requestBody"]["required"], true);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sessions_start_stop_annotate_and_list() {
    let dir = tempfile::tempdir().unwrap();
    let app = router(ApiState { service: service(dir.path()).await, token: None, mocap: false });
    let ct = [("content-type", "application/json")];
    let (status, body) = call(&app, "POST", "/sessions", &ct, br#"{"subject": "P7", "name": "arm"}"#.to_vec()).await;
    assert_eq!(status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&body));
    let s = json(&body);
    let id = s["id"].as_str().unwrap().to_string();
    assert!(id.starts_with("arm-") && s["state"] == "recording", "{s}");
    let (status, body) = call(&app, "POST", "/sessions", &[], Vec::new()).await;
    assert_eq!(status, StatusCode::CONFLICT);
    assert!(json(&body)["error"].as_str().unwrap().contains(&id));
    let (status, body) = call(&app, "PATCH", "/sessions/current/annotations", &ct, br#"{"notes": "n"}"#.to_vec()).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    assert_eq!(json(&body)["annotations"], serde_json::json!({"subject": "P7", "notes": "n"}));
    let (status, body) = call(&app, "PATCH", "/sessions/current/annotations", &ct, Vec::new()).await;
    assert_eq!(status, StatusCode::BAD_REQUEST, "a PATCH without a body (schemathesis found it accepted)");
    assert!(json(&body)["error"].as_str().unwrap().contains("body is required"));
    let (status, body) = call(&app, "POST", "/sessions/nope/stop", &[], Vec::new()).await;
    assert_eq!(status, StatusCode::NOT_FOUND, "{}", String::from_utf8_lossy(&body));
    let (status, body) = call(&app, "POST", &format!("/sessions/{id}/stop"), &[], Vec::new()).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    assert_eq!(json(&body)["state"], "closed");
    let (_, body) = call(&app, "GET", "/sessions", &[], Vec::new()).await;
    let list = json(&body);
    assert_eq!(list.as_array().unwrap().len(), 1);
    assert!(list[0]["rows"]["pipeline_events"].as_u64().unwrap() > 0, "{list}");
    let (status, _) = call(&app, "POST", "/sessions/current/stop", &[], Vec::new()).await;
    assert_eq!(status, StatusCode::CONFLICT);
    let (status, body) = call(&app, "POST", "/sessions", &ct, br#"{"name": "../etc"}"#.to_vec()).await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert!(json(&body)["error"].as_str().unwrap().contains("name"));
    let (status, body) = call(&app, "POST", "/sessions", &ct, br#"{"subjekt": "P7"}"#.to_vec()).await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert!(json(&body)["error"].as_str().unwrap().contains("subjekt"), "{}", String::from_utf8_lossy(&body));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_token_is_compared_and_required() {
    let dir = tempfile::tempdir().unwrap();
    let app = router(ApiState { service: service(dir.path()).await, token: Some("tok-123".into()), mocap: false });
    for auth in [None, Some("Bearer tok-12"), Some("Bearer tok-1234"), Some("tok-123"), Some("Basic dG9rLTEyMw==")] {
        let headers: Vec<(&str, &str)> = auth.map(|a| ("authorization", a)).into_iter().collect();
        let (status, body) = call(&app, "GET", "/sessions", &headers, Vec::new()).await;
        assert_eq!(status, StatusCode::UNAUTHORIZED, "{auth:?}");
        assert!(json(&body)["error"].as_str().unwrap().contains("bearer token"));
    }
    let (status, body) = call(&app, "GET", "/health", &[("authorization", "Bearer tok-123")], Vec::new()).await;
    // No source has sent anything here: degraded, and said so by the status code too.
    assert_eq!(json(&body)["status"], "degraded");
    assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE);
}

/// A random request: mostly near the real routes, with broken paths, headers and bodies.
fn random_request(rng: &mut ChaCha8Rng) -> (String, String, Vec<(String, String)>, Vec<u8>) {
    const METHODS: &[&str] = &["GET", "POST", "PATCH", "PUT", "DELETE", "HEAD", "OPTIONS"];
    const PATHS: &[&str] = &[
        "/sessions",
        "/sessions/current",
        "/sessions/current/stop",
        "/sessions/current/annotations",
        "/sessions/%2e%2e/stop",
        "/sessions/../../etc/passwd",
        "/sessions/a%00b",
        "/sessions/%ZZ",
        "/sessions//stop",
        "/health",
        "/metrics",
        "/openapi.json",
        "/",
        "/sessions/current/annotations/x",
    ];
    const BODIES: &[&str] = &[
        r#"{"subject": "P1"}"#,
        r#"{"name": "ok-name", "notes": "n"}"#,
        r#"{"name": 5}"#,
        r#"{"notes": null}"#,
        r#"[1, 2, 3]"#,
        r#"{"subject": "P1""#,
        "null",
        r#""just a string""#,
        r#"{"name": "a/b"}"#,
    ];
    let (method, mut path) = if rng.random_bool(0.7) {
        // A real route, its id current, made up or broken.
        let routes = routes();
        let (m, p) = &routes[rng.random_range(0..routes.len())];
        let ids = ["current", "nope", "..", "%2F", "lab-1", "%00"];
        (m.to_uppercase(), p.replace("{id}", ids[rng.random_range(0..ids.len())]))
    } else {
        (METHODS[rng.random_range(0..METHODS.len())].to_string(), PATHS[rng.random_range(0..PATHS.len())].to_string())
    };
    if rng.random_bool(0.2) {
        let n = rng.random_range(1..300);
        path.push_str(&"x".repeat(n));
    }
    let mut headers = Vec::new();
    if rng.random_bool(0.7) {
        let ct = ["application/json", "text/plain", "application/json; charset=utf-8", "", "application/jsonx"];
        headers.push(("content-type".to_string(), ct[rng.random_range(0..ct.len())].to_string()));
    }
    let mut body = match rng.random_range(0..4) {
        0 => Vec::new(),
        1 => BODIES[rng.random_range(0..BODIES.len())].as_bytes().to_vec(),
        2 => (0..rng.random_range(0..200)).map(|_| rng.random::<u8>()).collect(),
        _ => {
            // Deep nesting, huge strings.
            if rng.random_bool(0.5) {
                let d = rng.random_range(1..5000);
                format!("{}{}", "[".repeat(d), "]".repeat(d)).into_bytes()
            } else {
                format!(r#"{{"notes": "{}"}}"#, "n".repeat(rng.random_range(1..100_000))).into_bytes()
            }
        }
    };
    if !body.is_empty() && rng.random_bool(0.3) {
        let i = rng.random_range(0..body.len());
        body[i] = rng.random();
    }
    (method, path, headers, body)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_requests_get_a_clear_4xx_and_never_break_the_service() {
    let dir = tempfile::tempdir().unwrap();
    let service = service(dir.path()).await;
    let app = router(ApiState { service: service.clone(), token: None, mocap: false });
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut seen = std::collections::BTreeMap::new();
    for _ in 0..1500 {
        let (method, path, headers, body) = random_request(&mut rng);
        let h: Vec<(&str, &str)> = headers.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
        let Ok(uri) = path.parse::<axum::http::Uri>() else { continue };
        let (status, bytes) = call(&app, &method, &uri.to_string(), &h, body.clone()).await;
        *seen.entry(status.as_u16()).or_insert(0) += 1;
        // 503 from /health is its answer "degraded" (no source sends here), not a failure.
        let degraded_health = status == StatusCode::SERVICE_UNAVAILABLE && uri.path() == "/health";
        assert!(
            !status.is_server_error() || degraded_health,
            "{method} {path} {headers:?} {:?}: {status}",
            String::from_utf8_lossy(&body)
        );
        if status.is_client_error() && method != "HEAD" {
            let v = json(&bytes);
            assert!(v["error"].as_str().is_some_and(|e| !e.is_empty()), "{method} {path}: {v}");
        }
    }
    eprintln!("statuses: {seen:?}");
    assert!(seen.keys().filter(|s| (400..500).contains(*s)).count() >= 5, "{seen:?}");
    // Still serving: stop whatever the fuzzing left recording, then a clean session.
    let _ = service.stop_session(None, "test").await;
    let (status, body) = call(&app, "POST", "/sessions", &[], Vec::new()).await;
    assert_eq!(status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&body));
    let (status, _) = call(&app, "POST", "/sessions/current/stop", &[], Vec::new()).await;
    assert_eq!(status, StatusCode::OK);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn at_the_disk_reserve_the_session_is_closed_and_new_ones_refused() {
    let dir = tempfile::tempdir().unwrap();
    let service = service(dir.path()).await;
    let app = router(ApiState { service: service.clone(), token: None, mocap: false });
    let free = Arc::new(std::sync::atomic::AtomicU64::new(50_000_000));
    let probe: FreeSpace = {
        let free = free.clone();
        Arc::new(move |_: &std::path::Path| Ok(free.load(std::sync::atomic::Ordering::Relaxed)))
    };
    let (status, body) = call(&app, "POST", "/sessions", &[], Vec::new()).await;
    assert_eq!(status, StatusCode::CREATED);
    let id = json(&body)["id"].as_str().unwrap().to_string();
    watch_disk(&service, &probe).await;
    assert!(service.live().is_some(), "50 MB free is above the 10 MB reserve");
    free.store(5_000_000, std::sync::atomic::Ordering::Relaxed);
    watch_disk(&service, &probe).await;
    assert!(service.live().is_none(), "the session was not closed at the reserve");
    let (_, body) = call(&app, "GET", &format!("/sessions/{id}"), &[], Vec::new()).await;
    assert_eq!(json(&body)["state"], "closed");
    let (status, body) = call(&app, "POST", "/sessions", &[], Vec::new()).await;
    assert_eq!(status.as_u16(), 507);
    assert!(json(&body)["error"].as_str().unwrap().contains("reserve"), "{}", String::from_utf8_lossy(&body));
    let (status, body) = call(&app, "GET", "/health", &[], Vec::new()).await;
    assert!(json(&body)["refusing_sessions"].as_str().is_some());
    assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE);
    let (_, body) = call(&app, "GET", "/metrics", &[], Vec::new()).await;
    let text = String::from_utf8(body).unwrap();
    assert!(text.contains("stretchcap_refusing_sessions 1\n"), "{text}");
    assert!(text.contains("stretchcap_events_total{meter=\"service.disk_full\"} 1\n"), "{text}");
    free.store(60_000_000, std::sync::atomic::Ordering::Relaxed);
    watch_disk(&service, &probe).await;
    let (status, _) = call(&app, "POST", "/sessions", &[], Vec::new()).await;
    assert_eq!(status, StatusCode::CREATED);
    let manifest = stretchcap_sessions::Manifest::read(&dir.path().join(&id)).unwrap();
    let why = manifest.final_status.unwrap()["stopped_because"].as_str().unwrap().to_string();
    assert!(why.contains("reserve"), "{why}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_start_that_fails_leaves_no_session_behind() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such-model");
    let service = service_with(dir.path(), |c| c.serve.model = Some(missing.clone())).await;
    let app = router(ApiState { service: service.clone(), token: None, mocap: false });
    let (status, body) = call(&app, "POST", "/sessions", &[], Vec::new()).await;
    assert_eq!(status, StatusCode::INTERNAL_SERVER_ERROR);
    let error = json(&body)["error"].as_str().unwrap().to_string();
    assert!(error.contains("[serve] model") && error.contains("no-such-model"), "{error}");
    assert!(service.live().is_none());
    let (_, body) = call(&app, "GET", "/sessions", &[], Vec::new()).await;
    assert_eq!(json(&body), serde_json::json!([]), "a failed start left a session behind");
}

fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.path().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

/// `GET /sessions` pages through 1,201 sessions (`limit`, `after`, `X-Next-After`): every
/// session once, in order; a finished session is read from its files once, so a segment
/// removed after the first listing does not change what is listed until it changes through
/// the API; bad queries are JSON 400s.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sessions_are_listed_a_page_at_a_time_from_the_catalog() {
    let dir = tempfile::tempdir().unwrap();
    let app = router(ApiState { service: service(dir.path()).await, token: None, mocap: false });
    let (_, body) = call(&app, "POST", "/sessions", &[], Vec::new()).await;
    let id = json(&body)["id"].as_str().unwrap().to_string();
    let (status, _) = call(&app, "POST", &format!("/sessions/{id}/stop"), &[], Vec::new()).await;
    assert_eq!(status, StatusCode::OK);
    for i in 0..1200 {
        copy_dir(&dir.path().join(&id), &dir.path().join(format!("copy-{i:04}")));
    }
    let page = |query: String| {
        let app = app.clone();
        async move {
            let req = Request::builder().method("GET").uri(format!("/sessions{query}")).body(Body::empty()).unwrap();
            let r = app.oneshot(req).await.unwrap();
            let status = r.status();
            let next = r.headers().get("x-next-after").map(|v| v.to_str().unwrap().to_string());
            let body = axum::body::to_bytes(r.into_body(), usize::MAX).await.unwrap();
            (status, json(&body), next)
        }
    };
    let mut seen = Vec::new();
    let mut sizes = Vec::new();
    let mut after: Option<String> = None;
    loop {
        let q = match &after {
            Some(a) => format!("?limit=500&after={a}"),
            None => "?limit=500".into(),
        };
        let (status, list, next) = page(q).await;
        assert_eq!(status, StatusCode::OK, "{list}");
        let ids: Vec<String> = list.as_array().unwrap().iter().map(|s| s["id"].as_str().unwrap().to_string()).collect();
        sizes.push(ids.len());
        assert_eq!(next.as_ref(), if seen.len() + ids.len() < 1201 { ids.last() } else { None });
        seen.extend(ids);
        match next {
            Some(n) => after = Some(n),
            None => break,
        }
    }
    assert_eq!(sizes, vec![500, 500, 201]);
    let unique: std::collections::BTreeSet<&String> = seen.iter().collect();
    assert_eq!(unique.len(), 1201, "every session once");
    // Without a limit: the default page of 1000.
    let (_, list, next) = page(String::new()).await;
    assert_eq!(list.as_array().unwrap().len(), 1000);
    assert!(next.is_some());

    // Listed from the catalog: a change behind the API's back is not re-read...
    let rows_of = |list: &serde_json::Value, id: &str| {
        list.as_array().unwrap().iter().find(|s| s["id"] == id).unwrap()["rows"]["pipeline_events"].clone()
    };
    let (_, before, _) = page("?limit=10".into()).await;
    let segments = dir.path().join(&id).join("streams/pipeline_events");
    for f in std::fs::read_dir(&segments).unwrap() {
        std::fs::remove_file(f.unwrap().path()).unwrap();
    }
    let (_, cached, _) = page("?limit=10".into()).await;
    assert_eq!(rows_of(&cached, &id), rows_of(&before, &id));
    // ...and a change through it is.
    let ct = [("content-type", "application/json")];
    let (status, _) =
        call(&app, "PATCH", &format!("/sessions/{id}/annotations"), &ct, br#"{"notes": "re-read"}"#.to_vec()).await;
    assert_eq!(status, StatusCode::OK);
    let (_, fresh, _) = page("?limit=10".into()).await;
    assert!(rows_of(&before, &id).as_u64().unwrap() > 0);
    assert_eq!(rows_of(&fresh, &id).as_u64().unwrap_or(0), 0, "re-read after the change");

    for (bad, code) in [
        ("?limit=0", StatusCode::BAD_REQUEST),
        ("?limit=abc", StatusCode::BAD_REQUEST),
        ("?limit=20000", StatusCode::BAD_REQUEST),
        ("?after=nope", StatusCode::NOT_FOUND),
    ] {
        let (status, body, _) = page(bad.into()).await;
        assert_eq!(status, code, "{bad}: {body}");
        assert!(body["error"].is_string(), "{bad}: {body}");
    }
}
