//! The session supervisor and the spawner that builds a stage graph under it.

use std::collections::HashMap;
use std::ops::ControlFlow;
use std::sync::{Arc, Mutex};

use kameo::actor::{Actor, ActorId, ActorRef, ReplyRecipient, Spawn, WeakActorRef};
use kameo::error::{ActorStopReason, Infallible};
use kameo::mailbox;
use kameo::message::Message;
use kameo::supervision::{RestartPolicy, SupervisionStrategy};
use stretchcap_schemas::streams::{EventKind, PipelineEvent};
use stretchcap_schemas::{SharedClock, StreamRecord};
use stretchcap_sessions::FlushPolicy;
use stretchcap_sessions::Session;
use stretchcap_settings::{FlushConfig, SessionConfig};

use crate::edge::Edge;
use crate::events::EventSink;
use crate::messages::{CloseStream, Drain, Rows};
use crate::recorder::{Recorder, RecorderArgs};
use crate::stage::{StageContext, StageRegistry, StageState};

type StageIds = Arc<Mutex<HashMap<ActorId, String>>>;
/// A named stage that can be asked to handle message `M` and reply when done.
type Named<M> = (String, ReplyRecipient<M, (), Infallible>);

/// Reads how many messages wait in one stage's mailbox (`None` once the stage is gone).
type DepthProbe = Box<dyn Fn() -> Option<usize> + Send + Sync>;

/// Reads how many messages wait in each stage's mailbox; a cheap handle that outlives
/// nothing (a stage that is gone is left out).
#[derive(Clone, Default)]
pub struct QueueDepths(Arc<Mutex<Vec<(String, DepthProbe)>>>);

impl QueueDepths {
    /// Every running stage's mailbox depth now.
    pub fn read(&self) -> Vec<(String, usize)> {
        let depths = self.0.lock().unwrap_or_else(|p| p.into_inner());
        depths.iter().filter_map(|(name, probe)| Some((name.clone(), probe()?))).collect()
    }
}

impl std::fmt::Debug for QueueDepths {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("QueueDepths").finish_non_exhaustive()
    }
}

/// The supervisor's arguments.
#[derive(Clone, Debug)]
pub struct SupervisorArgs {
    /// Where stage states are kept.
    pub registry: StageRegistry,
    /// Where events go.
    pub events: EventSink,
    ids: StageIds,
}

/// Supervises every stage of a session one-for-one. When a stage stops for good (its
/// restart limit used up), the stage is marked failed and a `stop` event recorded; the
/// other stages keep running.
#[derive(Debug)]
pub struct SessionSupervisor {
    args: SupervisorArgs,
}

impl Actor for SessionSupervisor {
    type Args = SupervisorArgs;
    type Error = Infallible;

    fn supervision_strategy() -> SupervisionStrategy {
        SupervisionStrategy::OneForOne
    }

    async fn on_start(args: Self::Args, _actor_ref: ActorRef<Self>) -> Result<Self, Self::Error> {
        Ok(SessionSupervisor { args })
    }

    async fn on_link_died(
        &mut self,
        _actor_ref: WeakActorRef<Self>,
        id: ActorId,
        reason: ActorStopReason,
    ) -> Result<ControlFlow<ActorStopReason>, Self::Error> {
        let name = self.args.ids.lock().unwrap_or_else(|p| p.into_inner()).get(&id).cloned();
        let Some(name) = name else { return Ok(ControlFlow::Continue(())) };
        let failed = !matches!(reason, ActorStopReason::Normal | ActorStopReason::SupervisorRestart);
        let mut epoch = 0;
        self.args.registry.update(&name, |s| {
            s.state = if failed { StageState::Failed } else { StageState::Stopped };
            s.last_stop = Some(reason.to_string());
            epoch = s.epoch;
        });
        let detail = if failed { format!("gave up after restarts: {reason}") } else { format!("stopped: {reason}") };
        tracing::warn!(stage = %name, %detail, "stage stopped for good");
        self.args.events.emit(&name, EventKind::Stop, epoch, 0, detail);
        Ok(ControlFlow::Continue(()))
    }
}

