//! The viewer's HTTP server (axum): the page and its script (built in), three.js from
//! `viewer/node_modules` (installed from the npm registry), the scene as JSON, frames on a
//! WebSocket, and `/api/report`, where the page says what it has drawn (for tests and for
//! anyone checking a headless run).

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use axum::Router;
use axum::extract::State;
use axum::extract::ws::{Message as WsMessage, WebSocket, WebSocketUpgrade};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Json};
use axum::routing::{get, post};
use stretchcap_stages::reconstructor::{RezeroFailed, RezeroHandle};
use tokio::sync::broadcast;
use tower_http::services::{ServeDir, ServeFile};

use crate::Scene;
use stretchcap_actors::Meters;

/// Why the viewer cannot start.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// three.js is not installed where the viewer serves it from.
    #[error(
        "viewer: {0}/node_modules/three is missing; install the viewer's JavaScript from the npm registry with `npm ci --prefix {0}` (scripts/install.sh does)"
    )]
    MissingAssets(String),
    /// The page or its script is not where the viewer serves it from.
    #[error("viewer: {0} is missing (the page and script live in the viewer crate's web/ folder)")]
    MissingPage(String),
    /// Off loopback without a token: anyone on the network could watch.
    #[error(
        "viewer: listening on {0}, beyond this machine, needs a token (serve's [serve] token); bind 127.0.0.1 and tunnel (ssh -L) instead"
    )]
    Unprotected(SocketAddr),
    /// The address cannot be bound.
    #[error("viewer: cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
}

