//! The recorder: one actor per stream, writing rows through the session store.

use std::ops::ControlFlow;
use std::sync::Arc;
use std::time::Duration;

use kameo::actor::{Actor, ActorRef, WeakActorRef};
use kameo::error::{ActorStopReason, PanicError};
use kameo::message::{Context, Message};
use stretchcap_schemas::StreamRecord;
use stretchcap_schemas::streams::EventKind;
use stretchcap_sessions::{Session, SessionError, StreamStats, StreamWriter};
use tokio::task::JoinHandle;

use crate::error::SpineError;
use crate::messages::{CloseStream, Drain, Rows};
use crate::stage::{StageContext, restart_in_place};

/// How often, and how far apart, a restarted recorder tries to take over its stream while
/// its previous incarnation releases it (5 s in all).
const REOPEN_ATTEMPTS: u32 = 1_000;
const REOPEN_PAUSE: Duration = Duration::from_millis(5);

/// The recorder's arguments (cloned on every restart).
pub struct RecorderArgs<R: StreamRecord> {
    /// The session to write into.
    pub session: Arc<Session>,
    /// The stage's context.
    pub stage: StageContext,
    /// The stream: `R::STREAM`, or another of its kind (a further board's).
    pub stream: String,
    _rows: std::marker::PhantomData<fn() -> R>,
}

impl<R: StreamRecord> RecorderArgs<R> {
    /// Arguments for recording stream `R` into `session`.
    pub fn new(session: Arc<Session>, stage: StageContext) -> Self {
        Self::named(session, stage, R::STREAM)
    }

    /// Arguments for recording the stream `stream` of kind `R` into `session`.
    pub fn named(session: Arc<Session>, stage: StageContext, stream: &str) -> Self {
        RecorderArgs { session, stage, stream: stream.to_string(), _rows: std::marker::PhantomData }
    }
}

impl<R: StreamRecord> Clone for RecorderArgs<R> {
    fn clone(&self) -> Self {
        RecorderArgs::named(self.session.clone(), self.stage.clone(), &self.stream)
    }
}

/// Writes every row it receives into stream `R` of the session, flushing on the session's
/// policy (rows or time, the clock's time; a ticker checks the interval while idle).
pub struct Recorder<R: StreamRecord> {
    args: RecorderArgs<R>,
    stage: StageContext,
    writer: Option<StreamWriter<R>>,
    ticker: Option<JoinHandle<()>>,
    /// `STAGE.durable_rows`, `STAGE.pending_rows` and `STAGE.lost_rows`, made once.
    meter_names: (String, String, String),
    /// Rows lost and not yet in a `drop` event, and when the last one was sent.
    unreported_lost: (u64, Option<stretchcap_schemas::HostTimeNs>),
    /// Whether the stage's status shows a write error (cleared once a flush goes through).
    showing_error: bool,
}

/// At most one `drop` event a second for rows lost to a failing disk, ns.
const LOST_REPORT_NS: u64 = 1_000_000_000;

/// The ticker's message: check whether the flush interval has passed.
#[derive(Debug, Clone, Copy)]
pub struct Tick;

impl<R: StreamRecord> Recorder<R> {
    fn writer(&mut self) -> Result<&mut StreamWriter<R>, SpineError> {
        self.writer.as_mut().ok_or_else(|| SpineError::Start {
            stage: self.stage.name().to_string(),
            detail: "the stream writer is closed".into(),
        })
    }

    /// Flushes and closes the stream (compacting its WAL); idempotent.
    fn close_writer(&mut self) -> Result<Option<StreamStats>, SessionError> {
        match self.writer.take() {
            Some(w) => w.close().map(Some),
            None => Ok(None),
        }
    }

    fn report_error(&mut self, e: &SessionError) {
        let why = e.to_string();
        tracing::error!(stage = self.stage.name(), error = %why, "recorder write failed");
        self.stage.emit(EventKind::Error, 1, why.clone());
        self.stage.registry().update(self.stage.name(), |s| s.write_error = Some(why));
        self.showing_error = true;
    }

    /// Publishes the writer's counts: `STAGE.durable_rows` and `STAGE.pending_rows` (gauges:
    /// what a crash now would keep, and what it would lose), rows lost to a failing disk
    /// (the counter `STAGE.lost_rows`, and `drop` events), and the write error cleared once
    /// a flush goes through. Called on every tick (half the flush interval) and whenever a
    /// message flushed or lost rows, not on every message: the gauges are read by people and
    /// scrapers, and the rows path stays free of a lock per batch.
    fn publish(&mut self, lost_before: u64) {
        let Some(w) = self.writer.as_ref() else { return };
        let stats = w.stats();
        let (pending, failing) = (w.pending_rows(), w.failing());
        let name = self.stage.name();
        self.stage.meters().set(&self.meter_names.0, stats.durable_rows as f64);
        self.stage.meters().set(&self.meter_names.1, pending as f64);
        if stats.lost_rows > lost_before {
            // Counted at once; reported as one event per second at most (a full buffer
            // loses rows on every message, and the events stream is written by a recorder
            // on the same failing disk).
            let lost = stats.lost_rows - lost_before;
            self.stage.meters().add(&self.meter_names.2, lost);
            let now = self.stage.events().clock().now();
            self.unreported_lost.0 += lost;
            if self.unreported_lost.1.is_none_or(|t| now.saturating_since(t) >= LOST_REPORT_NS) {
                let n = self.unreported_lost.0;
                self.stage.emit(EventKind::Drop, n, "rows lost: the buffer for a failing disk is full");
                self.unreported_lost = (0, Some(now));
            }
        }
        if self.showing_error && !failing {
            self.stage.registry().update(name, |s| s.write_error = None);
            self.showing_error = false;
        }
    }

