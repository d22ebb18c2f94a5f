//! A rig of two boards and one mocap through one acquisition graph: each board's streams
//! (`KIND` for the first, `KIND.board1` for the second) are exactly what a graph of that
//! board alone makes from the same bytes and the same mocap.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use stretchcap_actors::{Pace, Spawner, SystemClock};
use stretchcap_emulators::record::record_world;
use stretchcap_emulators::shipped::load_scenario;
use stretchcap_schemas::streams::{
    BoardReading, CellFrame, ClockEstimate, RawDatagram, RawSerialChunk, SyncQuality, SyncedFrame,
};
use stretchcap_schemas::{StreamRecord, board_stream};
use stretchcap_sessions::{Anchors, FlushPolicy, Session, StreamReader};
use stretchcap_sim::{Scenario, World, WorldParams};
use stretchcap_stages::graph::{AcquisitionGraph, BoardSpec, GraphSpec};
use stretchcap_stages::replay_source::{read_raw, read_raw_rig, replay_rig};

/// A simulated take of the wrist sheet (seed `seed`), its raw streams.
fn take(dir: &Path, seed: u64) -> (Vec<RawSerialChunk>, Vec<RawDatagram>) {
    let l = load_scenario("wrist", None).unwrap();
    let s = Scenario::new(l.spec.clone(), &l.layout, l.mesh.clone(), seed, 6.0).unwrap();
    let session = Session::create(
        &dir.join(format!("sim-{seed}")),
        serde_json::json!({}),
        Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 },
        FlushPolicy::default(),
    )
    .unwrap();
    record_world(World::new(s, &l.layout, WorldParams::default(), seed), &session, "127.0.0.1:1511", |_| {}).unwrap();
    session.close(serde_json::json!({})).unwrap();
    read_raw(session.dir()).unwrap()
}

/// Replays `serial` (one list per board) and `natnet` through a graph of that many boards
/// into a new session at `out`.
async fn replay(out: PathBuf, serial: Vec<Vec<RawSerialChunk>>, natnet: Vec<RawDatagram>) -> PathBuf {
    let l = load_scenario("wrist", None).unwrap();
    let (params, sensor) = (WorldParams::default(), &l.spec.sensor);
    let board = BoardSpec::of_layout(&l.layout, params.board.ne555, sensor.epsilon_r, sensor.dielectric_mm);
    let spec = GraphSpec {
        more_boards: vec![board; serial.len() - 1],
        ..GraphSpec::replay(&l.layout, params.board.ne555, sensor.epsilon_r, sensor.dielectric_mm, params.natnet)
    };
    let config = Arc::new(stretchcap_settings::SessionConfig::new("rig", &out));
    let session = Session::create(
        &out,
        serde_json::json!({}),
        Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 },
        stretchcap_actors::flush_policy(config.flush),
    )
    .unwrap();
    let graph = AcquisitionGraph::spawn(Spawner::new(config, SystemClock::shared()), &session, spec).await;
    let chunks: Vec<u64> = serial.iter().map(|b| b.len() as u64).collect();
    let stats = replay_rig(serial, natnet, graph.serial_batch_inputs(), graph.datagram_batch_input(), Pace::Max).await;
    assert_eq!(stats.serial_chunks, chunks.iter().sum::<u64>());
    session.close(graph.shutdown().await).unwrap();
    out
}

fn rows<R: StreamRecord>(session: &Path, board: usize) -> Vec<R> {
    StreamReader::<R>::open_named(session, &board_stream(R::STREAM, board)).unwrap().read_all().unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn each_board_of_a_rig_records_what_it_would_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let (first, natnet) = take(tmp.path(), 11);
    let (second, _) = take(tmp.path(), 12);
    let rig = replay(tmp.path().join("rig"), vec![first.clone(), second.clone()], natnet.clone()).await;
    let alone = [
        replay(tmp.path().join("alone-0"), vec![first.clone()], natnet.clone()).await,
        replay(tmp.path().join("alone-1"), vec![second.clone()], natnet.clone()).await,
    ];
    for (board, alone) in alone.iter().enumerate() {
        let cells = rows::<CellFrame>(&rig, board);
        assert!(cells.len() > 30, "board {board}: {} rounds", cells.len());
        assert_eq!(cells, rows::<CellFrame>(alone, 0), "board {board}: cell frames");
        assert_eq!(rows::<BoardReading>(&rig, board), rows::<BoardReading>(alone, 0), "board {board}: readings");
        assert_eq!(rows::<RawSerialChunk>(&rig, board), rows::<RawSerialChunk>(alone, 0), "board {board}: raw");
        let synced = rows::<SyncedFrame>(&rig, board);
        let good = synced.iter().filter(|f| f.quality == SyncQuality::Good).count();
        let qualities: Vec<SyncQuality> = synced.iter().map(|f| f.quality).collect();
        assert!(good >= 15, "board {board}: {good} of {} rounds good: {qualities:?}", synced.len());
        assert_eq!(synced, rows::<SyncedFrame>(alone, 0), "board {board}: synchronized frames");
        assert_eq!(rows::<ClockEstimate>(&rig, board), rows::<ClockEstimate>(alone, 0), "board {board}: clocks");
    }
    // The two boards' takes differ, so the streams above were not one stream read twice.
    assert_ne!(rows::<CellFrame>(&rig, 0), rows::<CellFrame>(&rig, 1));
    let (serial, datagrams) = read_raw_rig(&rig).unwrap();
    assert_eq!(serial, [first, second]);
    assert_eq!(datagrams.len(), natnet.len());
    let names: Vec<String> = stretchcap_sessions::inspect(&rig).unwrap().streams.into_iter().map(|s| s.name).collect();
    for kind in ["raw_serial", "board_readings", "cell_frames", "synced_frames", "clock_estimates"] {
        assert!(names.contains(&board_stream(kind, 1)), "{kind}: {names:?}");
    }
    assert!(!names.iter().any(|n| n.contains("board2")), "{names:?}");
}
