//! The capture service: warm sources that live as long as the service, and one session at a
//! time recorded from them. A session's graph (board, mocap-ingest, synchronizer, and the
//! labeler and reconstructor when configured) is spawned when it starts and drained when it
//! stops; the serial port and the NatNet client stay connected in between.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use kameo::actor::ActorRef;
use serde::{Deserialize, Serialize};
use stretchcap_actors::{Edge, MeterKind, Meters, QueueDepths, Spawner, StageRegistry};
use stretchcap_schemas::SharedClock;
use stretchcap_sessions::{Anchors, Session, SessionState};
use stretchcap_settings::SessionConfig;
use stretchcap_stages::board::{PortEvent, SerialBytes};
use stretchcap_stages::graph::{AcquisitionGraph, GraphSpec};
use stretchcap_stages::mocap::{Datagram, ServerAnnounced};
use stretchcap_stages::source_switch::{Attach, Detach, SessionInputs, SourceSwitch, SourceSwitchArgs};
use stretchcap_stages::synchronizer::WarmClocks;
use stretchcap_viewer::{ViewerServer, attach_viewer};

use crate::annotations::{Annotations, read_annotations, write_annotations};
use stretchcap_schemas::streams::BaselineCorrection;
use stretchcap_stages::lab::{LabLayout, live_graph};
use stretchcap_stages::reconstruction_model::load_reconstruction;
use stretchcap_stages::reconstructor::{BaselineParams, RezeroFailed, RezeroHandle};

/// Why the service did not do what it was asked, as the API reports it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    /// The HTTP status code.
    pub status: u16,
    /// What went wrong, for a person.
    pub message: String,
}

impl Refusal {
    fn new(status: u16, message: impl Into<String>) -> Refusal {
        Refusal { status, message: message.into() }
    }

    fn internal(e: impl std::fmt::Display) -> Refusal {
        Refusal::new(500, e.to_string())
    }
}

pub use stretchcap_api::StartRequest;

/// A session's state as the API lists it.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum ListedState {
    /// Being recorded now.
    Recording,
    /// Closed by a stop, the disk watch or `SIGTERM`.
    Closed,
    /// Closed by the service's recovery at start: the service that recorded it was killed.
    Recovered,
    /// Open on disk but not being recorded: it opens with recovery.
    Interrupted,
}

/// One session as the API lists it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[schema(as = Session)]
pub struct SessionInfo {
    /// Its id (its directory's name).
    pub id: String,
    /// Its state.
    pub state: ListedState,
    /// Why it was closed, once closed.
    #[serde(default)]
    pub stopped_because: Option<String>,
    /// Its directory.
    #[schema(value_type = String)]
    pub dir: PathBuf,
    /// Rows in its segments, by stream (rows still in write-ahead logs not counted).
    pub rows: BTreeMap<String, u64>,
    /// Its annotations.
    pub annotations: Annotations,
}

/// What the service is made of, ready to start.
pub struct ServiceSetup {
    /// The resolved lab configuration.
    pub config: Arc<SessionConfig>,
    /// The sensor.
    pub layout: LabLayout,
    /// Whether a mocap is configured.
    pub mocap: bool,
    /// The one clock.
    pub clock: SharedClock,
    /// The bearer token of the API, which the viewer asks for too.
    pub token: Option<Arc<str>>,
}

/// Where the live sources send.
pub struct SourceEdges {
    /// The board's bytes.
    pub serial: Edge<SerialBytes>,
    /// The port's state changes.
    pub port: Edge<PortEvent>,
    /// The mocap's datagrams.
    pub datagrams: Edge<Datagram>,
    /// The mocap server's announcements.
    pub server: Edge<ServerAnnounced>,
}

/// The session being recorded.
struct Running {
    id: String,
    session: Arc<Session>,
    graph: AcquisitionGraph,
    viewer: Option<ViewerServer>,
}

