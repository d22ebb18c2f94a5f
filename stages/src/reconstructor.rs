//! The live reconstructor stage: every cell frame from the board → the trained model → local
//! marker positions → the dense sensor mesh (a thin actor around
//! [`stretchcap_reconstruct::Reconstructor`]). It records `model_predictions`,
//! `reconstructed_meshes`, `reconstruction_latency` and `baseline_corrections` and sends
//! the same rows on to whoever watches (the viewer). A [`Rezero`] asks it to re-zero the
//! cells' baselines over the next rounds; it replies when they are in.

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};

use kameo::actor::{Actor, ActorRef, ReplyRecipient, WeakActorRef};
use kameo::error::{ActorStopReason, PanicError, SendError};
use kameo::message::{Context, Message};
use kameo::reply::{DelegatedReply, ReplySender};
use stretchcap_deform::TriMesh;
use stretchcap_learn::Regressor;
use stretchcap_reconstruct::{
    BaselineChange, BaselineTrigger, ReconstructError, ReconstructParams, Reconstructor, RezeroError,
};
use stretchcap_schemas::streams::{
    BaselineCorrection, CellFrame, EventKind, ModelPrediction, ReconstructedMesh, ReconstructionLatency,
};

pub use stretchcap_reconstruct::BaselineParams;

use crate::warm_ups::WarmUpWindow;
use stretchcap_actors::heavy;
use stretchcap_actors::{Drain, Edge, Rows, StageContext, fan_out, make_current_thread_realtime, resume_after_panic};

/// Where the reconstructor sends what it makes.
#[derive(Clone, Debug, Default)]
pub struct ReconstructorOutputs {
    /// Predicted local marker positions, one row per round.
    pub predictions: Vec<Edge<Rows<ModelPrediction>>>,
    /// Dense meshes, one row per round.
    pub meshes: Vec<Edge<Rows<ReconstructedMesh>>>,
    /// Timing, one row per round.
    pub latency: Vec<Edge<Rows<ReconstructionLatency>>>,
    /// Each change of the baseline correction.
    pub corrections: Vec<Edge<Rows<BaselineCorrection>>>,
}

/// The sensor and model a reconstructor works with (shared, read-only).
#[derive(Clone)]
pub struct ReconstructionModel {
    /// The trained regressor (its sensor already checked against the layout).
    pub regressor: Arc<Regressor>,
    /// The rest mesh in the sensor's local frame.
    pub mesh: Arc<TriMesh>,
    /// The marker vertices, in the model's output order.
    pub marker_vertices: Vec<u32>,
    /// How the mesh is made from the markers.
    pub params: ReconstructParams,
    /// How the cells' baselines are kept.
    pub baseline: BaselineParams,
    /// The rest reading the model expects (its card's), pF per cell: what a re-zero
    /// matches the rest to, and where drift tracking learns the rest prediction.
    pub expected_rest_pf: Option<Vec<f64>>,
    /// A replay's re-zeros, as the recording made them: the host time of each one's first
    /// round (`baseline_corrections.window_start_ns`), in order.
    pub replay_rezeros: Vec<u64>,
}

impl std::fmt::Debug for ReconstructionModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReconstructionModel")
            .field("kind", &self.regressor.kind())
            .field("vertices", &self.mesh.len())
            .field("markers", &self.marker_vertices.len())
            .field("params", &self.params)
            .field("baseline", &self.baseline)
            .field("expected_rest", &self.expected_rest_pf.is_some())
            .finish()
    }
}