/// Where the page, its script and the npm packages are by default: this crate's `web/`
/// folder in the source tree the binary was built from, unless `STRETCHCAP_VIEWER_DIR` says
/// otherwise.
pub fn default_assets_dir() -> PathBuf {
    std::env::var_os("STRETCHCAP_VIEWER_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("web"))
}

/// The cookie a page gets once it came with `?token=`, so its script, scene and
/// WebSocket requests carry the token too.
const TOKEN_COOKIE: &str = "stretchcap_token";

#[derive(Clone)]
struct Shared {
    scene: Arc<Scene>,
    frames: broadcast::Sender<Arc<Vec<u8>>>,
    report: Arc<Mutex<serde_json::Value>>,
    meters: Meters,
    token: Option<Arc<str>>,
    rezero: Option<RezeroHandle>,
}

/// The running viewer server.
pub struct ViewerServer {
    addr: SocketAddr,
    report: Arc<Mutex<serde_json::Value>>,
    task: tokio::task::JoinHandle<()>,
}

impl ViewerServer {
    /// Serves `scene` and the frames sent on `frames` at `addr`: the page and its script
    /// from `assets` (`index.html`, `app.js`), three.js from `assets/node_modules/three`;
    /// page lag is counted in `meters` as `viewer.dropped`. With `token`, every request
    /// needs it (`Authorization: Bearer`, or `?token=` once, which sets a cookie); off
    /// loopback a token is required. `rezero` reaches a live reconstructor (`None` in a
    /// replay, whose rounds are the recording's).
    pub async fn start(
        addr: SocketAddr,
        assets: &Path,
        scene: Scene,
        frames: broadcast::Sender<Arc<Vec<u8>>>,
        meters: Meters,
        token: Option<Arc<str>>,
        rezero: Option<RezeroHandle>,
    ) -> Result<ViewerServer, ViewerError> {
        if !addr.ip().is_loopback() && token.is_none() {
            return Err(ViewerError::Unprotected(addr));
        }
        let three = assets.join("node_modules/three");
        if !three.join("build/three.module.js").is_file() {
            return Err(ViewerError::MissingAssets(assets.display().to_string()));
        }
        let (page, script) = (assets.join("index.html"), assets.join("app.js"));
        if let Some(missing) = [&page, &script].into_iter().find(|p| !p.is_file()) {
            return Err(ViewerError::MissingPage(missing.display().to_string()));
        }
        let report = Arc::new(Mutex::new(serde_json::json!({})));
        let shared = Shared { scene: Arc::new(scene), frames, report: report.clone(), meters, token, rezero };
        let app = Router::new()
            .route_service("/", ServeFile::new(page))
            .route_service("/app.js", ServeFile::new(script))
            .route("/api/scene", get(|State(s): State<Shared>| async move { Json(s.scene.as_ref().clone()) }))
            .route("/api/report", get(get_report).post(post_report))
            .route("/api/rezero", post(post_rezero))
            .route("/ws", get(socket))
            .nest_service("/vendor/three", ServeDir::new(three))
            .layer(axum::middleware::from_fn_with_state(shared.clone(), require_token))
            .with_state(shared);
        let listener =
            tokio::net::TcpListener::bind(addr).await.map_err(|source| ViewerError::Bind { addr, source })?;
        let addr = listener.local_addr().map_err(|source| ViewerError::Bind { addr, source })?;
        let limits = stretchcap_http::Limits::default();
        let stats = stretchcap_http::HttpStats::default();
        let task = tokio::spawn(stretchcap_http::serve(listener, app, limits, stats, std::future::pending()));
        Ok(ViewerServer { addr, report, task })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The page's last report (`{}` before any).
    pub fn report(&self) -> serde_json::Value {
        self.report.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// Stops serving.
    pub fn stop(self) {
        self.task.abort();
    }
}

/// The page's re-zero: answers when the window is in, with the gains or why not.
async fn post_rezero(State(s): State<Shared>) -> (StatusCode, Json<serde_json::Value>) {
    let Some(handle) = &s.rezero else {
        let why = "re-zero works on a live session, not a replay";
        return (StatusCode::CONFLICT, Json(serde_json::json!({ "error": why })));
    };
    match handle.rezero("viewer").await {
        Ok(row) => (
            StatusCode::OK,
            Json(serde_json::json!({
                "round_seq": row.round_seq, "rounds": row.rounds, "gain_min": row.gain_min, "gain_max": row.gain_max,
            })),
        ),
        Err(e @ RezeroFailed::TimedOut { .. }) => {
            (StatusCode::GATEWAY_TIMEOUT, Json(serde_json::json!({ "error": e.to_string() })))
        }
        Err(e) => (StatusCode::CONFLICT, Json(serde_json::json!({ "error": e.to_string() }))),
    }
}

/// The token a request carries: a bearer header, the cookie, or `?token=` (then `true`).
fn given_token(req: &axum::extract::Request) -> Option<(String, bool)> {
    let h = req.headers();
    let bearer = h.get(axum::http::header::AUTHORIZATION).and_then(|v| v.to_str().ok());
    if let Some(t) = bearer.and_then(|v| v.strip_prefix("Bearer ")) {
        return Some((t.to_string(), false));
    }
    let cookies = h.get_all(axum::http::header::COOKIE).iter().filter_map(|v| v.to_str().ok());
    for c in cookies.flat_map(|v| v.split(';')) {
        if let Some(t) = c.trim().strip_prefix(TOKEN_COOKIE).and_then(|r| r.strip_prefix('=')) {
            return Some((t.to_string(), false));
        }
    }
    let query = req.uri().query().unwrap_or("");
    query.split('&').find_map(|kv| kv.strip_prefix("token=")).map(|t| (t.to_string(), true))
}

async fn require_token(
    State(s): State<Shared>,
    req: axum::extract::Request,
    next: axum::middleware::Next,
) -> axum::response::Response {
    let Some(token) = &s.token else { return next.run(req).await };
    let given = given_token(&req);
    let ok = given.as_ref().is_some_and(|(t, _)| constant_time_eq::constant_time_eq(t.as_bytes(), token.as_bytes()));
    if !ok {
        s.meters.add("viewer.unauthorized", 1);
        return (
            axum::http::StatusCode::UNAUTHORIZED,
            "the viewer needs the service's token: open it as /?token=TOKEN",
        )
            .into_response();
    }
    let mut response = next.run(req).await;
    if given.is_some_and(|(_, from_query)| from_query) {
        let cookie = format!("{TOKEN_COOKIE}={token}; HttpOnly; SameSite=Strict; Path=/");
        if let Ok(v) = axum::http::HeaderValue::from_str(&cookie) {
            response.headers_mut().insert(axum::http::header::SET_COOKIE, v);
        }
    }
    response
}

async fn get_report(State(s): State<Shared>) -> Json<serde_json::Value> {
    Json(s.report.lock().unwrap_or_else(|p| p.into_inner()).clone())
}

async fn post_report(State(s): State<Shared>, Json(v): Json<serde_json::Value>) -> impl IntoResponse {
    *s.report.lock().unwrap_or_else(|p| p.into_inner()) = v;
    axum::http::StatusCode::NO_CONTENT
}

async fn socket(State(s): State<Shared>, ws: WebSocketUpgrade) -> impl IntoResponse {
    ws.on_upgrade(move |socket| stream_frames(socket, s))
}

/// Sends every frame to one page until it goes away; frames it was too slow for are
/// skipped and counted.
async fn stream_frames(mut socket: WebSocket, s: Shared) {
    let mut rx = s.frames.subscribe();
    loop {
        match rx.recv().await {
            Ok(frame) => {
                if socket.send(WsMessage::Binary(frame.as_ref().clone().into())).await.is_err() {
                    return;
                }
            }
            Err(broadcast::error::RecvError::Lagged(n)) => s.meters.add("viewer.dropped", n),
            Err(broadcast::error::RecvError::Closed) => return,
        }
    }
}
