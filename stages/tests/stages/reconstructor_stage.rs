//! The reconstructor stage with timed inputs on a manual clock: latency from each round's
//! arrival, a malformed round refused as a counted error without losing the others, a
//! board reset starting the warm start over, and a re-zero asked through its handle.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::sync::Arc;

use stretchcap_actors::{Drain, ManualClock, Rows, Spawner};
use stretchcap_learn::{Dataset, LinearRegression, Regressor};
use stretchcap_reconstruct::{BaselineParams, ReconstructParams};
use stretchcap_schemas::streams::{
    BaselineCorrection, CellFrame, EventKind, ModelPrediction, PipelineEvent, ReconstructedMesh, ReconstructionLatency,
};
use stretchcap_schemas::{DeviceTimeUs, HostTimeNs, WallTimeNs};
use stretchcap_sensor::Layout;
use stretchcap_sessions::{Anchors, Session, StreamReader};
use stretchcap_stages::label_take::marker_model;
use stretchcap_stages::reconstructor::{
    ReconstructionModel, ReconstructorArgs, ReconstructorOutputs, ReconstructorStage, RezeroHandle,
};

const CELLS: usize = 92;

/// The shift a round's first three cells ask for: `(c0 − 1, c1 − 1, c2 − 1) · 10 mm`.
fn shift(cells: &[f64]) -> [f64; 3] {
    [10.0 * (cells[0] - 1.0), 10.0 * (cells[1] - 1.0), 10.0 * (cells[2] - 1.0)]
}

fn frame(epoch: u32, seq: u64, host_ms: u64, first: [f64; 3], cells: usize) -> CellFrame {
    let mut cells_pf = vec![1.0; cells];
    cells_pf[..3].copy_from_slice(&first);
    CellFrame {
        board_epoch: epoch,
        round_seq: seq,
        device_time_us: DeviceTimeUs(host_ms * 1000),
        host_time_ns: HostTimeNs(host_ms * 1_000_000),
        complete: true,
        missing_rows: 0,
        area_ratio: cells_pf.iter().map(|c: &f64| c.sqrt()).collect(),
        cells_pf,
    }
}

/// A linear model of the prototype sheet whose markers are the rest markers shifted by the
/// first three cells (`shift`), the sheet's marker model and its rest markers.
fn shifting_model() -> (ReconstructionModel, Vec<[f64; 3]>, stretchcap_label::MarkerModel) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sensors/prototype-92.toml");
    let layout = Layout::from_toml(&std::fs::read_to_string(&root).unwrap(), "prototype-92").unwrap();
    let markers = marker_model(&layout, None).unwrap();
    let rest: Vec<[f64; 3]> = markers.marker_vertices.iter().map(|&v| markers.mesh.vertices[v as usize]).collect();
    let mut set = Dataset::new(CELLS, rest.len());
    for r in 0..300u64 {
        let mut cells = vec![1.0f32; CELLS];
        for (k, c) in cells.iter_mut().enumerate() {
            // Independent pseudo-random cells in 0.8..1.2 (a full-rank design).
            let h = (r * 92 + k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40;
            *c = 0.8 + 0.4 * (h % 10_000) as f32 / 10_000.0;
        }
        let s = shift(&cells.iter().map(|&c| f64::from(c)).collect::<Vec<_>>());
        let targets: Vec<[f32; 3]> =
            rest.iter().map(|p| [(p[0] + s[0]) as f32, (p[1] + s[1]) as f32, (p[2] + s[2]) as f32]).collect();
        set.push(0, r, &cells, &targets, &vec![true; rest.len()]).unwrap();
    }
    let regressor = Arc::new(Regressor::Linear(LinearRegression::fit(&set, 1e-9).unwrap()));
    let model = ReconstructionModel {
        regressor,
        mesh: Arc::new(markers.mesh.clone()),
        marker_vertices: markers.marker_vertices.clone(),
        params: ReconstructParams::default(),
        baseline: BaselineParams::default(),
        expected_rest_pf: Some(vec![1.0; CELLS]),
        replay_rezeros: Vec::new(),
    };
    (model, rest, markers)
}

/// A session in `tmp` and a spawner on a manual clock at 0, recording its events.
struct ManualGraph {
    dir: std::path::PathBuf,
    session: Arc<Session>,
    clock: ManualClock,
    spawner: Spawner,
}

