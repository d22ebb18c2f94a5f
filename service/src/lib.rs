//! The long-running lab capture service behind `stretchcap serve`. The board's serial port
//! and the NatNet client stay connected for the service's life; sessions are started,
//! stopped, annotated and listed through the control API ([`api`]), whose client is
//! `stretchcap ctl`. A disk watch closes the open session before the disk fills; `SIGTERM`
//! closes it so that it opens without recovery.
//!
//! * [`service`]: the sessions, each a capture graph attached to the warm sources;
//! * [`api`]: the axum control API and its OpenAPI document, generated from the handlers'
//!   types; [`health`]: `/health`; [`report`]: the snapshot both read, and `/metrics`;
//! * [`disk`]: the disk reserve; [`emulators`]: `[emulators]`; [`annotations`].

pub mod annotations;
pub mod api;
pub mod disk;
pub mod emulators;
pub mod health;
pub mod publish;
pub mod recover;
pub mod report;
pub mod service;

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use stretchcap_actors::Edge;
use stretchcap_actors::SystemClock;
use stretchcap_schemas::SharedClock;
use stretchcap_stages::lab::{LabError, lab_layout, live_sources};
use stretchcap_stages::mocap::{Datagram, ServerAnnounced};
use stretchcap_stages::natnet_source::{BoundNatNetSource, NatNetSourceConfig};
use stretchcap_stages::serial_source::{SerialSourceConfig, probe_serial_port, run_serial_source};
use tokio::sync::watch;

use crate::api::{ApiState, router};
use crate::disk::{DiskVerdict, FreeSpace, judge, system_free_space, tree_bytes};
use crate::service::{Service, ServiceSetup};

/// Why the service could not start or stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// The lab config could not be read.
    #[error(transparent)]
    Settings(#[from] stretchcap_settings::ConfigError),
    /// The lab config names no capture the service can run.
    #[error(transparent)]
    Lab(#[from] LabError),
    /// A value of the lab config is unusable.
    #[error("{0}")]
    Config(String),
    /// A file or socket operation failed.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// Why it failed.
        source: std::io::Error,
    },
    /// A JSON file could not be read or written.
    #[error("{what}: {source}")]
    Json {
        /// What was being done.
        what: String,
        /// Why it failed.
        source: serde_json::Error,
    },
}

/// The bearer token: `[serve] token`, else the variable `[serve] token_env` names.
fn token(config: &stretchcap_settings::SessionConfig) -> Option<String> {
    config.serve.token.clone().or_else(|| std::env::var(&config.serve.token_env).ok()).filter(|t| !t.trim().is_empty())
}