    fn lost_rows(&self) -> u64 {
        self.writer.as_ref().map_or(0, |w| w.stats().lost_rows)
    }

    fn durable_rows(&self) -> u64 {
        self.writer.as_ref().map_or(0, |w| w.stats().durable_rows)
    }
}

async fn open_writer<R: StreamRecord>(args: &RecorderArgs<R>) -> Result<StreamWriter<R>, SpineError> {
    let mut attempts = 0;
    loop {
        match args.session.named_writer::<R>(&args.stream) {
            Ok(w) => return Ok(w),
            // The previous incarnation may still be shutting down.
            Err(SessionError::Busy { .. }) if attempts < REOPEN_ATTEMPTS => {
                attempts += 1;
                tokio::time::sleep(REOPEN_PAUSE).await;
            }
            Err(e) => return Err(e.into()),
        }
    }
}

impl<R: StreamRecord> Actor for Recorder<R> {
    type Args = RecorderArgs<R>;
    type Error = SpineError;

    fn name() -> &'static str {
        "Recorder"
    }

    async fn on_start(args: Self::Args, actor_ref: ActorRef<Self>) -> Result<Self, Self::Error> {
        args.stage.begin_epoch();
        let writer = open_writer(&args).await?;
        let period = Duration::from_nanos((args.session.policy().interval_ns() / 2).max(1_000_000));
        let weak = actor_ref.downgrade();
        let ticker = tokio::spawn(async move {
            let mut interval = tokio::time::interval(period);
            interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
            loop {
                interval.tick().await;
                let Some(me) = weak.upgrade() else { break };
                if me.tell(Tick).try_send().is_err() && !me.is_alive() {
                    break;
                }
            }
        });
        let name = args.stage.name();
        let meter_names = (format!("{name}.durable_rows"), format!("{name}.pending_rows"), format!("{name}.lost_rows"));
        Ok(Recorder {
            stage: args.stage.clone(),
            args,
            writer: Some(writer),
            ticker: Some(ticker),
            meter_names,
            unreported_lost: (0, None),
            showing_error: false,
        })
    }

    async fn on_panic(
        &mut self,
        actor_ref: WeakActorRef<Self>,
        err: PanicError,
    ) -> Result<ControlFlow<ActorStopReason>, Self::Error> {
        // Make what was accepted durable before the restart; the fresh writer's open
        // compacts this WAL.
        drop(self.writer.take());
        if let Some(t) = self.ticker.take() {
            t.abort();
        }
        let args = self.args.clone();
        let stage = self.stage.clone();
        restart_in_place(self, args, &stage, actor_ref, err).await
    }

    async fn on_stop(&mut self, _actor_ref: WeakActorRef<Self>, reason: ActorStopReason) -> Result<(), Self::Error> {
        if let Some(t) = self.ticker.take() {
            t.abort();
        }
        if let Err(e) = self.close_writer() {
            self.report_error(&e);
        }
        if self.unreported_lost.0 > 0 {
            let n = self.unreported_lost.0;
            self.stage.emit(EventKind::Drop, n, "rows lost: the buffer for a failing disk is full");
        }
        self.stage.note_stop(&reason);
        Ok(())
    }
}

impl<R: StreamRecord> Message<Rows<R>> for Recorder<R> {
    type Reply = ();

    async fn handle(&mut self, Rows(rows): Rows<R>, _ctx: &mut Context<Self, Self::Reply>) {
        let now = self.stage.events().clock().now();
        let n = rows.len();
        let (lost_before, durable_before) = (self.lost_rows(), self.durable_rows());
        let mut first_error = None;
        match self.writer() {
            // Every row is offered even after a failed flush: the writer keeps it (or counts
            // it lost) and retries on its own backoff.
            Ok(w) => {
                for row in rows {
                    if let Err(e) = w.append(row, now) {
                        first_error.get_or_insert(e);
                    }
                }
            }
            Err(_) => {
                self.stage.emit(EventKind::Drop, n as u64, "rows after the stream was closed");
                return;
            }
        }
        let failed = first_error.is_some();
        if let Some(e) = first_error {
            self.report_error(&e);
        }
        if failed || self.lost_rows() != lost_before || self.durable_rows() != durable_before {
            self.publish(lost_before);
        }
    }
}

impl<R: StreamRecord> Message<Tick> for Recorder<R> {
    type Reply = ();

    async fn handle(&mut self, _: Tick, _ctx: &mut Context<Self, Self::Reply>) {
        let now = self.stage.events().clock().now();
        let lost_before = self.lost_rows();
        match self.writer.as_mut().map(|w| w.tick(now)) {
            Some(Err(e)) => self.report_error(&e),
            Some(Ok(_)) => {}
            None => return,
        }
        self.publish(lost_before);
    }
}

impl<R: StreamRecord> Message<Drain> for Recorder<R> {
    type Reply = ();

    /// Flushes everything received so far.
    async fn handle(&mut self, _: Drain, _ctx: &mut Context<Self, Self::Reply>) {
        let lost_before = self.lost_rows();
        if let Some(Err(e)) = self.writer.as_mut().map(|w| w.flush()) {
            self.report_error(&e);
        }
        self.publish(lost_before);
    }
}

impl<R: StreamRecord> Message<CloseStream> for Recorder<R> {
    type Reply = ();

    /// Flushes, compacts and closes the stream; rows arriving later are refused as errors.
    async fn handle(&mut self, _: CloseStream, _ctx: &mut Context<Self, Self::Reply>) {
        if let Err(e) = self.close_writer() {
            self.report_error(&e);
        }
    }
}
