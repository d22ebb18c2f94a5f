//! Actor tests of the spine: supervision with epochs, no lost messages, counted full queues.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use kameo::actor::{Actor, ActorRef, WeakActorRef};
use std::ops::ControlFlow;

use kameo::error::{ActorStopReason, PanicError};
use kameo::message::{Context, Message};
use stretchcap_actors::{Drain, Edge, Rows, Spawner, StageContext, StageState, SystemClock, restart_in_place};
use stretchcap_schemas::streams::{EventKind, MocapFrame, PipelineEvent};
use stretchcap_schemas::{FrameIndex, HostTimeNs};
use stretchcap_sessions::{Anchors, Session, StreamReader};
use stretchcap_settings::SessionConfig;

fn ok<T, E: std::fmt::Display>(r: Result<T, E>) -> T {
    match r {
        Ok(v) => v,
        Err(e) => panic!("{e}"),
    }
}

fn config(stages: &str) -> Arc<SessionConfig> {
    let text = format!("[session]\nname = \"t\"\noutput_dir = \"out\"\n[flush]\ninterval_ms = 20\n{stages}");
    Arc::new(ok(stretchcap_settings::parse_str(&text, std::path::Path::new("test.toml"))))
}

fn frame(i: u64) -> MocapFrame {
    MocapFrame {
        frame: FrameIndex(i),
        mocap_time_s: i as f64,
        transmit_time_s: i as f64,
        host_time_ns: HostTimeNs(i),
        markers: vec![],
    }
}

/// A stage that forwards frames, optionally slowly, optionally panicking once after
/// forwarding a given frame, or always panicking.
#[derive(Clone)]
struct Relay {
    stage: StageContext,
    out: Edge<Rows<MocapFrame>>,
    panic_after: Option<u64>,
    panicked: Arc<AtomicBool>,
    always_panic: bool,
    delay: Duration,
}

impl Actor for Relay {
    type Args = Relay;
    type Error = kameo::error::Infallible;

    async fn on_start(args: Self::Args, _: ActorRef<Self>) -> Result<Self, Self::Error> {
        args.stage.begin_epoch();
        Ok(args)
    }

    async fn on_panic(
        &mut self,
        actor_ref: WeakActorRef<Self>,
        err: PanicError,
    ) -> Result<ControlFlow<ActorStopReason>, Self::Error> {
        let args = self.clone();
        let stage = self.stage.clone();
        restart_in_place(self, args, &stage, actor_ref, err).await
    }

    async fn on_stop(&mut self, _: WeakActorRef<Self>, reason: ActorStopReason) -> Result<(), Self::Error> {
        self.stage.note_stop(&reason);
        Ok(())
    }
}

impl Message<Rows<MocapFrame>> for Relay {
    type Reply = ();

    async fn handle(&mut self, rows: Rows<MocapFrame>, _: &mut Context<Self, ()>) {
        if self.always_panic {
            panic!("this stage always fails");
        }
        if !self.delay.is_zero() {
            tokio::time::sleep(self.delay).await;
        }
        let last = rows.0.last().map(|f| f.frame.0);
        let _ = self.out.send(rows).await;
        if last == self.panic_after && !self.panicked.swap(true, Ordering::SeqCst) {
            panic!("injected fault after frame {last:?}");
        }
    }
}

impl Message<Drain> for Relay {
    type Reply = ();
    async fn handle(&mut self, _: Drain, _: &mut Context<Self, ()>) {}
}

struct Graph {
    spawner: Spawner,
    session: Arc<Session>,
    input: Edge<Rows<MocapFrame>>,
    _tmp: tempfile::TempDir,
}

async fn graph(stages: &str, relay: impl FnOnce(StageContext, Edge<Rows<MocapFrame>>) -> Relay) -> Graph {
    let tmp = ok(tempfile::tempdir());
    let cfg = config(stages);
    let session = ok(Session::create(
        &tmp.path().join("s"),
        cfg.to_json(),
        Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 },
        stretchcap_actors::flush_policy(cfg.flush),
    ));
    let spawner = Spawner::new(cfg, SystemClock::shared());
    spawner.record_events(&session).await;
    let recorder = spawner.recorder::<MocapFrame>(&session).await;
    let to_recorder = spawner.edge("synchronizer->recorder", "recorder", &recorder);
    let args = relay(spawner.stage_context("synchronizer"), to_recorder);
    let relay_ref = spawner.supervise::<Relay>("synchronizer", args).await;
    let input = spawner.edge("test->synchronizer", "synchronizer", &relay_ref);
    Graph { spawner, session, input, _tmp: tmp }
}

