//! The control API: HTTP + JSON. Every error is a JSON `{"error": ...}` with a 4xx status
//! naming what was wrong (5xx only for a failure of the service itself). With a token
//! configured, every request needs `Authorization: Bearer TOKEN`, compared in constant time.
//! The OpenAPI document is generated from the handlers' `#[utoipa::path]`s and the types
//! they take and return, and the router is made from the same list, so neither can name a
//! route the other lacks.

use std::sync::{Arc, OnceLock};

use axum::Router;
use axum::body::Bytes;
use axum::extract::{Path, Request, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Json, Response};
use serde::de::DeserializeOwned;
use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use crate::annotations::Annotations;
use crate::health::{Health, health};
use crate::report::{prometheus, snapshot};
use crate::service::{Refusal, Service, SessionInfo, StartRequest};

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

/// The body of every error.
#[derive(serde::Serialize, utoipa::ToSchema)]
#[schema(as = Error)]
pub struct ErrorBody {
    /// What was wrong, for a person.
    pub error: String,
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (self.0, Json(ErrorBody { error: self.1 })).into_response()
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

/// Each stage's state, each source's last data, sync offsets, disk: `200` when `ok`, `503`
/// when degraded (the same document), so a load balancer, a systemd watchdog or `curl -f`
/// reads the state from the status code alone.
#[utoipa::path(get, path = "/health", responses(
    (status = 200, description = "Health, status ok.", body = Health),
    (status = 503, description = "Health, status degraded (the same document).", body = Health),
    (status = 401, description = "No or a wrong bearer token.", body = ErrorBody),
))]
async fn get_health(State(s): State<ApiState>) -> (StatusCode, Json<Health>) {
    let h = health(&snapshot(&s.service), s.mocap);
    let code = if h.status == crate::health::Status::Ok { StatusCode::OK } else { StatusCode::SERVICE_UNAVAILABLE };
    (code, Json(h))
}

/// Prometheus text: rates, drops, gaps, restarts, queue depths, disk free, recording bytes.
#[utoipa::path(get, path = "/metrics", responses(
    (status = 200, description = "Prometheus exposition format 0.0.4.", body = String, content_type = "text/plain"),
    (status = 401, description = "No or a wrong bearer token.", body = ErrorBody),
))]
async fn get_metrics(State(s): State<ApiState>) -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], prometheus(&snapshot(&s.service), s.mocap))
}

/// This document.
#[utoipa::path(get, path = "/openapi.json", responses(
    (status = 200, description = "OpenAPI 3.1.", body = Object),
    (status = 401, description = "No or a wrong bearer token.", body = ErrorBody),
))]
async fn get_openapi() -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "application/json")], openapi_json())
}

/// The sessions in the output folder, oldest first, a page at a time.
#[utoipa::path(get, path = "/sessions", params(Page), responses(
    (status = 200, description = "Sessions; `X-Next-After` names the last one when more follow (ask again with `after=` it).",
        body = Vec<SessionInfo>, headers(("X-Next-After" = String, description = "The id to pass as `after` for the next page."))),
    (status = 400, description = "A `limit` that is not a number from 1 to 10000.", body = ErrorBody),
    (status = 404, description = "`after` names no session.", body = ErrorBody),
    (status = 401, description = "No or a wrong bearer token.", body = ErrorBody),
))]
async fn list(
    State(s): State<ApiState>,
    page: Result<axum::extract::Query<Page>, axum::extract::rejection::QueryRejection>,
) -> Result<Response, ApiError> {
    let axum::extract::Query(page) = page.map_err(|e| ApiError(StatusCode::BAD_REQUEST, e.body_text()))?;
    let limit = page.limit.unwrap_or(DEFAULT_PAGE);
    if limit == 0 || limit > crate::service::MAX_PAGE {
        let msg = format!("limit={limit}: must be 1 to {}", crate::service::MAX_PAGE);
        return Err(ApiError(StatusCode::BAD_REQUEST, msg));
    }
    let (sessions, next) = s.service.list_page(page.after.as_deref(), limit)?;
    let mut response = Json(sessions).into_response();
    if let Some(next) = next.and_then(|n| header::HeaderValue::from_str(&n).ok()) {
        response.headers_mut().insert("x-next-after", next);
    }
    Ok(response)
}

/// Sessions a `GET /sessions` page lists when no `limit` is given.
const DEFAULT_PAGE: usize = 1000;

/// The query of `GET /sessions`.
#[derive(serde::Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
struct Page {
    /// At most this many sessions (1 to 10000; default 1000).
    #[param(minimum = 1, maximum = 10000)]
    limit: Option<usize>,
    /// Only the sessions listed after this one (the previous page's `X-Next-After`).
    after: Option<String>,
}