/// Runs the capture service of the lab config `config_file` until `SIGTERM` or Ctrl-C,
/// listening at `listen` (default: `[serve] listen`). The address it bound is printed on the
/// first line of standard output, for scripts that asked for port 0.
pub fn serve(config_file: &Path, listen: Option<SocketAddr>) -> Result<(), ServiceError> {
    let mut config = stretchcap_settings::load(config_file)?;
    let out = config.session.output_dir.clone();
    std::fs::create_dir_all(&out)
        .map_err(|source| ServiceError::Io { what: format!("creating {}", out.display()), source })?;
    config.session.output_dir = std::fs::canonicalize(&out)
        .map_err(|source| ServiceError::Io { what: format!("resolving {}", out.display()), source })?;
    for r in recover::recover_interrupted(&config.session.output_dir) {
        match r.outcome {
            Ok(rows) => eprintln!(
                "stretchcap serve: recovered session {} (left open by a service that was killed; {rows} rows from write-ahead logs)",
                r.id
            ),
            Err(e) => eprintln!("stretchcap serve: session {} was left open and cannot be recovered: {e}", r.id),
        }
    }
    let config = Arc::new(config);
    let layout = lab_layout(&config, config_file)?;
    let sources = live_sources(&config, config_file)?;
    let listen =
        match listen {
            Some(a) => a,
            None => config.serve.listen.parse().map_err(|_| {
                ServiceError::Config(format!("serve.listen {:?} is not an address", config.serve.listen))
            })?,
        };
    let token: Option<Arc<str>> = token(&config).map(Arc::from);
    if !listen.ip().is_loopback() && token.is_none() {
        return Err(ServiceError::Config(format!(
            "{}: listening on {listen}, beyond this machine, needs a bearer token: set [serve] token or the environment variable {}",
            config_file.display(),
            config.serve.token_env
        )));
    }
    let emulators = match &config.emulators {
        Some(e) => Some(emulators::plan(&config, e)?),
        None => None,
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|source| ServiceError::Io { what: "starting the runtime".into(), source })?;
    rt.block_on(async move {
        let clock = SystemClock::shared();
        let mocap = sources.natnet.is_some();
        let service = Arc::new(
            Service::start(ServiceSetup {
                config: config.clone(),
                layout,
                mocap,
                clock: clock.clone(),
                token: token.clone(),
            })
            .await,
        );
        // Sessions closed before this start (by a stop, or by the recovery above) that the
        // archive may not hold yet.
        service.publish_closed();
        let (stop_tx, stop_rx) = watch::channel(false);
        let mut tasks = Vec::new();
        if let Some(plan) = emulators {
            tasks.push(tokio::spawn(emulators::keep_emulators(plan, service.meters().clone(), stop_rx.clone())));
        }
        let edges = service.source_edges();
        tasks.push(tokio::spawn({
            let (serial, stop) = (sources.serial.clone(), stop_rx.clone());
            let (bytes, port, clock) = (edges.serial.clone(), edges.port.clone(), clock.clone());
            let service = service.clone();
            async move {
                if until_the_port_opens(&service, &serial, stop.clone()).await {
                    run_serial_source(serial, bytes, port, clock, stop).await;
                }
                Ok(())
            }
        }));
        if let Some(natnet) = sources.natnet.clone() {
            let (d, s, clock, stop) = (edges.datagrams.clone(), edges.server.clone(), clock.clone(), stop_rx.clone());
            let service = service.clone();
            tasks.push(tokio::spawn(async move {
                keep_natnet_source(&service, natnet, (d, s), clock, stop).await;
                Ok(())
            }));
        }
        let listener = tokio::net::TcpListener::bind(listen)
            .await
            .map_err(|source| ServiceError::Io { what: format!("listening on {listen}"), source })?;
        let bound = listener
            .local_addr()
            .map_err(|source| ServiceError::Io { what: format!("listening on {listen}"), source })?;
        println!("http://{bound}");
        eprintln!(
            "stretchcap serve: control API on http://{bound}{}; sessions into {}",
            if token.is_some() { " (bearer token required)" } else { "" },
            config.session.output_dir.display()
        );
        let stats = service.http_stats().clone();
        let state = ApiState { service: service.clone(), token, mocap };
        let mut api_stop = stop_rx.clone();
        let api = tokio::spawn(stretchcap_http::serve(
            listener,
            router(state),
            http_limits(&config.serve),
            stats,
            async move {
                let _ = api_stop.changed().await;
            },
        ));
        let watch = tokio::spawn(watch_loop(service.clone(), system_free_space(), stop_rx.clone()));
        let why = wait_for_signal().await;
        eprintln!("stretchcap serve: {why}; closing the open session");
        let _ = stop_tx.send(true);
        let _ = watch.await;
        let _ = api.await;
        for t in tasks {
            if let Ok(Err(e)) = t.await {
                eprintln!("stretchcap serve: {e}");
            }
        }
        match Arc::try_unwrap(service) {
            Ok(s) => s.shutdown(&why).await,
            Err(s) => {
                // A request still holds the service: close the session through it.
                let _ = s.stop_session(None, &why).await;
            }
        }
        Ok(())
    })
}