fn relay_with(
    panic_after: Option<u64>,
    always_panic: bool,
    delay: Duration,
) -> impl FnOnce(StageContext, Edge<Rows<MocapFrame>>) -> Relay {
    move |stage, out| Relay { stage, out, panic_after, panicked: Arc::default(), always_panic, delay }
}

async fn finish(g: Graph) -> (Vec<MocapFrame>, Vec<PipelineEvent>, serde_json::Value) {
    let status = g.spawner.shutdown().await;
    ok(g.session.close(status.clone()));
    let dir = g.session.dir().to_path_buf();
    drop(g.session);
    let frames = ok(ok(StreamReader::<MocapFrame>::open(&dir)).read_all());
    let events = ok(ok(StreamReader::<PipelineEvent>::open(&dir)).read_all());
    (frames, events, status)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn panicking_stage_restarts_with_an_epoch_event_and_loses_nothing_queued() {
    let g = graph("", relay_with(Some(50), false, Duration::ZERO)).await;
    for i in 0..100 {
        ok(g.input.send(Rows(vec![frame(i)])).await);
    }
    let registry = g.spawner.registry().clone();
    let (frames, events, status) = finish(g).await;
    assert_eq!(frames, (0..100).map(frame).collect::<Vec<_>>(), "every message arrives, in order");
    let sync: Vec<_> = events.iter().filter(|e| e.stage == "synchronizer").map(|e| (e.kind, e.epoch)).collect();
    assert_eq!(sync, vec![(EventKind::Start, 0), (EventKind::Error, 0), (EventKind::Restart, 1)]);
    assert!(events.iter().any(|e| e.stage == "recorder.mocap_frames" && e.kind == EventKind::Start));
    assert_eq!(registry.snapshot()["synchronizer"].epoch, 1);
    assert_eq!(status["clean"], true);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stage_past_its_restart_limit_is_failed_and_recorded() {
    let stages = "[stages.synchronizer]\nmax_restarts = 2\nrestart_window_ms = 60000\n";
    let g = graph(stages, relay_with(None, true, Duration::ZERO)).await;
    for i in 0..3 {
        ok(g.input.send(Rows(vec![frame(i)])).await);
    }
    let registry = g.spawner.registry().clone();
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    while registry.snapshot().get("synchronizer").map(|s| s.state) != Some(StageState::Failed) {
        assert!(tokio::time::Instant::now() < deadline, "never marked failed: {:?}", registry.snapshot());
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let (_, events, status) = finish(g).await;
    let sync: Vec<_> = events.iter().filter(|e| e.stage == "synchronizer").map(|e| e.kind).collect();
    use EventKind::{Error, Restart, Start, Stop};
    assert_eq!(sync, vec![Start, Error, Restart, Error, Restart, Error, Stop]);
    assert_eq!(status["clean"], false);
    assert_eq!(status["stages"]["synchronizer"]["state"], "failed");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn full_mailbox_drops_are_counted_and_recorded() {
    let stages = "[stages.synchronizer]\nmailbox = 2\non_full = \"drop_newest\"\n";
    let g = graph(stages, relay_with(None, false, Duration::from_millis(20))).await;
    for i in 0..30 {
        ok(g.input.send(Rows(vec![frame(i)])).await);
    }
    let dropped = g.input.stats().dropped();
    let sent = g.input.stats().sent();
    assert_eq!(sent + dropped, 30);
    assert!(dropped > 0, "a slow stage with a 2-slot mailbox must drop");
    g.input.report();
    let (frames, events, _) = finish(g).await;
    assert_eq!(frames.len() as u64, sent, "what was accepted arrives");
    let recorded: u64 =
        events.iter().filter(|e| e.stage == "test->synchronizer" && e.kind == EventKind::Drop).map(|e| e.count).sum();
    assert_eq!(recorded, dropped, "every drop is in pipeline_events");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn full_mailbox_backpressure_is_counted_and_loses_nothing() {
    let stages = "[stages.synchronizer]\nmailbox = 2\non_full = \"block\"\n";
    let g = graph(stages, relay_with(None, false, Duration::from_millis(5))).await;
    for i in 0..30 {
        ok(g.input.send(Rows(vec![frame(i)])).await);
    }
    let waits = g.input.stats().waits();
    assert!(waits > 0);
    assert_eq!(g.input.stats().sent(), 30);
    g.input.report();
    let (frames, events, _) = finish(g).await;
    assert_eq!(frames, (0..30).map(frame).collect::<Vec<_>>());
    let recorded: u64 = events
        .iter()
        .filter(|e| e.stage == "test->synchronizer" && e.kind == EventKind::Backpressure)
        .map(|e| e.count)
        .sum();
    assert_eq!(recorded, waits);
}