/// The reconstructor stage's arguments.
#[derive(Clone, Debug)]
pub struct ReconstructorArgs {
    /// Its context (its event sink's clock times the rounds).
    pub stage: StageContext,
    /// Sensor and model.
    pub model: ReconstructionModel,
    /// Rounds arrive now (live): latency counts from each round's host time. In a replay
    /// it counts from taking the round up.
    pub live: bool,
    /// Outputs.
    pub out: ReconstructorOutputs,
    /// The live path under real-time scheduling at this `SCHED_FIFO` priority: the stage's
    /// own thread and a pool of its own for the model and the mesh step (spawn the stage
    /// with [`stretchcap_actors::Spawner::supervise_in_thread`]). Refused by the OS, it
    /// runs at normal priority and records why as an error event. `None`: the runtime's
    /// workers and the shared pool, as every other stage.
    pub realtime: Option<u8>,
    /// Between live rounds, warm the live path: from a little before the next round can
    /// come until it is overdue, run the last round's work again every few milliseconds and
    /// throw it away ([`crate::warm_ups`]), so that the round finds its weights in cache. It
    /// changes no output. Off in a replay.
    pub warm: bool,
}

/// Runs the last round's work again and throws it away (see [`crate::warm_ups`]); sent by
/// the stage's own timer, ignored once a newer round came.
#[derive(Clone, Copy, Debug)]
pub struct WarmUp {
    /// The round the warm-up follows.
    pub after_round: u64,
}

/// Re-zero every cell's baseline over the next rounds (the user holds the rest pose); the
/// reply comes when the window is in.
#[derive(Clone, Debug)]
pub struct Rezero {
    /// Who asked (`api`, `viewer`), for the session's event.
    pub by: String,
}

/// Why a re-zero did not happen.
#[derive(Clone, Debug, thiserror::Error)]
pub enum RezeroFailed {
    /// The window's rounds did not allow it.
    #[error("re-zero: {0}")]
    Rezero(#[from] RezeroError),
    /// No reconstructor runs (no model, or the session has not started it yet).
    #[error("re-zero: no live reconstructor is running (is a model configured?)")]
    NotRunning,
    /// The reconstructor could not be reached or stopped before replying.
    #[error("re-zero: the reconstructor did not answer: {0}")]
    NoAnswer(String),
    /// The window's rounds did not come in time (the board is not streaming).
    #[error("re-zero: no rounds came in {waited_s:.0} s (is the board streaming?)")]
    TimedOut {
        /// How long the request waited: the window plus [`REZERO_GRACE_S`].
        waited_s: f64,
    },
}

/// How much longer than its window a re-zero waits for rounds before it gives up.
pub const REZERO_GRACE_S: f64 = 5.0;

/// The reconstructor's answer to a [`Rezero`].
pub type RezeroReply = Result<BaselineCorrection, RezeroFailed>;

/// Where re-zero requests reach a graph's reconstructor: made with the graph's spec, set
/// when the graph spawns it, used by the service and the viewer.
#[derive(Clone, Default)]
pub struct RezeroHandle(Arc<OnceLock<Connected>>);

/// A connected handle: where requests go and how long one waits.
struct Connected {
    to: ReplyRecipient<Rezero, BaselineCorrection, RezeroFailed>,
    wait: std::time::Duration,
}

impl std::fmt::Debug for RezeroHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_tuple("RezeroHandle").field(&self.0.get().map(|c| c.wait)).finish()
    }
}

impl RezeroHandle {
    /// Connects the handle to the running reconstructor (once), whose re-zero window is
    /// `window_s` seconds.
    pub fn connect(&self, to: ActorRef<ReconstructorStage>, window_s: f64) {
        let grace = std::time::Duration::from_secs_f64(REZERO_GRACE_S);
        let wait = std::time::Duration::try_from_secs_f64(window_s.min(3600.0)).map_or(grace, |w| w + grace);
        let _ = self.0.set(Connected { to: to.reply_recipient::<Rezero>(), wait });
    }

    /// Asks for a re-zero and waits for its window, at most the window plus
    /// [`REZERO_GRACE_S`].
    pub async fn rezero(&self, by: &str) -> RezeroReply {
        let c = self.0.get().ok_or(RezeroFailed::NotRunning)?;
        let asked = c.to.ask(Rezero { by: by.to_string() });
        match tokio::time::timeout(c.wait, asked).await {
            Ok(answer) => answer.map_err(|e| match e {
                SendError::HandlerError(e) => e,
                other => RezeroFailed::NoAnswer(other.to_string()),
            }),
            Err(_) => Err(RezeroFailed::TimedOut { waited_s: c.wait.as_secs_f64() }),
        }
    }
}