async fn manual_graph(tmp: &std::path::Path) -> ManualGraph {
    let text = "[session]\nname = \"t\"\noutput_dir = \"out\"\n";
    let cfg = Arc::new(stretchcap_settings::parse_str(text, std::path::Path::new("t.toml")).unwrap());
    let dir = tmp.join("s");
    let anchors = Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 };
    let session = Session::create(&dir, cfg.to_json(), anchors, stretchcap_actors::flush_policy(cfg.flush)).unwrap();
    let clock = ManualClock::new(HostTimeNs(0), WallTimeNs(0));
    let spawner = Spawner::new(cfg, clock.shared());
    spawner.record_events(&session).await;
    ManualGraph { dir, session, clock, spawner }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rounds_become_meshes_timed_from_arrival_and_a_bad_round_is_a_counted_error() {
    let (model, rest, markers) = shifting_model();

    let tmp = tempfile::tempdir().unwrap();
    let ManualGraph { dir, session, clock, spawner } = manual_graph(tmp.path()).await;
    let predictions = spawner.recorder::<ModelPrediction>(&session).await;
    let meshes = spawner.recorder::<ReconstructedMesh>(&session).await;
    let latency = spawner.recorder::<ReconstructionLatency>(&session).await;
    let args = ReconstructorArgs {
        stage: spawner.stage_context("reconstructor"),
        model,
        live: true,
        out: ReconstructorOutputs {
            predictions: vec![spawner.edge("r->p", "recorder", &predictions)],
            meshes: vec![spawner.edge("r->m", "recorder", &meshes)],
            latency: vec![spawner.edge("r->l", "recorder", &latency)],
            corrections: vec![],
        },
        realtime: None,
        warm: false,
    };
    let stage = spawner.supervise::<ReconstructorStage>("reconstructor", args).await;

    // Each round is taken up 40 ms after it arrived (the clock stands still while it works).
    let rounds = [
        frame(0, 1, 1000, [1.0, 1.0, 1.0], CELLS),
        frame(0, 2, 1125, [1.5, 1.0, 0.8], CELLS),
        frame(0, 3, 1250, [1.5, 1.0, 0.8], CELLS - 1),
        frame(1, 0, 1375, [0.7, 1.2, 1.1], CELLS),
    ];
    for r in &rounds {
        clock.set(HostTimeNs(r.host_time_ns.0 + 40_000_000));
        stage.tell(Rows(vec![r.clone()])).await.unwrap();
        stage.ask(Drain).await.unwrap();
    }
    spawner.shutdown().await;
    session.close(serde_json::json!({})).unwrap();
    drop(session);

    let meshes = StreamReader::<ReconstructedMesh>::open(&dir).unwrap().read_all().unwrap();
    let latency = StreamReader::<ReconstructionLatency>::open(&dir).unwrap().read_all().unwrap();
    let predictions = StreamReader::<ModelPrediction>::open(&dir).unwrap().read_all().unwrap();
    assert_eq!(meshes.iter().map(|m| m.round_seq).collect::<Vec<_>>(), vec![1, 2, 0]);
    assert_eq!(predictions.len(), 3);
    for l in &latency {
        assert_eq!((l.queued_ns, l.predict_ns, l.deform_ns, l.latency_ns), (40_000_000, 0, 0, 40_000_000));
    }
    // The markers and the dense mesh are the rest ones shifted as the cells asked.
    for (p, r) in predictions.iter().zip([&rounds[0], &rounds[1], &rounds[3]]) {
        let s = shift(&r.cells_pf);
        for (m, q) in p.markers_mm.iter().zip(&rest) {
            assert!((0..3).all(|k| (f64::from(m[k]) - q[k] - s[k]).abs() < 0.01), "round {}: {m:?}", p.round_seq);
        }
    }
    for (m, r) in meshes.iter().zip([&rounds[0], &rounds[1], &rounds[3]]) {
        let s = shift(&r.cells_pf);
        assert_eq!(m.vertices_mm.len(), markers.mesh.len());
        let worst = m
            .vertices_mm
            .iter()
            .zip(&markers.mesh.vertices)
            .map(|(v, p)| (0..3).map(|k| (f64::from(v[k]) - p[k] - s[k]).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max);
        assert!(worst < 0.05, "round {}: mesh {worst} mm off the shifted rest mesh", m.round_seq);
    }
    let events = StreamReader::<PipelineEvent>::open(&dir).unwrap().read_all().unwrap();
    let errors: Vec<_> = events.iter().filter(|e| e.stage == "reconstructor" && e.kind == EventKind::Error).collect();
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(errors[0].detail.contains("round 3") && errors[0].detail.contains("91 cells"), "{}", errors[0].detail);
}

/// A re-zero asked through the handle takes the next 2 s of rounds as the rest: a sheet
/// whose cells read 3 % high (drift) predicts the markers shifted by 0.3 mm; after the
/// re-zero it predicts them at rest again, and the session records the request and the gains.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_rezero_through_the_handle_takes_the_next_rounds_as_rest_and_is_recorded() {
    let (model, rest, _) = shifting_model();
    let tmp = tempfile::tempdir().unwrap();
    let ManualGraph { dir, session, spawner, .. } = manual_graph(tmp.path()).await;
    let predictions = spawner.recorder::<ModelPrediction>(&session).await;
    let corrections = spawner.recorder::<BaselineCorrection>(&session).await;
    let args = ReconstructorArgs {
        stage: spawner.stage_context("reconstructor"),
        model,
        live: true,
        out: ReconstructorOutputs {
            predictions: vec![spawner.edge("r->p", "recorder", &predictions)],
            corrections: vec![spawner.edge("r->c", "recorder", &corrections)],
            ..ReconstructorOutputs::default()
        },
        realtime: None,
        warm: false,
    };
    let handle = RezeroHandle::default();
    assert!(matches!(handle.rezero("test").await, Err(stretchcap_stages::reconstructor::RezeroFailed::NotRunning)));
    let stage = spawner.supervise::<ReconstructorStage>("reconstructor", args).await;
    handle.connect(stage.clone(), 2.0);

    // At rest, every cell 3 % high; rounds every 100 ms from 1 s on.
    let drifted = |seq: u64| {
        let mut f = frame(0, seq, 1000 + 100 * seq, [1.03, 1.03, 1.03], CELLS);
        f.cells_pf.iter_mut().for_each(|c| *c = 1.03);
        f
    };
    stage.tell(Rows(vec![drifted(0)])).await.unwrap();
    let asked = tokio::spawn({
        let handle = handle.clone();
        async move { handle.rezero("test").await }
    });
    // The request reaches the stage before the next round.
    tokio::time::sleep(std::time::Duration::from_millis(200)).await;
    for seq in 1..=40 {
        stage.tell(Rows(vec![drifted(seq)])).await.unwrap();
    }
    stage.ask(Drain).await.unwrap();
    let row = asked.await.unwrap().unwrap();
    assert_eq!((row.trigger.as_str(), row.rounds), ("rezero", 21), "{row:?}");
    assert!(row.gains.iter().all(|g| (g * 1.03 - 1.0).abs() < 1e-9), "{:?}", &row.gains[..3]);
    spawner.shutdown().await;
    session.close(serde_json::json!({})).unwrap();
    drop(session);

    let predictions = StreamReader::<ModelPrediction>::open(&dir).unwrap().read_all().unwrap();
    let off = |p: &ModelPrediction| {
        p.markers_mm.iter().zip(&rest).map(|(m, q)| (f64::from(m[0]) - q[0]).abs()).fold(0.0, f64::max)
    };
    assert!((off(&predictions[0]) - 0.3).abs() < 0.01, "before: {} mm", off(&predictions[0]));
    let last = predictions.last().unwrap();
    assert!(off(last) < 0.01, "after: {} mm at round {}", off(last), last.round_seq);
    let recorded = StreamReader::<BaselineCorrection>::open(&dir).unwrap().read_all().unwrap();
    assert_eq!(recorded, vec![row]);
    let events = StreamReader::<PipelineEvent>::open(&dir).unwrap().read_all().unwrap();
    let asks: Vec<&str> = events.iter().filter(|e| e.kind == EventKind::Request).map(|e| e.detail.as_str()).collect();
    assert_eq!(asks.len(), 2, "{asks:?}");
    assert!(asks[0].contains("asked by test: collecting 2 s") && asks[1].contains("done from 21 rounds"), "{asks:?}");
}

