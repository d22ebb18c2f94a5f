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
use axum::response::{IntoResponse, Json};
use axum::routing::get;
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

#[derive(Clone)]
struct Shared {
    scene: Arc<Scene>,
    frames: broadcast::Sender<Arc<Vec<u8>>>,
    report: Arc<Mutex<serde_json::Value>>,
    meters: Meters,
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
    /// page lag is counted in `meters` as `viewer.dropped`.
    pub async fn start(
        addr: SocketAddr,
        assets: &Path,
        scene: Scene,
        frames: broadcast::Sender<Arc<Vec<u8>>>,
        meters: Meters,
    ) -> Result<ViewerServer, ViewerError> {
        let three = assets.join("node_modules/three");
        if !three.join("build/three.module.js").is_file() {
            return Err(ViewerError::MissingAssets(assets.display().to_string()));
        }
        let (page, script) = (assets.join("index.html"), assets.join("app.js"));
        if let Some(missing) = [&page, &script].into_iter().find(|p| !p.is_file()) {
            return Err(ViewerError::MissingPage(missing.display().to_string()));
        }
        let report = Arc::new(Mutex::new(serde_json::json!({})));
        let shared = Shared { scene: Arc::new(scene), frames, report: report.clone(), meters };
        let app = Router::new()
            .route_service("/", ServeFile::new(page))
            .route_service("/app.js", ServeFile::new(script))
            .route("/api/scene", get(|State(s): State<Shared>| async move { Json(s.scene.as_ref().clone()) }))
            .route("/api/report", get(get_report).post(post_report))
            .route("/ws", get(socket))
            .nest_service("/vendor/three", ServeDir::new(three))
            .with_state(shared);
        let listener =
            tokio::net::TcpListener::bind(addr).await.map_err(|source| ViewerError::Bind { addr, source })?;
        let addr = listener.local_addr().map_err(|source| ViewerError::Bind { addr, source })?;
        let task = tokio::spawn(async move {
            if let Err(e) = axum::serve(listener, app).await {
                tracing::error!(error = %e, "viewer server stopped");
            }
        });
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