/// The HTTP limits `[serve]` sets.
pub fn http_limits(serve: &stretchcap_settings::ServeConfig) -> stretchcap_http::Limits {
    stretchcap_http::Limits {
        header_timeout: Duration::from_millis(serve.http_header_timeout_ms),
        request_timeout: Duration::from_millis(serve.http_request_timeout_ms),
        max_connections: serve.http_max_connections,
        ..stretchcap_http::Limits::default()
    }
}

/// The first and the longest wait before a source that cannot start is tried again.
const RETRY: (Duration, Duration) = (Duration::from_secs(1), Duration::from_secs(30));

/// Marks `source` failed for `why` (in `/health` and `/metrics`), counts it, and waits
/// `delay` (doubled for next time, up to `longest`); false if the service stops meanwhile.
async fn failed_wait(
    service: &Service,
    source: &str,
    why: String,
    (delay, longest): (&mut Duration, Duration),
    stop: &mut watch::Receiver<bool>,
) -> bool {
    tracing::warn!("{why}; trying again in {:.0} s", delay.as_secs_f64());
    service.set_source_failure(source, Some(why));
    service.meters().add(&format!("source.{source}.failures"), 1);
    let go_on = tokio::select! {
        () = tokio::time::sleep(*delay) => true,
        _ = stop.changed() => false,
    };
    *delay = (*delay * 2).min(longest);
    go_on && !*stop.borrow()
}

/// Tries the serial port until it opens (true) or the service stops (false), with the serial
/// source's own backoff (a board that appears a moment later is read at once); meanwhile the
/// board source is failed with the reason. Once open, the serial source handles unplugs.
async fn until_the_port_opens(service: &Service, serial: &SerialSourceConfig, mut stop: watch::Receiver<bool>) -> bool {
    let mut delay = serial.retry_start;
    loop {
        match probe_serial_port(serial) {
            Ok(()) => {
                service.set_source_failure("board", None);
                return true;
            }
            Err(e) => {
                if !failed_wait(service, "board", e.to_string(), (&mut delay, serial.retry_max), &mut stop).await {
                    return false;
                }
            }
        }
    }
}

/// Runs the NatNet client while the service runs: a data socket that cannot be bound, or a
/// client that ends on an error, fails the mocap source with the reason and is tried again
/// with backoff.
async fn keep_natnet_source(
    service: &Service,
    config: NatNetSourceConfig,
    edges: (Edge<Datagram>, Edge<ServerAnnounced>),
    clock: SharedClock,
    mut stop: watch::Receiver<bool>,
) {
    let mut delay = RETRY.0;
    while !*stop.borrow() {
        let why = match BoundNatNetSource::bind(config.clone()) {
            Ok(bound) => {
                service.set_source_failure("mocap", None);
                delay = RETRY.0;
                match bound.run(edges.0.clone(), edges.1.clone(), clock.clone(), stop.clone()).await {
                    Ok(()) => return,
                    Err(e) => format!("the NatNet client stopped: {e}"),
                }
            }
            Err(e) => e.to_string(),
        };
        if !failed_wait(service, "mocap", why, (&mut delay, RETRY.1), &mut stop).await {
            return;
        }
    }
}

/// Waits for `SIGTERM` or Ctrl-C; returns which.
async fn wait_for_signal() -> String {
    let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).ok();
    tokio::select! {
        _ = tokio::signal::ctrl_c() => "interrupted (Ctrl-C)".to_string(),
        _ = async {
            match term.as_mut() {
                Some(t) => { t.recv().await; }
                None => std::future::pending::<()>().await,
            }
        } => "terminated (SIGTERM)".to_string(),
    }
}

