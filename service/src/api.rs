//! The control API: HTTP + JSON. Every error is a JSON `{"error": ...}` with a 4xx status
//! naming what was wrong (5xx only for a failure of the service itself). With a token
//! configured, every request needs `Authorization: Bearer TOKEN`, compared in constant time.

use std::sync::Arc;

use axum::Router;
use axum::body::Bytes;
use axum::extract::{Path, Request, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Json, Response};
use axum::routing::{get, patch, post};
use serde::de::DeserializeOwned;

use crate::annotations::Annotations;
use crate::report::{health, prometheus, snapshot};
use crate::service::{Refusal, Service, StartRequest};

/// The OpenAPI 3.1 document of this API.
pub const OPENAPI: &str = include_str!("openapi.json");

/// The largest request body accepted, bytes.
const MAX_BODY: usize = 64 * 1024;

/// What every handler sees.
#[derive(Clone)]
pub struct ApiState {
    /// The service.
    pub service: Arc<Service>,
    /// The bearer token, if one is required.
    pub token: Option<Arc<str>>,
    /// Whether a mocap is configured.
    pub mocap: bool,
}

/// A JSON error response.
pub struct ApiError(pub StatusCode, pub String);

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (self.0, Json(serde_json::json!({ "error": self.1 }))).into_response()
    }
}

impl From<Refusal> for ApiError {
    fn from(r: Refusal) -> ApiError {
        ApiError(StatusCode::from_u16(r.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR), r.message)
    }
}

/// Parses a JSON request body with `stretchcap_api::parse_body` (an empty one is
/// `T::default()`); the refusal names the field.
fn parse_body<T: DeserializeOwned + Default>(headers: &HeaderMap, bytes: &Bytes) -> Result<T, ApiError> {
    let content_type = headers.get(header::CONTENT_TYPE).map(|v| v.to_str().unwrap_or("(not text)"));
    stretchcap_api::parse_body(content_type, bytes).map_err(|e| {
        let status = match e {
            stretchcap_api::BodyError::NotJson => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            stretchcap_api::BodyError::Invalid { .. } => StatusCode::BAD_REQUEST,
        };
        ApiError(status, e.to_string())
    })
}

async fn require_token(State(state): State<ApiState>, req: Request, next: Next) -> Response {
    if let Some(token) = &state.token {
        let given = req
            .headers()
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "))
            .unwrap_or("");
        if !constant_time_eq::constant_time_eq(given.as_bytes(), token.as_bytes()) {
            state.service.meters().add("service.unauthorized", 1);
            let mut r =
                ApiError(StatusCode::UNAUTHORIZED, "a bearer token is required (Authorization: Bearer TOKEN)".into())
                    .into_response();
            r.headers_mut().insert(header::WWW_AUTHENTICATE, header::HeaderValue::from_static("Bearer"));
            return r;
        }
    }
    next.run(req).await
}

/// `200` when `ok`, `503` when degraded (the same document): a load balancer, a systemd
/// watchdog or `curl -f` reads the state from the status code alone.
async fn get_health(State(s): State<ApiState>) -> (StatusCode, Json<serde_json::Value>) {
    let h = health(&snapshot(&s.service), s.mocap);
    let code = if h["status"] == "ok" { StatusCode::OK } else { StatusCode::SERVICE_UNAVAILABLE };
    (code, Json(h))
}

async fn get_metrics(State(s): State<ApiState>) -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], prometheus(&snapshot(&s.service), s.mocap))
}

async fn get_openapi() -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "application/json")], OPENAPI)
}

async fn list(State(s): State<ApiState>) -> Result<impl IntoResponse, ApiError> {
    Ok(Json(s.service.list_sessions()?))
}

async fn start(State(s): State<ApiState>, headers: HeaderMap, bytes: Bytes) -> Result<impl IntoResponse, ApiError> {
    let req: StartRequest = parse_body(&headers, &bytes)?;
    Ok((StatusCode::CREATED, Json(s.service.start_session(req).await?)))
}