/// The live reconstructor stage.
pub struct ReconstructorStage {
    args: ReconstructorArgs,
    reconstructor: Reconstructor,
    board_epoch: Option<u32>,
    /// The re-zero collecting rounds: who asked, and where the answer goes (none in a replay).
    rezero: Option<(String, Option<ReplySender<RezeroReply>>)>,
    /// The replay's re-zeros still to come.
    replay_rezeros: std::collections::VecDeque<u64>,
    /// The live path's own pool, if it runs under real-time scheduling.
    pool: Option<rayon::ThreadPool>,
    /// Recent rounds' host times, for the warm-ups' window.
    window: WarmUpWindow,
    /// The last round taken up; a warm-up timer of an older one stops.
    latest_round: Arc<AtomicU64>,
}

impl Actor for ReconstructorStage {
    type Args = ReconstructorArgs;
    type Error = ReconstructError;

    async fn on_start(args: Self::Args, _: ActorRef<Self>) -> Result<Self, Self::Error> {
        args.stage.begin_epoch();
        let m = &args.model;
        let mut reconstructor = Reconstructor::new(m.regressor.clone(), &m.mesh, &m.marker_vertices, m.params)?;
        reconstructor.keep_baseline(m.baseline, m.expected_rest_pf.clone())?;
        if m.baseline.track_drift && !reconstructor.baseline().tracks_drift() {
            args.stage.emit(
                EventKind::Error,
                1,
                "drift tracking is on but the model's card has no rest baseline (train it again): not tracking",
            );
        }
        let replay_rezeros = m.replay_rezeros.iter().copied().collect();
        let pool = args.realtime.and_then(|priority| realtime_pool(&args.stage, priority));
        Ok(ReconstructorStage {
            args,
            reconstructor,
            board_epoch: None,
            rezero: None,
            replay_rezeros,
            pool,
            window: WarmUpWindow::default(),
            latest_round: Arc::new(AtomicU64::new(u64::MAX)),
        })
    }

    async fn on_panic(
        &mut self,
        _: WeakActorRef<Self>,
        err: PanicError,
    ) -> Result<ControlFlow<ActorStopReason>, Self::Error> {
        // The warm start may be half-updated: start the next frame from the rest mesh.
        self.reconstructor.reset();
        Ok(resume_after_panic(&self.args.stage, err))
    }

    async fn on_stop(&mut self, _: WeakActorRef<Self>, reason: ActorStopReason) -> Result<(), Self::Error> {
        self.args.stage.note_stop(&reason);
        Ok(())
    }
}

/// A pool of one thread per core for the live path, its threads under `SCHED_FIFO` at
/// `priority`, and the calling thread (the stage's own) too. A refusal is recorded as an
/// error event; without a pool the stage goes on at normal priority.
fn realtime_pool(stage: &StageContext, priority: u8) -> Option<rayon::ThreadPool> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let refused =
        |why: String| stage.emit(EventKind::Error, 1, format!("the live path runs at normal priority: {why}"));
    let pool = match rayon::ThreadPoolBuilder::new().num_threads(threads).thread_name(|i| format!("live-{i}")).build() {
        Ok(p) => p,
        Err(e) => {
            refused(format!("its thread pool did not start: {e}"));
            return None;
        }
    };
    if let Some(e) = pool.broadcast(|_| make_current_thread_realtime(priority)).into_iter().find_map(Result::err) {
        refused(e.to_string());
        return None;
    }
    match make_current_thread_realtime(priority) {
        Ok(()) => tracing::info!(priority, threads, "the live path runs under SCHED_FIFO"),
        Err(e) => stage.emit(
            EventKind::Error,
            1,
            format!("the reconstructor's own thread runs at normal priority (its pool does not): {e}"),
        ),
    }
    Some(pool)
}

/// `f` in `pool` if there is one, else on the calling thread (and the shared pool).
fn in_pool<T: Send>(pool: Option<&rayon::ThreadPool>, f: impl FnOnce() -> T + Send) -> T {
    match pool {
        Some(p) => p.install(f),
        None => f(),
    }
}