/// The live path under real-time scheduling: the stage on its own thread, a pool of its own
/// whose threads run `SCHED_FIFO` at the priority asked (where the OS grants it; where it
/// refuses, an error event says so and nothing runs under FIFO), and the same meshes to the
/// bit as on the shared workers.
#[cfg(target_os = "linux")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_realtime_live_path_runs_fifo_on_threads_of_its_own_and_makes_the_same_meshes() {
    let shared = realtime_run(None).await;
    let own = realtime_run(Some(stretchcap_actors::LIVE_PRIORITY)).await;
    assert_eq!(shared.meshes.len(), 4);
    assert_eq!(own.meshes, shared.meshes, "the same vertices to the bit, warmed between rounds or not");
    assert_eq!(shared.warm_ups, 0.0);
    // The rounds come 100 ms apart (on the stage's clock), 150 ms apart in real time; from the
    // third on, the window opens 95 ms after a round.
    assert!(own.warm_ups >= 1.0, "no warm-up between rounds");
    assert!(shared.fifo.is_empty() && shared.refusals.is_empty());
    if own.refusals.is_empty() {
        let pool: Vec<_> = own.fifo.iter().filter(|(name, _)| name.starts_with("live-")).collect();
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        assert_eq!(pool.len(), cores, "{:?}", own.fifo);
        assert!(pool.iter().all(|(_, p)| *p == i32::from(stretchcap_actors::LIVE_PRIORITY)), "{:?}", own.fifo);
        assert_eq!(own.fifo.len(), cores + 1, "the pool and the stage's own thread: {:?}", own.fifo);
    } else {
        assert!(own.fifo.is_empty(), "{:?}", own.fifo);
        assert!(own.refusals[0].contains("normal priority"), "{:?}", own.refusals);
    }
}