/// Start recording a session (the body may be empty).
#[utoipa::path(post, path = "/sessions", request_body = StartRequest, responses(
    (status = 201, description = "Recording.", body = SessionInfo),
    (status = 400, description = "A body that does not fit, or a bad name.", body = ErrorBody),
    (status = 401, description = "No or a wrong bearer token.", body = ErrorBody),
    (status = 409, description = "A session is being recorded already.", body = ErrorBody),
    (status = 413, description = "A body over 64 KiB.", body = ErrorBody),
    (status = 415, description = "A body that is not application/json.", body = ErrorBody),
    (status = 507, description = "The disk is below its reserve, or its writes fail.", body = ErrorBody),
))]
async fn start(
    State(s): State<ApiState>,
    headers: HeaderMap,
    bytes: Bytes,
) -> Result<(StatusCode, Json<SessionInfo>), ApiError> {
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

/// One session.
#[utoipa::path(get, path = "/sessions/{id}", params(SessionId), responses(
    (status = 200, description = "The session.", body = SessionInfo),
    (status = 401, description = "No or a wrong bearer token.", body = ErrorBody),
    (status = 404, description = "No such session.", body = ErrorBody),
    (status = 409, description = "`current`, and no session is being recorded.", body = ErrorBody),
))]
async fn one(State(s): State<ApiState>, Path(id): Path<String>) -> Result<Json<SessionInfo>, ApiError> {
    let id = resolve(&s, id).await?;
    Ok(Json(s.service.session_info(&id)?))
}

/// Stop recording: drain every stage and close the session (it opens without recovery).
#[utoipa::path(post, path = "/sessions/{id}/stop", params(SessionId), responses(
    (status = 200, description = "Closed.", body = SessionInfo),
    (status = 401, description = "No or a wrong bearer token.", body = ErrorBody),
    (status = 404, description = "No such session.", body = ErrorBody),
    (status = 409, description = "Not being recorded.", body = ErrorBody),
))]
async fn stop(State(s): State<ApiState>, Path(id): Path<String>) -> Result<Json<SessionInfo>, ApiError> {
    let id = resolve(&s, id).await?;
    Ok(Json(s.service.stop_session(Some(&id), "stopped through the API").await?))
}

/// A re-zero's result: the gains every cell's reading is multiplied by from now on.
#[derive(serde::Serialize, utoipa::ToSchema)]
struct Rezeroed {
    /// The session.
    session: String,
    /// The round after which the gains apply.
    round_seq: u64,
    /// Rounds the rest reading is the median of.
    rounds: u32,
    /// The window's length, s.
    window_s: f64,
    /// The smallest gain.
    gain_min: f64,
    /// The largest gain.
    gain_max: f64,
    /// Every cell's gain, in the layout's cell order.
    gains: Vec<f64>,
}

/// Re-zero the live reconstruction ("hold still"): the next `[serve] rezero_s` seconds of
/// rounds become each cell's rest reading, matched to the rest the model expects. Answers
/// when they are in; recorded in the session as a `request` event and a
/// `baseline_corrections` row.
#[utoipa::path(post, path = "/sessions/{id}/rezero", params(SessionId), responses(
    (status = 200, description = "Re-zeroed.", body = Rezeroed),
    (status = 401, description = "No or a wrong bearer token.", body = ErrorBody),
    (status = 404, description = "No such session.", body = ErrorBody),
    (status = 409, description = "Not being recorded, no live reconstructor, or the sensor moved during the re-zero.", body = ErrorBody),
    (status = 504, description = "No rounds came.", body = ErrorBody),
))]
async fn rezero(State(s): State<ApiState>, Path(id): Path<String>) -> Result<Json<Rezeroed>, ApiError> {
    let id = resolve(&s, id).await?;
    let row = s.service.rezero(&id).await?;
    Ok(Json(Rezeroed {
        session: id,
        round_seq: row.round_seq,
        rounds: row.rounds,
        window_s: row.window_end_ns.saturating_sub(row.window_start_ns) as f64 * 1e-9,
        gain_min: row.gain_min,
        gain_max: row.gain_max,
        gains: row.gains,
    }))
}