impl ReconstructorStage {
    /// Starts the warm-ups before the round after `last` (a live stage with `warm` on): a
    /// timer task sends [`WarmUp`]s at the window's times until a newer round is taken up.
    /// A warm-up the mailbox has no room for is skipped: rounds come first.
    fn schedule_warm_ups(&mut self, last: &CellFrame, me: WeakActorRef<Self>) {
        self.window.round(last.host_time_ns.0);
        self.latest_round.store(last.round_seq, Ordering::Relaxed);
        let times = self.window.times();
        if times.is_empty() {
            return;
        }
        let (clock, latest, round) =
            (self.args.stage.events().clock().clone(), self.latest_round.clone(), last.round_seq);
        tokio::spawn(async move {
            for at in times {
                tokio::time::sleep(std::time::Duration::from_nanos(at.saturating_sub(clock.now().0))).await;
                let Some(me) = me.upgrade().filter(|_| latest.load(Ordering::Relaxed) == round) else {
                    return;
                };
                if let Err(SendError::ActorNotRunning(_) | SendError::ActorStopped) =
                    me.tell(WarmUp { after_round: round }).try_send()
                {
                    return;
                }
            }
        });
    }

    /// One round through the model and the deformation, timed on the stage's clock, with
    /// the baseline correction's change if the round made one.
    fn reconstruct(
        &mut self,
        c: &CellFrame,
    ) -> Result<(ModelPrediction, ReconstructedMesh, ReconstructionLatency, Option<BaselineChange>), ReconstructError>
    {
        let clock = self.args.stage.events().clock().clone();
        let start = clock.now().0;
        if self.board_epoch.is_some_and(|e| e != c.board_epoch) {
            self.reconstructor.reset();
            self.window.clear();
        }
        self.board_epoch = Some(c.board_epoch);
        if self.replay_rezeros.front() == Some(&c.host_time_ns.0) {
            self.replay_rezeros.pop_front();
            if self.reconstructor.request_rezero().is_ok() {
                self.rezero = Some(("the recording (replayed)".into(), None));
            }
        }
        let (r, pool) = (&mut self.reconstructor, self.pool.as_ref());
        let (markers, change) = heavy(|| in_pool(pool, || r.predict_round(c.host_time_ns.0, &c.cells_pf)))?;
        let predicted = clock.now().0;
        let vertices = heavy(|| in_pool(pool, || r.deform(&markers)))?;
        let done = clock.now().0;
        let from = if self.args.live { c.host_time_ns.0.min(start) } else { start };
        let f32s = |v: &[[f64; 3]]| v.iter().map(|p| p.map(|x| x as f32)).collect::<Vec<_>>();
        Ok((
            ModelPrediction { round_seq: c.round_seq, host_time_ns: c.host_time_ns, markers_mm: f32s(&markers) },
            ReconstructedMesh { round_seq: c.round_seq, host_time_ns: c.host_time_ns, vertices_mm: f32s(&vertices) },
            ReconstructionLatency {
                round_seq: c.round_seq,
                host_time_ns: c.host_time_ns,
                queued_ns: start - from,
                predict_ns: predicted.saturating_sub(start),
                deform_ns: done.saturating_sub(predicted),
                latency_ns: done.saturating_sub(from),
            },
            change,
        ))
    }