/// Builds a session's stage graph under a [`SessionSupervisor`], applying each stage's
/// `[stages.KIND]` settings (mailbox size, restart policy and limit, full-queue policy).
///
/// A stage named `KIND` or `KIND.DETAIL` (e.g. `recorder.mocap_frames`) takes the settings
/// of `[stages.KIND]`.
pub struct Spawner {
    supervisor: ActorRef<SessionSupervisor>,
    config: Arc<SessionConfig>,
    events: EventSink,
    registry: StageRegistry,
    ids: StageIds,
    drain_order: Mutex<Vec<Named<Drain>>>,
    events_recorder: Mutex<Option<ReplyRecipient<Drain, (), Infallible>>>,
    closers: Mutex<Vec<Named<CloseStream>>>,
    depths: QueueDepths,
}

fn stage_kind(name: &str) -> &str {
    name.split(['.', ':']).next().unwrap_or(name)
}

impl Spawner {
    /// Starts a supervisor for a session configured by `config`, with events stamped by `clock`.
    pub fn new(config: Arc<SessionConfig>, clock: SharedClock) -> Spawner {
        let events = EventSink::new(clock);
        let registry = StageRegistry::default();
        let ids: StageIds = Arc::default();
        let args = SupervisorArgs { registry: registry.clone(), events: events.clone(), ids: ids.clone() };
        let supervisor = SessionSupervisor::spawn(args);
        Spawner {
            supervisor,
            config,
            events,
            registry,
            ids,
            drain_order: Mutex::new(Vec::new()),
            events_recorder: Mutex::new(None),
            closers: Mutex::new(Vec::new()),
            depths: QueueDepths::default(),
        }
    }

    /// The event sink of this session.
    pub fn events(&self) -> &EventSink {
        &self.events
    }

    /// The stage registry of this session.
    pub fn registry(&self) -> &StageRegistry {
        &self.registry
    }

    /// A new context for stage `name`.
    pub fn stage_context(&self, name: &str) -> StageContext {
        let limits = self.config.stage(stage_kind(name));
        StageContext::new(name, self.events.clone(), self.registry.clone(), limits)
    }

    /// Spawns stage `name` of type `A` under the supervisor with its configured mailbox and
    /// restart settings.
    ///
    /// A stage's downstream must exist before its edge can be made, so graphs are spawned
    /// sinks first; shutdown therefore drains stages in the reverse of spawn order, which is
    /// upstream first.
    pub async fn supervise<A>(&self, name: &str, args: A::Args) -> ActorRef<A>
    where
        A: Actor + Message<Drain, Reply = ()>,
        A::Args: Clone + Sync,
    {
        let actor_ref = self.spawn_stage::<A>(name, args, false).await;
        self.schedule_drain(name, &actor_ref);
        actor_ref
    }

    /// [`Spawner::supervise`] on a thread of the stage's own (kameo's threaded actors),
    /// not on the runtime's shared workers: for a stage whose latency matters and whose
    /// thread may then be given real-time priority ([`crate::make_current_thread_realtime`]
    /// in its `on_start`). On a current-thread runtime, which cannot drive such a thread, it
    /// is spawned as usual ([`own_threads_available`] says which: a caller must not raise
    /// the priority of a thread the stage then shares).
    pub async fn supervise_in_thread<A>(&self, name: &str, args: A::Args) -> ActorRef<A>
    where
        A: Actor + Message<Drain, Reply = ()>,
        A::Args: Clone + Sync,
    {
        let actor_ref = self.spawn_stage::<A>(name, args, own_threads_available()).await;
        self.schedule_drain(name, &actor_ref);
        actor_ref
    }

