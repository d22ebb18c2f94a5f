//! A panicking synchronizer resumes and loses nothing: the same input with a panic in the
//! middle gives exactly the synchronized frames of a run without one.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::sync::Arc;

use stretchcap_acquire::{RoundAssembler, RoundOutput};
use stretchcap_actors::{Edge, Rows, Spawner, SystemClock};
use stretchcap_emulators::shipped::load_scenario;
use stretchcap_protocol::board::{BoardDecoder, Decoded};
use stretchcap_protocol::natnet::{Packet, decode_packet};
use stretchcap_schemas::HostTimeNs;
use stretchcap_schemas::streams::{
    BoardReading, CellFrame, ClockEstimate, EventKind, MocapFrame, PipelineEvent, SyncedFrame,
};
use stretchcap_sensor::Readout;
use stretchcap_sessions::{Anchors, Session, StreamReader};
use stretchcap_sim::{Scenario, World, WorldEvent, WorldParams};
use stretchcap_stages::mocap::mocap_frame;
use stretchcap_stages::synchronizer::{InjectPanic, SyncOutputs, Synchronizer, SynchronizerArgs, WAIT_FOR_THE_END};

enum Input {
    Readings(Vec<BoardReading>),
    Cells(Vec<CellFrame>),
    Mocap(MocapFrame),
}

fn inputs() -> Vec<Input> {
    let l = load_scenario("wrist", None).unwrap();
    let s = Scenario::new(l.spec.clone(), &l.layout, l.mesh.clone(), 4, 8.0).unwrap();
    let params = WorldParams::default();
    let world = World::new(s, &l.layout, params.clone(), 4);
    let rest = world.physics().rest_pf().to_vec();
    let mut asm = RoundAssembler::new(&Readout::for_layout(&l.layout), params.board.ne555, rest).unwrap();
    let mut decoder = BoardDecoder::default();
    let mut out = Vec::new();
    for e in world {
        match e {
            WorldEvent::Serial { host_time_ns, bytes, .. } => {
                for d in decoder.push(&bytes) {
                    let Decoded::Frame(f) = d else { continue };
                    for o in asm.push(&f, host_time_ns) {
                        match o {
                            RoundOutput::Readings(r) => out.push(Input::Readings(r)),
                            RoundOutput::Cells(c) => out.push(Input::Cells(vec![c])),
                            _ => {}
                        }
                    }
                }
            }
            WorldEvent::Natnet { host_time_ns, bytes, .. } => {
                let Packet::Frame(f) = decode_packet(&bytes, params.natnet).unwrap() else { panic!() };
                out.push(Input::Mocap(mocap_frame(
                    &f,
                    stretchcap_sim::mocap::CLOCK_FREQUENCY_HZ,
                    HostTimeNs(host_time_ns),
                )));
            }
            _ => {}
        }
    }
    out
}

/// Runs `inputs` through a synchronizer; returns what it recorded.
async fn run(inputs: &[Input], panic_at: Option<usize>) -> (Vec<SyncedFrame>, Vec<PipelineEvent>) {
    let (synced, events, _) = run_watching(inputs, panic_at, WAIT_FOR_THE_END).await;
    (synced, events)
}