    /// Records a change of the baseline correction made at round `c`, and answers the
    /// re-zero it finished, if any.
    fn baseline_changed(&mut self, c: &CellFrame, change: BaselineChange) -> Option<BaselineCorrection> {
        let stage = &self.args.stage;
        match change {
            Ok(u) => {
                let (lo, hi) =
                    u.gains.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), g| (l.min(*g), h.max(*g)));
                let row = BaselineCorrection {
                    round_seq: c.round_seq,
                    host_time_ns: c.host_time_ns,
                    trigger: u.trigger.as_str().into(),
                    window_start_ns: u.window_ns[0],
                    window_end_ns: u.window_ns[1],
                    rounds: u.rounds as u32,
                    gains: u.gains,
                    gain_min: lo,
                    gain_max: hi,
                };
                if u.trigger == BaselineTrigger::Rezero {
                    let by = self.rezero.as_ref().map_or("?", |r| r.0.as_str());
                    stage.emit(
                        EventKind::Request,
                        u.rounds as u64,
                        format!("re-zero asked by {by}: done from {} rounds; gains {lo:.4} to {hi:.4}", u.rounds),
                    );
                    if let Some((_, Some(reply))) = self.rezero.take() {
                        reply.send(Ok(row.clone()));
                    }
                }
                Some(row)
            }
            Err(e) => {
                match self.rezero.take() {
                    Some((by, reply)) => {
                        stage.emit(EventKind::Request, 0, format!("re-zero asked by {by}: refused: {e}"));
                        if let Some(reply) = reply {
                            reply.send(Err(RezeroFailed::Rezero(e)));
                        }
                    }
                    None => stage.emit(EventKind::Error, 1, format!("drift tracking at round {}: {e}", c.round_seq)),
                }
                None
            }
        }
    }
}

impl Message<Rezero> for ReconstructorStage {
    type Reply = DelegatedReply<RezeroReply>;

    async fn handle(&mut self, msg: Rezero, ctx: &mut Context<Self, Self::Reply>) -> Self::Reply {
        let (delegated, reply) = ctx.reply_sender();
        match self.reconstructor.request_rezero() {
            Ok(()) => {
                self.args.stage.emit(
                    EventKind::Request,
                    0,
                    format!(
                        "re-zero asked by {}: collecting {} s of rounds",
                        msg.by,
                        self.reconstructor.baseline().params().window_s
                    ),
                );
                self.rezero = Some((msg.by, reply));
            }
            Err(e) => {
                if let Some(reply) = reply {
                    reply.send(Err(RezeroFailed::Rezero(e)));
                }
            }
        }
        delegated
    }
}

impl Message<Rows<CellFrame>> for ReconstructorStage {
    type Reply = ();

    async fn handle(&mut self, msg: Rows<CellFrame>, ctx: &mut Context<Self, ()>) {
        let (mut predictions, mut meshes, mut latency, mut corrections) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for c in &msg.0 {
            match self.reconstruct(c) {
                Ok((p, m, l, change)) => {
                    predictions.push(p);
                    meshes.push(m);
                    latency.push(l);
                    if let Some(change) = change {
                        corrections.extend(self.baseline_changed(c, change));
                    }
                }
                Err(e) => self.args.stage.emit(
                    EventKind::Error,
                    1,
                    format!("reconstructing round {} (board epoch {}): {e}", c.round_seq, c.board_epoch),
                ),
            }
        }
        self.args.stage.meters().add("reconstructor.meshes", meshes.len() as u64);
        if let Some(last) = msg.0.last().filter(|_| self.args.live && self.args.warm) {
            self.schedule_warm_ups(last, ctx.actor_ref().downgrade());
        }
        fan_out(&self.args.out.predictions, predictions).await;
        fan_out(&self.args.out.meshes, meshes).await;
        fan_out(&self.args.out.latency, latency).await;
        fan_out(&self.args.out.corrections, corrections).await;
    }
}

impl Message<WarmUp> for ReconstructorStage {
    type Reply = ();

    async fn handle(&mut self, msg: WarmUp, _: &mut Context<Self, ()>) {
        if self.latest_round.load(Ordering::Relaxed) != msg.after_round {
            return;
        }
        let (r, pool) = (&mut self.reconstructor, self.pool.as_ref());
        match heavy(|| in_pool(pool, || r.warm())) {
            Ok(true) => self.args.stage.meters().add("reconstructor.warm_ups", 1),
            Ok(false) => {}
            Err(e) => {
                self.args.stage.emit(EventKind::Error, 1, format!("warming after round {}: {e}", msg.after_round))
            }
        }
    }
}

impl Message<Drain> for ReconstructorStage {
    type Reply = ();

    async fn handle(&mut self, _: Drain, _: &mut Context<Self, ()>) {}
}