/// What the metrics and health endpoints read of the session being recorded, without
/// waiting for a start or stop in progress.
#[derive(Clone)]
pub struct LiveSession {
    /// Its id.
    pub id: String,
    /// Its directory.
    pub dir: PathBuf,
    /// Its meters.
    pub meters: Meters,
    /// Its stages.
    pub registry: StageRegistry,
    /// Its mailboxes.
    pub depths: QueueDepths,
    /// Its reconstructor's re-zero, when a model is configured.
    pub rezero: Option<RezeroHandle>,
}

/// The running service.
pub struct Service {
    config: Arc<SessionConfig>,
    layout: LabLayout,
    mocap: bool,
    clock: SharedClock,
    spawner: Spawner,
    switch: ActorRef<SourceSwitch>,
    current: tokio::sync::Mutex<Option<Running>>,
    live: Mutex<Option<LiveSession>>,
    refusal: Mutex<Option<String>>,
    source_failures: Mutex<BTreeMap<String, String>>,
    write_failure: Mutex<Option<String>>,
    totals: Mutex<BTreeMap<String, f64>>,
    warm_clocks: WarmClocks,
    token: Option<Arc<str>>,
    http: stretchcap_http::HttpStats,
    publisher: Option<crate::publish::Publisher>,
    /// What `GET /sessions` lists of each finished session, read from its files once and
    /// dropped when it changes (stop, annotations), so a listing reads the folder's
    /// entries and the one session being recorded, not every segment of every session.
    listed: Mutex<BTreeMap<String, SessionInfo>>,
}

/// The most sessions one `GET /sessions` page lists.
pub const MAX_PAGE: usize = 10_000;

impl Service {
    /// Starts the service's own stages (the source switch); sources are attached by the
    /// caller to [`Service::switch`].
    pub async fn start(setup: ServiceSetup) -> Service {
        let spawner = Spawner::new(setup.config.clone(), setup.clock.clone());
        let switch = spawner
            .supervise::<SourceSwitch>("sources", SourceSwitchArgs { stage: spawner.stage_context("sources") })
            .await;
        let publisher = setup.config.archive.as_ref().and_then(|a| {
            crate::publish::Publisher::start(a, setup.clock.clone(), spawner.events().meters().clone())
                .map_err(|e| tracing::error!("the archive pusher cannot start: {e}"))
                .ok()
        });
        Service {
            config: setup.config,
            layout: setup.layout,
            mocap: setup.mocap,
            clock: setup.clock,
            spawner,
            switch,
            current: tokio::sync::Mutex::new(None),
            live: Mutex::new(None),
            refusal: Mutex::new(None),
            source_failures: Mutex::new(BTreeMap::new()),
            write_failure: Mutex::new(None),
            totals: Mutex::new(BTreeMap::new()),
            warm_clocks: WarmClocks::default(),
            token: setup.token,
            http: stretchcap_http::HttpStats::default(),
            publisher,
            listed: Mutex::new(BTreeMap::new()),
        }
    }

    /// Queues every closed session of the output folder for the archive (`[archive]`);
    /// those already there cost a look at the archive's log.
    pub fn publish_closed(&self) {
        let Some(p) = &self.publisher else { return };
        match self.list_sessions() {
            Ok(list) => list
                .into_iter()
                .filter(|s| matches!(s.state, ListedState::Closed | ListedState::Recovered))
                .for_each(|s| p.enqueue(s.dir)),
            Err(e) => tracing::error!("listing sessions for the archive: {}", e.message),
        }
    }

    /// The archive pushes, when `[archive]` is configured.
    pub fn archive_health(&self) -> Option<crate::publish::ArchiveHealth> {
        self.publisher.as_ref().map(|p| p.health())
    }

    /// The control API server's connection counts.
    pub fn http_stats(&self) -> &stretchcap_http::HttpStats {
        &self.http
    }

    /// Edges from the live sources into the source switch.
    pub fn source_edges(&self) -> SourceEdges {
        let sw = &self.switch;
        SourceEdges {
            serial: self.spawner.edge("serial->sources", "sources", sw),
            port: self.spawner.edge("serial->sources.port", "sources", sw),
            datagrams: self.spawner.edge("natnet->sources", "sources", sw),
            server: self.spawner.edge("natnet->sources.server", "sources", sw),
        }
    }

