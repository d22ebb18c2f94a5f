//! `[archive]`: every session the service closes is pushed to the lab archive on a thread
//! of its own (so a push never competes with the capture graph's runtime), retried with a
//! doubling pause while the archive cannot be reached. Sessions closed before the service
//! started are queued at start; one already in the archive costs a look at its log.
//! The local session is only read.

use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde::Serialize;
use stretchcap_actors::{Meters, error_chain};
use stretchcap_archive::Archive;
use stretchcap_schemas::SharedClock;
use stretchcap_settings::ArchiveConfig;

/// The archive pushes as `/health` reports them.
#[derive(Debug, Clone, Default, PartialEq, Serialize, utoipa::ToSchema)]
pub struct ArchiveHealth {
    /// The archive's URL.
    pub url: String,
    /// Sessions waiting to be pushed (closed, not yet in the archive), oldest first.
    pub pending: Vec<String>,
    /// Sessions whose last try failed, with the error; each is tried again after its pause.
    pub failing: BTreeMap<String, String>,
    /// Sessions pushed since the service started.
    pub pushed: u64,
    /// Failed tries since the service started.
    pub failures: u64,
}

/// The pusher: a queue fed by the service, drained by its thread.
pub struct Publisher {
    tx: Mutex<Sender<PathBuf>>,
    state: Arc<Mutex<ArchiveHealth>>,
}

struct Queued {
    dir: PathBuf,
    id: String,
    tries: u32,
    due_ns: u64,
}

impl Publisher {
    /// Starts the pusher's thread for `config`; its counters go to `meters`
    /// (`archive.pushed`, `archive.push_failures`, gauge `archive.pending`).
    pub fn start(config: &ArchiveConfig, clock: SharedClock, meters: Meters) -> std::io::Result<Publisher> {
        let (tx, rx) = channel();
        let state = Arc::new(Mutex::new(ArchiveHealth { url: config.url.clone(), ..Default::default() }));
        let worker = Worker {
            config: config.clone(),
            rig: config.rig.clone().unwrap_or_else(stretchcap_archive::default_rig),
            clock,
            meters,
            state: state.clone(),
            queue: VecDeque::new(),
        };
        std::thread::Builder::new().name("archive-push".into()).spawn(move || worker.run(rx))?;
        Ok(Publisher { tx: Mutex::new(tx), state })
    }

    /// Queues the closed session at `dir` for a push.
    pub fn enqueue(&self, dir: PathBuf) {
        let tx = self.tx.lock().unwrap_or_else(|p| p.into_inner());
        if tx.send(dir).is_err() {
            tracing::error!("the archive pusher has stopped; the session stays local only");
        }
    }

    /// What `/health` reports.
    pub fn health(&self) -> ArchiveHealth {
        self.state.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }
}

struct Worker {
    config: ArchiveConfig,
    rig: String,
    clock: SharedClock,
    meters: Meters,
    state: Arc<Mutex<ArchiveHealth>>,
    queue: VecDeque<Queued>,
}

impl Worker {
    fn run(mut self, rx: Receiver<PathBuf>) {
        let runtime = match tokio::runtime::Builder::new_current_thread().enable_all().build() {
            Ok(rt) => rt,
            Err(e) => {
                tracing::error!("the archive pusher cannot start its runtime: {e}");
                return;
            }
        };
        loop {
            let now = self.clock.now().0;
            let wait = self.queue.iter().map(|q| q.due_ns.saturating_sub(now)).min();
            let got = match wait {
                None => rx.recv().map_err(|_| RecvTimeoutError::Disconnected),
                Some(ns) => rx.recv_timeout(Duration::from_nanos(ns)),
            };
            match got {
                Ok(dir) => self.add(dir),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return,
            }
            while let Ok(dir) = rx.try_recv() {
                self.add(dir);
            }
            self.push_due(&runtime);
        }
    }

    fn add(&mut self, dir: PathBuf) {
        if self.queue.iter().any(|q| q.dir == dir) {
            return;
        }
        let id = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        self.queue.push_back(Queued { dir, id, tries: 0, due_ns: 0 });
        self.publish_state();
    }

    fn push_due(&mut self, runtime: &tokio::runtime::Runtime) {
        let archive = Archive::parse(&self.config.url);
        for _ in 0..self.queue.len() {
            let Some(mut q) = self.queue.pop_front() else { break };
            if q.due_ns > self.clock.now().0 {
                self.queue.push_back(q);
                continue;
            }
            let result = match &archive {
                Ok(a) => runtime
                    .block_on(stretchcap_archive::push_session(a, &q.dir, &self.rig))
                    .map(|_| ())
                    .map_err(|e| error_chain(&e)),
                Err(e) => Err(error_chain(e)),
            };
            match result {
                Ok(()) => {
                    tracing::info!(session = %q.id, archive = %self.config.url, "pushed to the archive");
                    self.meters.add("archive.pushed", 1);
                    let mut s = self.state.lock().unwrap_or_else(|p| p.into_inner());
                    s.pushed += 1;
                    s.failing.remove(&q.id);
                }
                Err(e) => {
                    q.tries += 1;
                    let pause =
                        (self.config.retry_s * 2f64.powi(q.tries.min(30) as i32 - 1)).min(self.config.retry_max_s);
                    q.due_ns = self.clock.now().0 + (pause * 1e9) as u64;
                    tracing::warn!(session = %q.id, "archive push failed (try {}, again in {pause:.1} s): {e}", q.tries);
                    self.meters.add("archive.push_failures", 1);
                    let mut s = self.state.lock().unwrap_or_else(|p| p.into_inner());
                    s.failures += 1;
                    s.failing.insert(q.id.clone(), e);
                    drop(s);
                    self.queue.push_back(q);
                }
            }
        }
        self.publish_state();
    }

    fn publish_state(&self) {
        let pending: Vec<String> = self.queue.iter().map(|q| q.id.clone()).collect();
        self.meters.set("archive.pending", pending.len() as f64);
        self.state.lock().unwrap_or_else(|p| p.into_inner()).pending = pending;
    }
}
