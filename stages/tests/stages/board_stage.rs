//! The board stage through the real serial path: the board emulator on a pty (behind a
//! symlink, as a udev name would be), unplugged and replugged mid-take.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::sync::Arc;
use std::time::Duration;

use stretchcap_actors::{Pace, Pacer};
use stretchcap_actors::{Spawner, SystemClock};
use stretchcap_emulators::serial_emitter::{emit_serial, serial_event};
use stretchcap_emulators::shipped::load_scenario;
use stretchcap_emulators::world_thread::spawn_world;
use stretchcap_schemas::streams::{BoardReading, CellFrame, EventKind, PipelineEvent, RawSerialChunk};
use stretchcap_sensor::Readout;
use stretchcap_sessions::{Anchors, Session, StreamReader};
use stretchcap_sim::{ByteFaults, FaultPlan, Scenario, World, WorldEvent, WorldParams};
use stretchcap_stages::board::{BoardOutputs, BoardStage, BoardStageArgs};
use stretchcap_stages::serial_source::{SerialSourceConfig, run_serial_source};
use tokio_serial::SerialPort;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_board_stage_survives_corruption_and_an_unplug() {
    let l = load_scenario("poke", None).unwrap();
    let seconds = 5.0;
    let faults = FaultPlan {
        bytes: ByteFaults { corrupt: 1e-4, drop: 0.0 },
        disconnects_s: vec![[2.0, 2.6]],
        ..FaultPlan::default()
    };
    let params = WorldParams { faults, ..WorldParams::default() };
    let make = || {
        let scenario = Scenario::new(l.spec.clone(), &l.layout, l.mesh.clone(), 5, seconds).unwrap();
        World::new(scenario, &l.layout, params.clone(), 5)
    };
    let ends: Vec<u64> = make()
        .filter_map(|e| match e {
            WorldEvent::Round(r) => Some(r.end_ns),
            _ => None,
        })
        .collect();
    let truth_rounds = ends.len();
    let outside = ends.iter().filter(|&&t| !(2_000_000_000..2_600_000_000).contains(&t)).count();
    let world = make();
    let rest_pf = world.physics().rest_pf().to_vec();

    let tmp = tempfile::tempdir().unwrap();
    let text = "[session]\nname = \"t\"\noutput_dir = \"out\"\n[flush]\ninterval_ms = 20\n";
    let cfg = Arc::new(stretchcap_settings::parse_str(text, std::path::Path::new("t.toml")).unwrap());
    let session = Session::create(
        &tmp.path().join("s"),
        cfg.to_json(),
        Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 },
        stretchcap_actors::flush_policy(cfg.flush),
    )
    .unwrap();
    let clock = SystemClock::shared();
    let spawner = Spawner::new(cfg, clock.clone());
    spawner.record_events(&session).await;
    let raw_rec = spawner.recorder::<RawSerialChunk>(&session).await;
    let readings_rec = spawner.recorder::<BoardReading>(&session).await;
    let cells_rec = spawner.recorder::<CellFrame>(&session).await;
    let out = BoardOutputs {
        raw: Some(spawner.edge("board->raw", "recorder", &raw_rec)),
        readings: vec![spawner.edge("board->readings", "recorder", &readings_rec)],
        cells: vec![spawner.edge("board->cells", "recorder", &cells_rec)],
    };
    let args = BoardStageArgs {
        stage: spawner.stage_context("board"),
        readout: Readout::for_layout(&l.layout),
        ne555: params.board.ne555,
        rest_pf,
        out,
        realtime: None,
    };
    let board = spawner.supervise::<BoardStage>("board", args).await;

    // The emulator behind a symlink that follows each new pty.
    let link = tmp.path().join("board-tty");
    let link_for_open = link.clone();
    let mut slaves = Vec::new();
    let open = move || {
        let (master, slave) = tokio_serial::SerialStream::pair().map_err(std::io::Error::from)?;
        let _ = std::fs::remove_file(&link_for_open);
        std::os::unix::fs::symlink(slave.name().unwrap(), &link_for_open)?;
        slaves.push(slave);
        Ok(master)
    };
    let start = world.params().start_ns;
    let events = spawn_world(world, serial_event, 1024).unwrap();
    let emitter = tokio::spawn(emit_serial(events, open, Pacer::start(Pace::RealTime(1.0), start)));
    tokio::time::sleep(Duration::from_millis(20)).await;
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let source = tokio::spawn(run_serial_source(
        SerialSourceConfig::new(link.to_str().unwrap(), 921_600),
        spawner.edge("source->board", "board", &board),
        spawner.edge("source->board.events", "board", &board),
        clock,
        stop_rx,
    ));
    let (_stats, port) = emitter.await.unwrap().unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    stop_tx.send(true).unwrap();
    source.await.unwrap();
    drop(port);
    let status = spawner.shutdown().await;
    session.close(status).unwrap();
    let dir = session.dir().to_path_buf();
    drop(session);

    let cells = StreamReader::<CellFrame>::open(&dir).unwrap().read_all().unwrap();
    let raw = StreamReader::<RawSerialChunk>::open(&dir).unwrap().read_all().unwrap();
    let events = StreamReader::<PipelineEvent>::open(&dir).unwrap().read_all().unwrap();
    let readings = StreamReader::<BoardReading>::open(&dir).unwrap().read_all().unwrap();
    assert!(!raw.is_empty() && !readings.is_empty());
    // Every round outside the outage arrives, less the few the reopening takes (the 3x2
    // layout scans at about 100 Hz) and those corruption breaks.
    let complete = cells.iter().filter(|c| c.complete).count();
    eprintln!(
        "{} cell frames ({complete} complete) of {truth_rounds} simulated, {outside} outside the outage",
        cells.len()
    );
    assert!(cells.len() + 15 >= outside && cells.len() <= outside + 2, "{} vs {outside}", cells.len());
    let lost: Vec<&PipelineEvent> =
        events.iter().filter(|e| e.kind == EventKind::Gap && e.detail.contains("serial port lost")).collect();
    let recovered: Vec<&PipelineEvent> = events.iter().filter(|e| e.kind == EventKind::Recovered).collect();
    assert_eq!(lost.len(), 1, "{events:#?}");
    assert_eq!(recovered.len(), 1);
    let gap_s = recovered[0].count as f64 * 1e-9;
    eprintln!("port closed for {gap_s:.3} s (the link was down 0.6 s)");
    assert!(gap_s < 0.6 + 1.0, "recovery within 1 s of the replug; closed {gap_s} s");
    assert!(events.iter().any(|e| e.kind == EventKind::Drop && e.detail.contains("rejected")), "corruption is counted");
    // Raw chunks keep everything read, in order.
    assert!(raw.windows(2).all(|w| w[1].seq == w[0].seq + 1));
}
