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
    _rows: std::marker::PhantomData<fn() -> R>,
}

impl<R: StreamRecord> RecorderArgs<R> {
    /// Arguments for recording stream `R` into `session`.
    pub fn new(session: Arc<Session>, stage: StageContext) -> Self {
        RecorderArgs { session, stage, _rows: std::marker::PhantomData }
    }
}

impl<R: StreamRecord> Clone for RecorderArgs<R> {
    fn clone(&self) -> Self {
        RecorderArgs::new(self.session.clone(), self.stage.clone())
    }
}

/// Writes every row it receives into stream `R` of the session, flushing on the session's
/// policy (rows or time, the clock's time; a ticker checks the interval while idle).
pub struct Recorder<R: StreamRecord> {
    args: RecorderArgs<R>,
    stage: StageContext,
    writer: Option<StreamWriter<R>>,
    ticker: Option<JoinHandle<()>>,
}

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

    fn report_error(&self, e: &SessionError) {
        tracing::error!(stage = self.stage.name(), error = %e, "recorder write failed");
        self.stage.emit(EventKind::Error, 1, e.to_string());
    }
}

async fn open_writer<R: StreamRecord>(args: &RecorderArgs<R>) -> Result<StreamWriter<R>, SpineError> {
    let mut attempts = 0;
    loop {
        match args.session.writer::<R>() {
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
        Ok(Recorder { stage: args.stage.clone(), args, writer: Some(writer), ticker: Some(ticker) })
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
        self.stage.note_stop(&reason);
        Ok(())
    }
}

impl<R: StreamRecord> Message<Rows<R>> for Recorder<R> {
    type Reply = ();

    async fn handle(&mut self, Rows(rows): Rows<R>, _ctx: &mut Context<Self, Self::Reply>) {
        let now = self.stage.events().clock().now();
        let n = rows.len();
        let result = match self.writer() {
            Ok(w) => rows.into_iter().try_for_each(|row| w.append(row, now).map(|_| ())),
            Err(_) => {
                self.stage.emit(EventKind::Drop, n as u64, "rows after the stream was closed");
                return;
            }
        };
        if let Err(e) = result {
            self.report_error(&e);
        }
    }
}

impl<R: StreamRecord> Message<Tick> for Recorder<R> {
    type Reply = ();

    async fn handle(&mut self, _: Tick, _ctx: &mut Context<Self, Self::Reply>) {
        let now = self.stage.events().clock().now();
        if let Some(Err(e)) = self.writer.as_mut().map(|w| w.tick(now)) {
            self.report_error(&e);
        }
    }
}

impl<R: StreamRecord> Message<Drain> for Recorder<R> {
    type Reply = ();

    /// Flushes everything received so far.
    async fn handle(&mut self, _: Drain, _ctx: &mut Context<Self, Self::Reply>) {
        if let Some(Err(e)) = self.writer.as_mut().map(|w| w.flush()) {
            self.report_error(&e);
        }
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