/// Once a second: rates, the disk, the open session's size.
async fn watch_loop(service: Arc<Service>, free_space: FreeSpace, mut stop: watch::Receiver<bool>) {
    let mut tick = tokio::time::interval(Duration::from_secs(1));
    let mut previous: Option<(u64, BTreeMap<String, f64>)> = None;
    loop {
        tokio::select! {
            _ = tick.tick() => {}
            _ = stop.changed() => return,
        }
        let now = service.clock().now().0;
        let counters = report::snapshot(&service).counters;
        if let Some((t, before)) = &previous {
            let dt = now.saturating_sub(*t) as f64 * 1e-9;
            for (key, meter) in [("board", "board.rounds"), ("mocap", "mocap.frames"), ("synced", "sync.frames")] {
                let d = counters.get(meter).copied().unwrap_or(0.0) - before.get(meter).copied().unwrap_or(0.0);
                service.meters().set(&format!("service.rate.{key}_hz"), if dt > 0.0 { d.max(0.0) / dt } else { 0.0 });
            }
        }
        previous = Some((now, counters));
        watch_disk(&service, &free_space).await;
    }
}

/// One look at the disk: records free space and the open session's size; below the reserve,
/// closes the open session and refuses new ones until there is room again. A session whose
/// writes fail (the disk filled between two looks) is closed with the reason, and new ones
/// are refused until a probe write into the output folder goes through.
pub async fn watch_disk(service: &Service, free_space: &FreeSpace) {
    watch_writes(service).await;
    let reserve = service.config().serve.disk_reserve_mb.saturating_mul(1_000_000);
    service.meters().set("service.disk.reserve_bytes", reserve as f64);
    if let Some(live) = service.live() {
        service.meters().set("service.recording.bytes", tree_bytes(&live.dir) as f64);
    } else {
        service.meters().set("service.recording.bytes", 0.0);
    }
    let free = match free_space(service.output_dir()) {
        Ok(f) => f,
        Err(e) => {
            tracing::warn!("reading the free space of {}: {e}", service.output_dir().display());
            return;
        }
    };
    service.meters().set("service.disk.free_bytes", free as f64);
    match judge(free, reserve) {
        DiskVerdict::Full(reason) => {
            if service.refusal().is_none() {
                tracing::error!("{reason}");
                service.meters().add("service.disk_full", 1);
            }
            service.set_refusal(Some(reason.clone()));
            let recording = service.live().is_some();
            if recording && let Err(e) = service.stop_session(None, &reason).await {
                tracing::error!("closing the session at the disk reserve: {}", e.message);
            }
        }
        DiskVerdict::Fine => {
            if service.refusal().is_some() {
                tracing::info!("the output disk has room again: accepting sessions");
                service.set_refusal(None);
            }
        }
    }
}

/// The write half of [`watch_disk`].
async fn watch_writes(service: &Service) {
    if let Some(live) = service.live() {
        let failing = live.registry.snapshot().into_iter().find_map(|(stage, s)| s.write_error.map(|e| (stage, e)));
        if let Some((stage, error)) = failing {
            let reason = format!("writing session {} failed ({stage}): {error}", live.id);
            tracing::error!("{reason}");
            service.meters().add("service.write_failures", 1);
            service.set_write_failure(Some(reason.clone()));
            if let Err(e) = service.stop_session(None, &reason).await {
                tracing::error!("closing the session after the write failure: {}", e.message);
            }
        }
    } else if service.write_failure().is_some() && probe_write(service.output_dir()).is_ok() {
        tracing::info!("the output disk takes writes again: accepting sessions");
        service.set_write_failure(None);
    }
}

/// Writes, fsyncs and removes 1 MB in `dir`: whether the disk takes a session's writes.
fn probe_write(dir: &Path) -> std::io::Result<()> {
    use std::io::Write;
    let path = dir.join(".stretchcap-write-probe");
    let result = std::fs::File::create(&path).and_then(|mut f| {
        f.write_all(&vec![0u8; 1 << 20])?;
        f.sync_all()
    });
    let _ = std::fs::remove_file(&path);
    result
}
