//! What a stage keeps across restarts: its name, epoch, and status.

use std::collections::{BTreeMap, VecDeque};
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex};

use kameo::actor::{Actor, WeakActorRef};
use kameo::error::{ActorStopReason, PanicError};
use serde::Serialize;
use stretchcap_schemas::streams::EventKind;
use stretchcap_settings::{RestartPolicyConfig, StageConfig};

use crate::events::EventSink;

/// A stage's lifecycle state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum StageState {
    /// Running (possibly after restarts).
    Running,
    /// Between a failure and its restart.
    Restarting,
    /// Stopped normally.
    Stopped,
    /// Stopped for good after a failure (restart limit used up, or no restarts allowed).
    Failed,
}

/// A stage's status, as reported in the session's final status.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct StageStatus {
    /// The state.
    pub state: StageState,
    /// The current epoch (restarts so far).
    pub epoch: u32,
    /// Why it last stopped, if it did.
    pub last_stop: Option<String>,
    /// A recorder whose writes fail now: the error (cleared when a write goes through).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub write_error: Option<String>,
}

/// The status of every stage of a session, shared by the stages and the supervisor.
#[derive(Clone, Debug, Default)]
pub struct StageRegistry {
    inner: Arc<Mutex<BTreeMap<String, StageStatus>>>,
}

impl StageRegistry {
    /// A snapshot of every stage's status.
    pub fn snapshot(&self) -> BTreeMap<String, StageStatus> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// Updates stage `name`'s status with `f`.
    pub fn update(&self, name: &str, f: impl FnOnce(&mut StageStatus)) {
        let mut map = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let status = map.entry(name.to_string()).or_insert(StageStatus {
            state: StageState::Running,
            epoch: 0,
            last_stop: None,
            write_error: None,
        });
        f(status);
    }

    /// The session's final status as JSON: every stage's state, and whether all ended well.
    pub fn final_status(&self) -> serde_json::Value {
        let stages = self.snapshot();
        let clean = stages.values().all(|s| s.state != StageState::Failed);
        serde_json::json!({ "clean": clean, "stages": stages })
    }
}

/// A stage's identity and cross-restart state; cloned into its actor `Args`.
#[derive(Clone, Debug)]
pub struct StageContext {
    name: Arc<str>,
    starts: Arc<AtomicU32>,
    events: EventSink,
    registry: StageRegistry,
    limits: StageConfig,
    recent_restarts: Arc<Mutex<VecDeque<u64>>>,
}

impl StageContext {
    /// The context of stage `name`, restarted as `limits` allows.
    pub fn new(name: &str, events: EventSink, registry: StageRegistry, limits: StageConfig) -> Self {
        StageContext {
            name: name.into(),
            starts: Arc::new(AtomicU32::new(0)),
            events,
            registry,
            limits,
            recent_restarts: Arc::default(),
        }
    }

    /// The stage's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The event sink.
    pub fn events(&self) -> &EventSink {
        &self.events
    }

    /// The session's live meters.
    pub fn meters(&self) -> &crate::Meters {
        self.events.meters()
    }

    /// The registry this stage reports to.
    pub fn registry(&self) -> &StageRegistry {
        &self.registry
    }

    /// Called at the top of every `on_start`: advances the epoch and records a `start`
    /// (epoch 0) or `restart` (epoch ≥ 1) event. Returns the new epoch.
    pub fn begin_epoch(&self) -> u32 {
        let epoch = self.starts.fetch_add(1, Ordering::SeqCst);
        let (kind, detail) = if epoch == 0 {
            (EventKind::Start, "started")
        } else {
            (EventKind::Restart, "restarted by its supervisor")
        };
        self.events.emit(&self.name, kind, epoch, 0, detail);
        self.registry.update(&self.name, |s| {
            s.state = StageState::Running;
            s.epoch = epoch;
        });
        epoch
    }

    /// The current epoch (0 before and during the first run).
    pub fn epoch(&self) -> u32 {
        self.starts.load(Ordering::SeqCst).saturating_sub(1)
    }

    /// Records an event of `kind` for this stage at its current epoch.
    pub fn emit(&self, kind: EventKind, count: u64, detail: impl Into<String>) {
        self.events.emit(&self.name, kind, self.epoch(), count, detail);
    }

    /// Called from `on_stop`: notes why this incarnation stopped. A failure leaves the
    /// stage `restarting` until it starts again or the supervisor gives up on it.
    pub fn note_stop(&self, reason: &ActorStopReason) {
        let state = match reason {
            ActorStopReason::Normal | ActorStopReason::SupervisorRestart => StageState::Stopped,
            _ => StageState::Restarting,
        };
        self.registry.update(&self.name, |s| {
            s.state = state;
            s.last_stop = Some(reason.to_string());
        });
    }
}