/// Runs `inputs` through a synchronizer; returns what it recorded and the largest mocap
/// backlog its meters showed (read every 100 inputs).
/// `wait_ns`: [`WAIT_FOR_THE_END`] as a replay runs it, or a live graph's patience with a stalled mocap.
async fn run_watching(
    inputs: &[Input],
    panic_at: Option<usize>,
    wait_ns: u64,
) -> (Vec<SyncedFrame>, Vec<PipelineEvent>, f64) {
    let tmp = tempfile::tempdir().unwrap();
    let text = "[session]\nname = \"t\"\noutput_dir = \"out\"\n";
    let cfg = Arc::new(stretchcap_settings::parse_str(text, std::path::Path::new("t.toml")).unwrap());
    let session = Session::create(
        &tmp.path().join("s"),
        cfg.to_json(),
        Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 },
        stretchcap_actors::flush_policy(cfg.flush),
    )
    .unwrap();
    let spawner = Spawner::new(cfg, SystemClock::shared());
    spawner.record_events(&session).await;
    let synced = spawner.recorder::<SyncedFrame>(&session).await;
    let clocks = spawner.recorder::<ClockEstimate>(&session).await;
    let sync = spawner
        .supervise::<Synchronizer>(
            "synchronizer",
            SynchronizerArgs {
                warm: None,
                stage: spawner.stage_context("synchronizer"),
                wait_ns,
                margin_ns: 100_000_000,
                expect_mocap: true,
                out: SyncOutputs {
                    synced: vec![spawner.edge("sync->synced", "recorder", &synced)],
                    clocks: spawner.edge("sync->clocks", "recorder", &clocks),
                },
            },
        )
        .await;
    let readings: Edge<Rows<BoardReading>> = spawner.edge("in->readings", "synchronizer", &sync);
    let cells: Edge<Rows<CellFrame>> = spawner.edge("in->cells", "synchronizer", &sync);
    let mocap: Edge<Rows<MocapFrame>> = spawner.edge("in->mocap", "synchronizer", &sync);
    let fault: Edge<InjectPanic> = spawner.edge("in->fault", "synchronizer", &sync);
    let mut most_backlog: f64 = 0.0;
    for (i, input) in inputs.iter().enumerate() {
        if Some(i) == panic_at {
            fault.send(InjectPanic).await.unwrap();
        }
        match input {
            Input::Readings(r) => readings.send(Rows(r.clone())).await.unwrap(),
            Input::Cells(c) => cells.send(Rows(c.clone())).await.unwrap(),
            Input::Mocap(m) => mocap.send(Rows(vec![m.clone()])).await.unwrap(),
        }
        if i % 100 == 0 {
            let backlog = spawner.events().meters().get("sync.mocap_backlog").unwrap_or(0.0);
            most_backlog = most_backlog.max(backlog);
        }
    }
    let status = spawner.shutdown().await;
    session.close(status).unwrap();
    let dir = session.dir().to_path_buf();
    drop(session);
    (
        StreamReader::<SyncedFrame>::open(&dir).unwrap().read_all().unwrap(),
        StreamReader::<PipelineEvent>::open(&dir).unwrap().read_all().unwrap(),
        most_backlog,
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_panicking_synchronizer_resumes_and_loses_nothing() {
    let inputs = inputs();
    let (clean, _) = run(&inputs, None).await;
    let (faulted, events) = run(&inputs, Some(inputs.len() / 2)).await;
    assert!(clean.len() > 50, "{} synchronized frames", clean.len());
    assert_eq!(faulted, clean, "the panic lost or changed synchronized frames");
    assert!(
        events
            .iter()
            .any(|e| e.stage == "synchronizer" && e.kind == EventKind::Error && e.detail.contains("injected fault"))
    );
    assert!(events.iter().any(|e| e.stage == "synchronizer" && e.kind == EventKind::Restart && e.epoch == 1));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_the_board_unplugged_the_mocap_backlog_stays_within_its_bound() {
    // Only mocap: the take's 8 s of frames four times over, 32 s of host time, no round.
    let frames: Vec<MocapFrame> =
        inputs().into_iter().filter_map(|i| if let Input::Mocap(m) = i { Some(m) } else { None }).collect();
    let span = frames.last().unwrap().host_time_ns.0 - frames[0].host_time_ns.0 + 4_000_000;
    let mut only_mocap = Vec::new();
    for k in 0..4u64 {
        for f in &frames {
            let mut f = f.clone();
            f.host_time_ns = HostTimeNs(f.host_time_ns.0 + k * span);
            only_mocap.push(Input::Mocap(f));
        }
    }
    let per_s = frames.len() as f64 / (span as f64 * 1e-9);
    // Live (a finite wait): a replay holds every frame until its rounds come.
    let (synced, _, most) = run_watching(&only_mocap, None, 2_000_000_000).await;
    assert!(synced.is_empty());
    let bound = per_s * (stretchcap_stages::synchronizer::MOCAP_BACKLOG_NS as f64 * 1e-9 + 1.0);
    eprintln!(
        "mocap only for {:.0} s at {per_s:.0} Hz: at most {most} frames held (bound {bound:.0})",
        4.0 * span as f64 * 1e-9
    );
    assert!(most > 0.0 && most <= bound, "{most} mocap frames held without a round");
    assert!((only_mocap.len() as f64) > 2.0 * bound);
}