    /// Puts `actor_ref` in the shutdown's drain order.
    fn schedule_drain<A>(&self, name: &str, actor_ref: &ActorRef<A>)
    where
        A: Actor + Message<Drain, Reply = ()>,
    {
        self.drain_order
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push((name.to_string(), actor_ref.clone().reply_recipient::<Drain>()));
    }

    /// Spawns a stage under the supervisor (on a thread of its own if `own_thread`) and
    /// waits until it has started, without scheduling its drain.
    async fn spawn_stage<A>(&self, name: &str, args: A::Args, own_thread: bool) -> ActorRef<A>
    where
        A: Actor,
        A::Args: Clone + Sync,
    {
        let cfg = self.config.stage(stage_kind(name));
        // Restarts happen in place (see `restart_in_place`); the kameo supervisor only
        // observes a stage that stops for good.
        let child = A::supervise(&self.supervisor, args).restart_policy(RestartPolicy::Never);
        let actor_ref = if own_thread {
            child.spawn_in_thread_with_mailbox(mailbox::bounded(cfg.mailbox)).await
        } else {
            child.spawn_with_mailbox(mailbox::bounded(cfg.mailbox)).await
        };
        // Messages that arrive before startup has finished are replayed from a buffer that
        // kameo drops if one of them panics: nobody may send before the stage is up.
        actor_ref.wait_for_startup().await;
        self.ids.lock().unwrap_or_else(|p| p.into_inner()).insert(actor_ref.id(), name.to_string());
        let weak = actor_ref.downgrade();
        let probe: DepthProbe = Box::new(move || {
            let sender = weak.upgrade()?.mailbox_sender().clone();
            Some(sender.max_capacity()?.saturating_sub(sender.capacity()?))
        });
        self.depths.0.lock().unwrap_or_else(|p| p.into_inner()).push((name.to_string(), probe));
        actor_ref
    }

    /// The mailbox depths of this session's stages.
    pub fn queue_depths(&self) -> QueueDepths {
        self.depths.clone()
    }

    /// A typed edge named `name` into `to`, with the receiving stage's full-queue policy.
    pub fn edge<M, A>(&self, name: &str, to_stage: &str, to: &ActorRef<A>) -> Edge<M>
    where
        M: Send + 'static,
        A: Actor + Message<M>,
    {
        let policy = self.config.stage(stage_kind(to_stage)).on_full;
        Edge::new(name, to.clone().recipient::<M>(), policy, self.events.clone())
    }

    /// Spawns the recorder of stream `R` into `session` (stage `recorder.STREAM`).
    pub async fn recorder<R: StreamRecord>(&self, session: &Arc<Session>) -> ActorRef<Recorder<R>> {
        self.named_recorder::<R>(session, R::STREAM).await
    }

    /// Spawns the recorder of the stream `stream` of kind `R` (a further board's, say) into
    /// `session` (stage `recorder.STREAM`).
    pub async fn named_recorder<R: StreamRecord>(&self, session: &Arc<Session>, stream: &str) -> ActorRef<Recorder<R>> {
        let recorder = self.spawn_recorder::<R>(session, stream).await;
        self.drain_order
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push((recorder_name(stream), recorder.clone().reply_recipient::<Drain>()));
        recorder
    }

    /// Spawns the recorder of `stream` and schedules its stream to be closed at shutdown.
    async fn spawn_recorder<R: StreamRecord>(&self, session: &Arc<Session>, stream: &str) -> ActorRef<Recorder<R>> {
        let name = recorder_name(stream);
        let args = RecorderArgs::<R>::named(session.clone(), self.stage_context(&name), stream);
        let recorder = self.spawn_stage::<Recorder<R>>(&name, args, false).await;
        self.closers
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push((name, recorder.clone().reply_recipient::<CloseStream>()));
        recorder
    }