struct RealtimeRun {
    meshes: Vec<Vec<[f32; 3]>>,
    /// The process's threads under SCHED_FIFO while the stage ran: name and priority.
    fifo: Vec<(String, i32)>,
    refusals: Vec<String>,
    warm_ups: f64,
}

/// Four rounds through a live stage, 100 ms apart on its clock and 150 ms apart in real
/// time; `realtime` also turns the warm-ups on, as a live graph does.
async fn realtime_run(realtime: Option<u8>) -> RealtimeRun {
    let (model, _, _) = shifting_model();
    let tmp = tempfile::tempdir().unwrap();
    let ManualGraph { dir, session, clock, spawner } = manual_graph(tmp.path()).await;
    let meshes = spawner.recorder::<ReconstructedMesh>(&session).await;
    let args = ReconstructorArgs {
        stage: spawner.stage_context("reconstructor"),
        model,
        live: true,
        out: ReconstructorOutputs {
            meshes: vec![spawner.edge("r->m", "recorder", &meshes)],
            ..ReconstructorOutputs::default()
        },
        realtime,
        warm: realtime.is_some(),
    };
    let stage = match realtime {
        Some(_) => spawner.supervise_in_thread::<ReconstructorStage>("reconstructor", args).await,
        None => spawner.supervise::<ReconstructorStage>("reconstructor", args).await,
    };
    let firsts = [[1.1, 1.0, 0.9], [1.5, 1.0, 0.8], [0.9, 1.2, 1.0], [1.0, 0.7, 1.3]];
    for (k, first) in firsts.into_iter().enumerate() {
        let r = frame(0, k as u64 + 1, 1000 + 100 * k as u64, first, CELLS);
        clock.set(HostTimeNs(r.host_time_ns.0 + 1_000_000));
        stage.tell(Rows(vec![r])).await.unwrap();
        stage.ask(Drain).await.unwrap();
        tokio::time::sleep(std::time::Duration::from_millis(150)).await;
    }
    let fifo = fifo_threads();
    let warm_ups = spawner.events().meters().get("reconstructor.warm_ups").unwrap_or(0.0);
    spawner.shutdown().await;
    session.close(serde_json::json!({})).unwrap();
    let meshes = StreamReader::<ReconstructedMesh>::open(&dir).unwrap().read_all().unwrap();
    let events = StreamReader::<PipelineEvent>::open(&dir).unwrap().read_all().unwrap();
    RealtimeRun {
        meshes: meshes.into_iter().map(|m| m.vertices_mm).collect(),
        fifo,
        refusals: events
            .into_iter()
            .filter(|e| e.stage == "reconstructor" && e.kind == EventKind::Error)
            .map(|e| e.detail)
            .collect(),
        warm_ups,
    }
}

/// This process's threads under SCHED_FIFO (policy 1, the 41st field of
/// `/proc/self/task/TID/stat`; the priority is the 40th), by name.
fn fifo_threads() -> Vec<(String, i32)> {
    let mut out = Vec::new();
    for task in std::fs::read_dir("/proc/self/task").unwrap().flatten() {
        let (Ok(stat), Ok(comm)) =
            (std::fs::read_to_string(task.path().join("stat")), std::fs::read_to_string(task.path().join("comm")))
        else {
            continue; // the thread ended meanwhile
        };
        // Fields after the name in parentheses (which may hold spaces), from the 3rd on.
        let after = &stat[stat.rfind(')').unwrap() + 2..];
        let fields: Vec<&str> = after.split(' ').collect();
        let (priority, policy) = (fields[40 - 3].parse::<i32>().unwrap(), fields[41 - 3].parse::<u32>().unwrap());
        if policy == 1 {
            out.push((comm.trim().to_string(), priority));
        }
    }
    out
}