/// Change a session's annotations: every field given replaces the old one (null or absent:
/// left as it is).
#[utoipa::path(patch, path = "/sessions/{id}/annotations", params(SessionId), request_body = Annotations, responses(
    (status = 200, description = "Annotated.", body = SessionInfo),
    (status = 400, description = "No body, or one that does not fit.", body = ErrorBody),
    (status = 401, description = "No or a wrong bearer token.", body = ErrorBody),
    (status = 404, description = "No such session.", body = ErrorBody),
    (status = 409, description = "`current`, and no session is being recorded.", body = ErrorBody),
    (status = 413, description = "A body over 64 KiB.", body = ErrorBody),
    (status = 415, description = "A body that is not application/json.", body = ErrorBody),
))]
async fn annotate(
    State(s): State<ApiState>,
    Path(id): Path<String>,
    headers: HeaderMap,
    bytes: Bytes,
) -> Result<Json<SessionInfo>, ApiError> {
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

/// The `{id}` of a session's path.
#[derive(serde::Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Path)]
#[allow(dead_code)] // Read by the document only: the handlers take `Path<String>`.
struct SessionId {
    /// A session id, or `current` for the one being recorded.
    id: String,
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
    let endpoints: Vec<String> = routes().iter().map(|(m, p)| format!("{} {p}", m.to_uppercase())).collect();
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

/// The document's frame: what no handler says.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "stretchcap capture service",
        version = "1",
        description = "Control API of `stretchcap serve`: start, stop, annotate and list capture sessions; health and Prometheus metrics. Bound to 127.0.0.1 by default; with a token configured, every request needs `Authorization: Bearer TOKEN`. Errors are JSON {\"error\": message}."
    ),
    security(("bearer" = [])),
    modifiers(&BearerScheme)
)]
struct Frame;

/// Adds the `bearer` security scheme the frame's `security` names.
struct BearerScheme;

impl utoipa::Modify for BearerScheme {
    fn modify(&self, doc: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::security::{Http, HttpAuthScheme, SecurityScheme};
        let components = doc.components.get_or_insert_with(Default::default);
        components.add_security_scheme("bearer", SecurityScheme::Http(Http::new(HttpAuthScheme::Bearer)));
    }
}

/// The routes with their documentation: the one list both the router and the document
/// are made from.
fn documented() -> OpenApiRouter<ApiState> {
    OpenApiRouter::with_openapi(Frame::openapi())
        .routes(routes!(get_health))
        .routes(routes!(get_metrics))
        .routes(routes!(get_openapi))
        .routes(routes!(list, start))
        .routes(routes!(one))
        .routes(routes!(stop))
        .routes(routes!(rezero))
        .routes(routes!(annotate))
}

/// The OpenAPI 3.1 document of this API.
pub fn openapi() -> utoipa::openapi::OpenApi {
    let mut doc = documented().split_for_parts().1;
    start_body_is_optional(&mut doc);
    doc
}

/// `POST /sessions` may come without a body; one that comes is a `StartRequest` object.
/// (`utoipa` says "optional" only as `Option<T>`, which would make `null` a valid body.)
fn start_body_is_optional(doc: &mut utoipa::openapi::OpenApi) {
    let op = doc.paths.paths.get_mut("/sessions").and_then(|item| item.post.as_mut());
    if let Some(utoipa::openapi::RefOr::T(body)) = op.and_then(|op| op.request_body.as_mut()) {
        body.required = Some(utoipa::openapi::Required::False);
    }
}

/// [`openapi`] as JSON, made once.
pub fn openapi_json() -> &'static str {
    static JSON: OnceLock<String> = OnceLock::new();
    JSON.get_or_init(|| openapi().to_pretty_json().unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}")))
}

/// The API's routes as the document lists them (lowercase method, path), sorted; read once
/// from [`openapi_json`] (the 404 answer lists them).
pub fn routes() -> &'static [(String, String)] {
    static ROUTES: OnceLock<Vec<(String, String)>> = OnceLock::new();
    ROUTES.get_or_init(|| {
        let doc: serde_json::Value = serde_json::from_str(openapi_json()).unwrap_or_default();
        let mut out = Vec::new();
        for (path, item) in doc["paths"].as_object().into_iter().flatten() {
            for method in item.as_object().into_iter().flat_map(|m| m.keys()) {
                out.push((method.clone(), path.clone()));
            }
        }
        out.sort();
        out
    })
}

/// The API.
pub fn router(state: ApiState) -> Router {
    let (routes, _) = documented().split_for_parts();
    routes
        .fallback(not_found)
        .layer(axum::extract::DefaultBodyLimit::max(MAX_BODY))
        .layer(middleware::from_fn_with_state(state.clone(), require_token))
        .layer(middleware::from_fn(json_errors))
        .with_state(state)
}

#[cfg(test)]
#[path = "api_tests.rs"]
mod tests;
