//! Serving an axum router over HTTP/1.1 with the limits a long-running service needs, which
//! `axum::serve` does not set: a client has [`Limits::header_timeout`] to send a request's
//! headers (a slow or idle connection is closed then, so a few hundred of them cannot pin
//! the server), a handler has [`Limits::request_timeout`], and at most
//! [`Limits::max_connections`] are served at once (more wait in the listen backlog, and
//! each wait is counted). WebSocket upgrades are served; an upgraded socket is the
//! handler's to time out.
//!
//! Written here rather than taken from a crate: hyper and hyper-util have every piece (the
//! header-read timer, upgrades, graceful shutdown), but no crate puts them together for
//! axum with a connection cap.

use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use axum::Router;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use tokio::net::TcpListener;
use tokio::sync::{Semaphore, watch};

/// The limits of one server.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Time to send a request's headers, from the connection's first byte or the end of
    /// its previous response (so it is the idle timeout too).
    pub header_timeout: Duration,
    /// Time for a handler to answer (`408` after it).
    pub request_timeout: Duration,
    /// Connections served at once.
    pub max_connections: usize,
    /// How long a shutdown waits for requests in flight.
    pub shutdown_grace: Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            header_timeout: Duration::from_secs(10),
            request_timeout: Duration::from_secs(30),
            max_connections: 512,
            shutdown_grace: Duration::from_secs(5),
        }
    }
}

/// What a server counts, for `/metrics`.
#[derive(Clone, Debug, Default)]
pub struct HttpStats {
    inner: Arc<Counters>,
}

#[derive(Debug, Default)]
struct Counters {
    accepted: AtomicU64,
    open: AtomicU64,
    saturated: AtomicU64,
}

impl HttpStats {
    /// Connections accepted in all.
    pub fn accepted(&self) -> u64 {
        self.inner.accepted.load(Ordering::Relaxed)
    }

    /// Connections open now.
    pub fn open(&self) -> u64 {
        self.inner.open.load(Ordering::Relaxed)
    }

    /// Times a connection had to wait because `max_connections` were open.
    pub fn saturated(&self) -> u64 {
        self.inner.saturated.load(Ordering::Relaxed)
    }
}

/// Serves `app` on `listener` under `limits` until `shutdown` completes, then stops
/// accepting, lets requests in flight finish (up to [`Limits::shutdown_grace`]) and returns.
pub async fn serve(
    listener: TcpListener,
    app: Router,
    limits: Limits,
    stats: HttpStats,
    shutdown: impl Future<Output = ()> + Send,
) {
    let app = app.layer(tower_http::timeout::TimeoutLayer::with_status_code(
        axum::http::StatusCode::REQUEST_TIMEOUT,
        limits.request_timeout,
    ));
    let permits = Arc::new(Semaphore::new(limits.max_connections.max(1)));
    let (stop_tx, stop_rx) = watch::channel(false);
    let mut http = hyper::server::conn::http1::Builder::new();
    http.timer(TokioTimer::new()).header_read_timeout(limits.header_timeout);
    tokio::pin!(shutdown);
    loop {
        let permit = match permits.clone().try_acquire_owned() {
            Ok(p) => p,
            Err(_) => {
                stats.inner.saturated.fetch_add(1, Ordering::Relaxed);
                tracing::warn!("HTTP: {} connections open, the next one waits", limits.max_connections);
                tokio::select! {
                    p = permits.clone().acquire_owned() => match p { Ok(p) => p, Err(_) => break },
                    () = &mut shutdown => break,
                }
            }
        };
        let (stream, _peer) = tokio::select! {
            r = listener.accept() => match r {
                Ok(s) => s,
                Err(e) => {
                    // Out of file descriptors, say: wait a moment rather than spin.
                    tracing::warn!("HTTP: accepting a connection: {e}");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            () = &mut shutdown => break,
        };
        let _ = stream.set_nodelay(true);
        stats.inner.accepted.fetch_add(1, Ordering::Relaxed);
        stats.inner.open.fetch_add(1, Ordering::Relaxed);
        let conn = http.serve_connection(TokioIo::new(stream), TowerToHyperService::new(app.clone())).with_upgrades();
        let (mut stop, stats) = (stop_rx.clone(), stats.clone());
        tokio::spawn(async move {
            tokio::pin!(conn);
            let stopping = tokio::select! {
                _ = conn.as_mut() => false,
                r = stop.wait_for(|s| *s) => r.is_ok(),
            };
            if stopping {
                conn.as_mut().graceful_shutdown();
                let _ = conn.as_mut().await;
            }
            stats.inner.open.fetch_sub(1, Ordering::Relaxed);
            drop(permit);
        });
    }
    drop(listener);
    let _ = stop_tx.send(true);
    // Every connection task holds a permit: all of them back means all are done.
    let all = u32::try_from(limits.max_connections.max(1)).unwrap_or(u32::MAX);
    let _ = tokio::time::timeout(limits.shutdown_grace, permits.acquire_many(all)).await;
}