impl StageContext {
    /// Whether a failed stage may restart now: its policy allows restarts and fewer than
    /// `max_restarts` happened within the last `restart_window_ms` (on the session clock).
    /// Counts the restart if allowed.
    pub fn allow_restart(&self) -> bool {
        if self.limits.restart == RestartPolicyConfig::Never {
            return false;
        }
        let now = self.events.clock().now().0;
        let window = self.limits.restart_window_ms.saturating_mul(1_000_000);
        let mut recent = self.recent_restarts.lock().unwrap_or_else(|p| p.into_inner());
        while recent.front().is_some_and(|&t| now.saturating_sub(t) > window) {
            recent.pop_front();
        }
        if recent.len() >= self.limits.max_restarts as usize {
            return false;
        }
        recent.push_back(now);
        true
    }
}

/// Restarts a stage in place after a panic: rebuilds its state with `A::on_start(args)`,
/// keeping its mailbox, so no queued message is lost (a kameo 0.22.2 supervised restart
/// replays queued messages from a startup buffer that a second panic discards; see the
/// crate docs). Past the
/// restart limit the stage stops for good and its supervisor marks it failed.
///
/// Call from `on_panic` after releasing anything the fresh state must re-acquire.
pub async fn restart_in_place<A: Actor>(
    state: &mut A,
    args: A::Args,
    stage: &StageContext,
    actor_ref: WeakActorRef<A>,
    err: PanicError,
) -> Result<ControlFlow<ActorStopReason>, A::Error> {
    tracing::error!(stage = stage.name(), error = %err, "stage panicked");
    stage.emit(EventKind::Error, 1, format!("panicked: {err}"));
    if !stage.allow_restart() {
        return Ok(ControlFlow::Break(ActorStopReason::Panicked(err)));
    }
    let Some(strong) = actor_ref.upgrade() else {
        return Ok(ControlFlow::Break(ActorStopReason::Panicked(err)));
    };
    *state = A::on_start(args, strong).await?;
    Ok(ControlFlow::Continue(()))
}

/// The `on_panic` and `on_stop` hooks of a stage, used inside `impl Actor for ...`; the
/// stage keeps its context in `self.args.stage`. `stage_hooks!(rebuild)`: after a panic its
/// state is rebuilt from a clone of `self.args` ([`restart_in_place`]).
/// `stage_hooks!(resume)`: it resumes with the state it has ([`resume_after_panic`]); say
/// above the call why that state stays consistent. The crate using it names `kameo`.
#[macro_export]
macro_rules! stage_hooks {
    (rebuild) => {
        async fn on_panic(
            &mut self,
            actor_ref: kameo::actor::WeakActorRef<Self>,
            err: kameo::error::PanicError,
        ) -> Result<std::ops::ControlFlow<kameo::error::ActorStopReason>, Self::Error> {
            let args = self.args.clone();
            let stage = self.args.stage.clone();
            $crate::restart_in_place(self, args, &stage, actor_ref, err).await
        }

        $crate::stage_hooks!(@stop);
    };
    (resume) => {
        async fn on_panic(
            &mut self,
            _: kameo::actor::WeakActorRef<Self>,
            err: kameo::error::PanicError,
        ) -> Result<std::ops::ControlFlow<kameo::error::ActorStopReason>, Self::Error> {
            Ok($crate::resume_after_panic(&self.args.stage, err))
        }

        $crate::stage_hooks!(@stop);
    };
    (@stop) => {
        async fn on_stop(
            &mut self,
            _: kameo::actor::WeakActorRef<Self>,
            reason: kameo::error::ActorStopReason,
        ) -> Result<(), Self::Error> {
            self.args.stage.note_stop(&reason);
            Ok(())
        }
    };
}

/// Resumes a stage after a panic with the state it has, for stages whose state stays
/// consistent when a handler panics (queues only appended to and popped from): nothing held
/// inside the stage is lost, which a rebuild by [`restart_in_place`] would drop. Records the
/// panic and a restart epoch; past the restart limit the stage stops for good.
pub fn resume_after_panic(stage: &StageContext, err: PanicError) -> ControlFlow<ActorStopReason> {
    tracing::error!(stage = stage.name(), error = %err, "stage panicked; resuming with its state");
    stage.emit(EventKind::Error, 1, format!("panicked: {err}"));
    if !stage.allow_restart() {
        return ControlFlow::Break(ActorStopReason::Panicked(err));
    }
    stage.begin_epoch();
    ControlFlow::Continue(())
}

/// Runs CPU-heavy `f` inside a stage without starving the runtime's other tasks (serial and
/// UDP reads): on a multi-threaded runtime the worker hands its other tasks off first.
pub fn heavy<T>(f: impl FnOnce() -> T) -> T {
    match tokio::runtime::Handle::try_current().map(|h| h.runtime_flavor()) {
        Ok(tokio::runtime::RuntimeFlavor::MultiThread) => tokio::task::block_in_place(f),
        _ => f(),
    }
}