    /// The service's own meters (`source.*`, `service.*`, `emulator.*`).
    pub fn meters(&self) -> &Meters {
        self.spawner.events().meters()
    }

    /// The service's own stages.
    pub fn registry(&self) -> &StageRegistry {
        self.spawner.registry()
    }

    /// The clock.
    pub fn clock(&self) -> &SharedClock {
        &self.clock
    }

    /// The lab configuration.
    pub fn config(&self) -> &SessionConfig {
        &self.config
    }

    /// The session being recorded, if any.
    pub fn live(&self) -> Option<LiveSession> {
        self.live.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// Counters summed over the sessions already finished, and the session being recorded,
    /// read together: a session's counters move into the totals as it leaves, so a reading
    /// never counts them twice or not at all.
    pub fn totals_and_live(&self) -> (BTreeMap<String, f64>, Option<LiveSession>) {
        let totals = self.totals.lock().unwrap_or_else(|p| p.into_inner());
        (totals.clone(), self.live())
    }

    /// Why new sessions are refused now, if they are.
    pub fn refusal(&self) -> Option<String> {
        self.refusal.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// Refuse new sessions for `reason` (`None`: accept them again).
    pub fn set_refusal(&self, reason: Option<String>) {
        *self.refusal.lock().unwrap_or_else(|p| p.into_inner()) = reason;
    }

    /// Every source that cannot start now, with the reason (the service keeps retrying it).
    pub fn source_failures(&self) -> BTreeMap<String, String> {
        self.source_failures.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// Marks `source` failed for `reason` (`None`: it started).
    pub fn set_source_failure(&self, source: &str, reason: Option<String>) {
        let mut failures = self.source_failures.lock().unwrap_or_else(|p| p.into_inner());
        match reason {
            Some(r) => failures.insert(source.to_string(), r),
            None => failures.remove(source),
        };
    }

    /// Why the last session's writes failed, while the output disk has not taken a write
    /// since (new sessions are refused meanwhile).
    pub fn write_failure(&self) -> Option<String> {
        self.write_failure.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// Notes that writing failed for `reason` (`None`: the disk takes writes again).
    pub fn set_write_failure(&self, reason: Option<String>) {
        *self.write_failure.lock().unwrap_or_else(|p| p.into_inner()) = reason;
    }

    /// Starts recording a new session.
    pub async fn start_session(&self, req: StartRequest) -> Result<SessionInfo, Refusal> {
        if let Some(reason) = self.refusal().or_else(|| self.write_failure()) {
            self.meters().add("service.sessions_refused", 1);
            return Err(Refusal::new(507, format!("new sessions are refused: {reason}")));
        }
        let mut current = self.current.lock().await;
        if let Some(r) = current.as_ref() {
            return Err(Refusal::new(409, format!("session {} is being recorded: stop it first", r.id)));
        }
        let name = req.name.clone().unwrap_or_else(|| self.config.session.name.clone());
        if name.is_empty() || name.len() > 100 || !name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
        {
            return Err(Refusal::new(400, format!("name {name:?}: use 1 to 100 of A-Z a-z 0-9 - _ .")));
        }
        let secs = (self.clock.origin_wall().0 + self.clock.now().0 as i64) / 1_000_000_000;
        let output = &self.config.session.output_dir;
        let mut id = format!("{name}-{secs}");
        let mut n = 2;
        while output.join(&id).exists() {
            id = format!("{name}-{secs}-{n}");
            n += 1;
        }
        let dir = output.join(&id);
        let mut spec: GraphSpec =
            live_graph(&self.config, &self.layout.layout, self.mocap).map_err(Refusal::internal)?;
        spec.warm_clocks = Some(self.warm_clocks.clone());
        let spawner = Spawner::new(self.config.clone(), self.clock.clone());
        // The model and the viewer before the session: one that fails leaves no session
        // behind to be found interrupted.
        let mut viewer = None;
        if let Some(model) = &self.config.serve.model {
            let mut loaded = load_reconstruction(model, &self.layout.layout, true)
                .map_err(|e| Refusal::internal(format!("[serve] model: {e}")))?;
            let serve = &self.config.serve;
            loaded.reconstruction.model.baseline = BaselineParams {
                track_drift: serve.track_drift,
                window_s: serve.rezero_s,
                ..BaselineParams::default()
            };
            if let Some(addr) = &self.config.serve.view {
                let addr = addr.parse().map_err(Refusal::internal)?;
                let name = &self.layout.layout.name;
                let (mesh, r, token) = (&loaded.mesh, &mut loaded.reconstruction, self.token.clone());
                let v = attach_viewer(&spawner, addr, name, mesh, None, r, token)
                    .await
                    .map_err(|e| Refusal::internal(format!("the viewer at {addr}: {e}")))?;
                eprintln!("stretchcap serve: viewer at http://{}/", v.addr());
                viewer = Some(v);
            }
            spec.reconstruction = Some(loaded.reconstruction);
        }
        let anchors = Anchors { wall_origin_ns: self.clock.origin_wall().0, monotonic_start_ns: self.clock.now().0 };
        let mut resolved = self.config.to_json();
        resolved["layout_toml"] = serde_json::Value::String(self.layout.toml.clone());
        let session = match Session::create(&dir, resolved, anchors, stretchcap_actors::flush_policy(self.config.flush))
        {
            Ok(s) => s,
            Err(e) => {
                stop_viewer(viewer);
                return Err(Refusal::internal(format!("creating {}: {e}", dir.display())));
            }
        };
        let ballast = self.config.serve.disk_ballast_mb.saturating_mul(1_000_000);
        if let Err(e) = session.reserve_ballast(ballast) {
            stop_viewer(viewer);
            let why = format!(
                "the output disk cannot keep {} MB to close the session with ([serve] disk_ballast_mb): {e}",
                ballast / 1_000_000
            );
            let _ = session.close(serde_json::json!({ "stopped_because": format!("start failed: {why}") }));
            return Err(Refusal::new(507, why));
        }
        let annotations = Annotations { subject: req.subject, placement_photo: req.placement_photo, notes: req.notes };
        if let Err(e) = write_annotations(&dir, &annotations) {
            stop_viewer(viewer);
            let _ = session.close(serde_json::json!({ "stopped_because": format!("start failed: {e}") }));
            return Err(Refusal::internal(e));
        }
        let rezero = spec.reconstruction.as_ref().map(|r| r.rezero.clone());
        let graph = AcquisitionGraph::spawn(spawner, &session, spec).await;
        let inputs = SessionInputs {
            serial: graph.serial_input(),
            port: graph.port_events(),
            datagrams: graph.datagram_input(),
            server: graph.server_input(),
        };
        if let Err(e) = self.switch.ask(Attach(inputs)).await {
            stop_viewer(viewer);
            let mut status = graph.shutdown().await;
            if let Some(obj) = status.as_object_mut() {
                obj.insert("stopped_because".into(), format!("start failed: the source switch: {e}").into());
            }
            let _ = session.close(status);
            return Err(Refusal::internal(format!("the source switch: {e}")));
        }
        *self.live.lock().unwrap_or_else(|p| p.into_inner()) = Some(LiveSession {
            id: id.clone(),
            dir: dir.clone(),
            meters: graph.spawner().events().meters().clone(),
            registry: graph.spawner().registry().clone(),
            depths: graph.spawner().queue_depths(),
            rezero,
        });
        self.meters().add("service.sessions_started", 1);
        tracing::info!(session = %id, "recording");
        *current = Some(Running { id: id.clone(), session, graph, viewer });
        drop(current);
        self.session_info(&id)
    }

    /// Re-zeroes the baselines of the session being recorded (`id` must be it) over its
    /// next rounds, while the user holds the rest pose; answers when they are in.
    pub async fn rezero(&self, id: &str) -> Result<BaselineCorrection, Refusal> {
        let live = self.live();
        let Some(live) = live.filter(|l| l.id == id) else {
            let msg = format!("session {id} is not being recorded");
            return Err(Refusal::new(if self.session_dir(id).is_some() { 409 } else { 404 }, msg));
        };
        let Some(handle) = live.rezero else {
            return Err(Refusal::new(409, format!("session {id} has no live reconstructor: set [serve] model")));
        };
        match handle.rezero("api").await {
            Ok(row) => Ok(row),
            Err(e @ (RezeroFailed::Rezero(_) | RezeroFailed::NotRunning)) => Err(Refusal::new(409, e.to_string())),
            Err(e @ RezeroFailed::TimedOut { .. }) => Err(Refusal::new(504, e.to_string())),
            Err(e) => Err(Refusal::internal(e)),
        }
    }

    /// Stops the session being recorded (`id`, if given, must be it): drains its graph and
    /// closes it, so that it opens without recovery.
    pub async fn stop_session(&self, id: Option<&str>, why: &str) -> Result<SessionInfo, Refusal> {
        let mut current = self.current.lock().await;
        let Some(running) = current.as_ref() else {
            return Err(Refusal::new(409, "no session is being recorded"));
        };
        if let Some(id) = id
            && id != running.id
        {
            let msg = format!("session {id} is not being recorded ({} is)", running.id);
            return Err(Refusal::new(if self.session_dir(id).is_some() { 409 } else { 404 }, msg));
        }
        let Some(running) = current.take() else { return Err(Refusal::new(409, "no session is being recorded")) };
        // Its room first: the last flushes, the segments and the manifest must fit even on
        // a disk that filled.
        if let Err(e) = running.session.release_ballast() {
            tracing::error!(session = %running.id, "releasing the disk ballast: {e}");
        }
        self.switch.ask(Detach).await.map_err(Refusal::internal)?;
        // Read after the drain: the stages count what they flush as they stop.
        let meters = running.graph.spawner().events().meters().clone();
        let mut status = running.graph.shutdown().await;
        if let Some(obj) = status.as_object_mut() {
            obj.insert("stopped_because".into(), why.into());
        }
        if let Some(v) = running.viewer {
            v.stop();
        }
        running.session.close(status).map_err(|e| Refusal::internal(format!("closing {}: {e}", running.id)))?;
        drop(running.session);
        {
            // The same lock order as `totals_and_live`: the totals, then the live session.
            let mut totals = self.totals.lock().unwrap_or_else(|p| p.into_inner());
            for (k, (v, kind)) in meters.typed_snapshot() {
                if kind == MeterKind::Counter {
                    *totals.entry(k).or_insert(0.0) += v;
                }
            }
            *self.live.lock().unwrap_or_else(|p| p.into_inner()) = None;
        }
        self.forget_listed(&running.id);
        self.meters().add("service.sessions_stopped", 1);
        tracing::info!(session = %running.id, why, "closed");
        if let Some(p) = &self.publisher {
            p.enqueue(self.config.session.output_dir.join(&running.id));
        }
        drop(current);
        self.session_info(&running.id)
    }

    /// The id of the session being recorded.
    pub async fn recording(&self) -> Option<String> {
        self.current.lock().await.as_ref().map(|r| r.id.clone())
    }

    fn session_dir(&self, id: &str) -> Option<PathBuf> {
        let valid = !id.is_empty() && !id.contains(['/', '\\']) && id != "." && id != "..";
        let dir = self.config.session.output_dir.join(id);
        (valid && dir.join(stretchcap_sessions::MANIFEST_FILE).is_file()).then_some(dir)
    }

    /// One session.
    pub fn session_info(&self, id: &str) -> Result<SessionInfo, Refusal> {
        let dir = self.session_dir(id).ok_or_else(|| Refusal::new(404, format!("no session {id:?}")))?;
        let summary = stretchcap_sessions::peek(&dir).map_err(Refusal::internal)?;
        let recording = self.live().is_some_and(|l| l.id == id);
        let state = match (recording, summary.state) {
            (true, _) => ListedState::Recording,
            (false, SessionState::Closed) if summary.closed_by_recovery => ListedState::Recovered,
            (false, SessionState::Closed) => ListedState::Closed,
            (false, SessionState::Open) => ListedState::Interrupted,
        };
        Ok(SessionInfo {
            id: id.to_string(),
            state,
            stopped_because: summary.stopped_because.clone(),
            rows: summary.streams.iter().map(|s| (s.name.clone(), s.rows)).collect(),
            annotations: read_annotations(&dir).map_err(Refusal::internal)?,
            dir,
        })
    }

    /// Every session in the output folder, oldest first.
    pub fn list_sessions(&self) -> Result<Vec<SessionInfo>, Refusal> {
        let mut all = Vec::new();
        let mut after = None;
        loop {
            let (page, next) = self.list_page(after.as_deref(), MAX_PAGE)?;
            all.extend(page);
            match next {
                Some(n) => after = Some(n),
                None => return Ok(all),
            }
        }
    }

    /// At most `limit` sessions, oldest first, after session `after` (the previous page's
    /// last); with the id to ask for the next page after, if there are more.
    pub fn list_page(&self, after: Option<&str>, limit: usize) -> Result<(Vec<SessionInfo>, Option<String>), Refusal> {
        let out = &self.config.session.output_dir;
        let mut ids = Vec::new();
        if out.is_dir() {
            for entry in std::fs::read_dir(out).map_err(|e| Refusal::internal(format!("{}: {e}", out.display())))? {
                let entry = entry.map_err(Refusal::internal)?;
                if let Some(id) = entry.file_name().to_str()
                    && self.session_dir(id).is_some()
                {
                    let t = entry.metadata().and_then(|m| m.created().or_else(|_| m.modified())).ok();
                    ids.push((t, id.to_string()));
                }
            }
        }
        ids.sort();
        let start = match after {
            Some(a) => match ids.iter().position(|(_, id)| id == a) {
                Some(i) => i + 1,
                None => return Err(Refusal::new(404, format!("after={a:?}: no such session to list after"))),
            },
            None => 0,
        };
        let page: Vec<&String> = ids.iter().skip(start).take(limit.max(1)).map(|(_, id)| id).collect();
        let next = (start + page.len() < ids.len()).then(|| page.last().map(|id| id.to_string())).flatten();
        let infos = page.into_iter().map(|id| self.listed_info(id)).collect::<Result<Vec<_>, _>>()?;
        Ok((infos, next))
    }

    /// Session `id` as listed: from the cache when finished, read afresh when recorded or
    /// interrupted (then not kept).
    fn listed_info(&self, id: &str) -> Result<SessionInfo, Refusal> {
        if let Some(info) = self.listed.lock().unwrap_or_else(|p| p.into_inner()).get(id) {
            return Ok(info.clone());
        }
        let info = self.session_info(id)?;
        if matches!(info.state, ListedState::Closed | ListedState::Recovered) {
            self.listed.lock().unwrap_or_else(|p| p.into_inner()).insert(id.to_string(), info.clone());
        }
        Ok(info)
    }

    fn forget_listed(&self, id: &str) {
        self.listed.lock().unwrap_or_else(|p| p.into_inner()).remove(id);
    }

    /// Changes the annotations of session `id`: every field given replaces the old one.
    pub fn annotate(&self, id: &str, update: Annotations) -> Result<SessionInfo, Refusal> {
        let dir = self.session_dir(id).ok_or_else(|| Refusal::new(404, format!("no session {id:?}")))?;
        let mut a = read_annotations(&dir).map_err(Refusal::internal)?;
        a.merge(update);
        write_annotations(&dir, &a).map_err(Refusal::internal)?;
        self.forget_listed(id);
        self.session_info(id)
    }

    /// The output folder.
    pub fn output_dir(&self) -> &Path {
        &self.config.session.output_dir
    }

    /// Stops the open session (if any) and the service's own stages.
    pub async fn shutdown(self, why: &str) {
        let open = self.current.lock().await.is_some();
        if open && let Err(e) = self.stop_session(None, why).await {
            tracing::error!("closing the open session: {}", e.message);
        }
        let _ = self.spawner.shutdown().await;
    }
}

/// Stops the viewer of a session that failed to start, if it had one.
fn stop_viewer(viewer: Option<ViewerServer>) {
    if let Some(v) = viewer {
        v.stop();
    }
}