/// `current` stands for the session being recorded.
async fn resolve(s: &ApiState, id: String) -> Result<String, ApiError> {
    if id == "current" {
        return s
            .service
            .recording()
            .await
            .ok_or_else(|| ApiError(StatusCode::CONFLICT, "no session is being recorded".into()));
    }
    Ok(id)
}

async fn one(State(s): State<ApiState>, Path(id): Path<String>) -> Result<impl IntoResponse, ApiError> {
    let id = resolve(&s, id).await?;
    Ok(Json(s.service.session_info(&id)?))
}

async fn stop(State(s): State<ApiState>, Path(id): Path<String>) -> Result<impl IntoResponse, ApiError> {
    let id = resolve(&s, id).await?;
    Ok(Json(s.service.stop_session(Some(&id), "stopped through the API").await?))
}

async fn annotate(
    State(s): State<ApiState>,
    Path(id): Path<String>,
    headers: HeaderMap,
    bytes: Bytes,
) -> Result<impl IntoResponse, ApiError> {
    // The body is required (the document says so): a PATCH without one is a client's
    // mistake, not a request to change nothing. `{}` is a valid, empty change.
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(ApiError(
            StatusCode::BAD_REQUEST,
            "a JSON body is required: {\"subject\", \"placement_photo\" or \"notes\": ...}".into(),
        ));
    }
    let update: Annotations = parse_body(&headers, &bytes)?;
    let id = resolve(&s, id).await?;
    Ok(Json(s.service.annotate(&id, update)?))
}

/// Every client error as JSON, also those the framework answers itself (405, 413).
async fn json_errors(req: Request, next: Next) -> Response {
    let r = next.run(req).await;
    let json = r
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/json"));
    if r.status().is_client_error() && !json {
        let status = r.status();
        let reason = status.canonical_reason().unwrap_or("client error").to_string();
        let (parts, body) = r.into_parts();
        let text = axum::body::to_bytes(body, MAX_BODY).await.unwrap_or_default();
        let text = String::from_utf8_lossy(&text);
        let msg = if text.trim().is_empty() { reason } else { format!("{reason}: {}", text.trim()) };
        let mut out = ApiError(status, msg).into_response();
        if let Some(allow) = parts.headers.get(header::ALLOW) {
            out.headers_mut().insert(header::ALLOW, allow.clone());
        }
        return out;
    }
    r
}

async fn not_found(req: Request) -> ApiError {
    let endpoints: Vec<String> = ROUTES.iter().map(|(m, p)| format!("{} {p}", m.to_uppercase())).collect();
    ApiError(
        StatusCode::NOT_FOUND,
        format!(
            "no such endpoint: {} {}; the endpoints are {} (see /openapi.json)",
            req.method(),
            req.uri().path(),
            endpoints.join(", ")
        ),
    )
}

/// The API's routes, as the OpenAPI document lists them (method, path).
pub const ROUTES: &[(&str, &str)] = &[
    ("get", "/health"),
    ("get", "/metrics"),
    ("get", "/openapi.json"),
    ("get", "/sessions"),
    ("post", "/sessions"),
    ("get", "/sessions/{id}"),
    ("post", "/sessions/{id}/stop"),
    ("patch", "/sessions/{id}/annotations"),
];

/// The API.
pub fn router(state: ApiState) -> Router {
    Router::new()
        .route("/health", get(get_health))
        .route("/metrics", get(get_metrics))
        .route("/openapi.json", get(get_openapi))
        .route("/sessions", get(list).post(start))
        .route("/sessions/{id}", get(one))
        .route("/sessions/{id}/stop", post(stop))
        .route("/sessions/{id}/annotations", patch(annotate))
        .fallback(not_found)
        .layer(axum::extract::DefaultBodyLimit::max(MAX_BODY))
        .layer(middleware::from_fn_with_state(state.clone(), require_token))
        .layer(middleware::from_fn(json_errors))
        .with_state(state)
}

#[cfg(test)]
#[path = "api_tests.rs"]
mod tests;