    /// Spawns the `pipeline_events` recorder and attaches the event sink to it. It is drained
    /// last at shutdown, after every other stage.
    pub async fn record_events(&self, session: &Arc<Session>) -> ActorRef<Recorder<PipelineEvent>> {
        let recorder = self.spawn_recorder::<PipelineEvent>(session, PipelineEvent::STREAM).await;
        *self.events_recorder.lock().unwrap_or_else(|p| p.into_inner()) =
            Some(recorder.clone().reply_recipient::<Drain>());
        self.events.attach(recorder.clone().recipient::<Rows<PipelineEvent>>());
        recorder
    }

    /// Shuts the graph down without losing anything accepted: drains every stage upstream
    /// first, then the events recorder, closes every recorder's stream, and stops the
    /// supervisor and all stages. Returns the final status to store in the session manifest.
    pub async fn shutdown(self) -> serde_json::Value {
        let order = std::mem::take(&mut *self.drain_order.lock().unwrap_or_else(|p| p.into_inner()));
        for (name, stage) in order.iter().rev() {
            if stage.ask(Drain).await.is_err() {
                tracing::warn!(stage = %name, "could not drain: not running");
            }
        }
        let events = self.events_recorder.lock().unwrap_or_else(|p| p.into_inner()).take();
        if let Some(events) = events {
            let lost = self.events.lost();
            if lost > 0 {
                self.events.emit("supervisor", EventKind::Drop, 0, lost, "pipeline events lost");
            }
            let _ = events.ask(Drain).await;
        }
        let mut status = self.registry.final_status();
        if let Some(obj) = status.as_object_mut() {
            obj.insert("events_emitted".into(), self.events.emitted().into());
            obj.insert("events_lost".into(), self.events.lost().into());
        }
        // The streams close at once, each compacting its write-ahead log on a worker of its
        // own: one after another they kept one core busy and the other idle for most of a
        // replay's close (`docs/benchmarks.md`, acquisition). The events stream closes last,
        // so that what the others report while closing is recorded.
        let closers = std::mem::take(&mut *self.closers.lock().unwrap_or_else(|p| p.into_inner()));
        let events_stream = recorder_name(PipelineEvent::STREAM);
        let (events_closers, closers): (Vec<_>, Vec<_>) =
            closers.into_iter().partition(|(name, _)| *name == events_stream);
        let mut closing = tokio::task::JoinSet::new();
        for (name, closer) in closers {
            closing.spawn(close_stream(name, closer));
        }
        while closing.join_next().await.is_some() {}
        for (name, closer) in events_closers {
            close_stream(name, closer).await;
        }
        let _ = self.supervisor.stop_gracefully().await;
        self.supervisor.wait_for_shutdown().await;
        status
    }
}

/// The stage name of a stream's recorder, `recorder.STREAM`.
fn recorder_name(stream: &str) -> String {
    format!("recorder.{stream}")
}

/// Asks recorder `name` to close its stream, and says so if it could not.
async fn close_stream(name: String, closer: ReplyRecipient<CloseStream, (), Infallible>) {
    if closer.ask(CloseStream).await.is_err() {
        tracing::warn!(stage = %name, "could not close its stream: not running");
    }
}

/// The session store's flush policy for a config's `[flush]` section.
pub fn flush_policy(c: FlushConfig) -> FlushPolicy {
    FlushPolicy {
        rows: c.rows,
        interval_ms: c.interval_ms,
        segment_rows: c.segment_rows,
        max_pending_rows: c.max_pending_rows,
    }
}

/// Whether stages can have threads of their own here ([`Spawner::supervise_in_thread`]):
/// inside a multi-threaded tokio runtime only.
pub fn own_threads_available() -> bool {
    matches!(
        tokio::runtime::Handle::try_current().map(|h| h.runtime_flavor()),
        Ok(tokio::runtime::RuntimeFlavor::MultiThread)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_config_default_flush_is_the_store_default() {
        assert_eq!(flush_policy(FlushConfig::default()), FlushPolicy::default());
    }
}
