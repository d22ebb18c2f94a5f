//! The acquisition graph end to end through the real paths: the board emulator on a pty
//! and the mocap emulator on UDP loopback, read by the board and mocap-ingest stages,
//! aligned by the synchronizer, recorded, and checked against the simulator's truth.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::sync::Arc;
use std::time::Duration;

use stretchcap_actors::{Pace, Pacer};
use stretchcap_actors::{Spawner, SystemClock};
use stretchcap_emulators::natnet_server::{NatNetServer, NatNetServerConfig, natnet_event};
use stretchcap_emulators::serial_emitter::{emit_serial, serial_event};
use stretchcap_emulators::shipped::load_scenario;
use stretchcap_emulators::world_thread::spawn_world;
use stretchcap_schemas::streams::{CellFrame, ClockEstimate, MocapFrame, SyncQuality, SyncedFrame};
use stretchcap_sensor::Readout;
use stretchcap_sessions::{Anchors, Session, StreamReader};
use stretchcap_sim::{Scenario, World, WorldParams};
use stretchcap_stages::graph::{AcquisitionGraph, GraphSpec};
use stretchcap_stages::natnet_source::{NatNetSourceConfig, run_natnet_source};
use stretchcap_stages::replay_source::{read_raw, replay_raw};
use stretchcap_stages::serial_source::{SerialSourceConfig, run_serial_source};
use tokio_serial::SerialPort;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pty_and_udp_capture_matches_the_truth() {
    let l = load_scenario("wrist", None).unwrap();
    let seconds = 10.0;
    let params = WorldParams::default();
    let make = || {
        let scenario = Scenario::new(l.spec.clone(), &l.layout, l.mesh.clone(), 9, seconds).unwrap();
        World::new(scenario, &l.layout, params.clone(), 9)
    };
    let truth = Scenario::new(l.spec.clone(), &l.layout, l.mesh.clone(), 9, seconds).unwrap();
    let (board_world, mocap_world) = (make(), make());
    let (board_clock, mocap_clock) = (board_world.board_clock(), mocap_world.mocap_clock());
    let rest_pf = board_world.physics().rest_pf().to_vec();

    let tmp = tempfile::tempdir().unwrap();
    let text = "[session]\nname = \"t\"\noutput_dir = \"out\"\n[flush]\ninterval_ms = 50\n";
    let cfg = Arc::new(stretchcap_settings::parse_str(text, std::path::Path::new("t.toml")).unwrap());
    let session = Session::create(
        &tmp.path().join("s"),
        cfg.to_json(),
        Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 },
        stretchcap_actors::flush_policy(cfg.flush),
    )
    .unwrap();
    let clock = SystemClock::shared();
    let spec = GraphSpec {
        readout: Readout::for_layout(&l.layout),
        ne555: params.board.ne555,
        rest_pf,
        mocap: true,
        natnet: params.natnet,
        clock_frequency: stretchcap_sim::mocap::CLOCK_FREQUENCY_HZ,
        sync_wait_ns: 500_000_000,
        sync_margin_ns: 100_000_000,
        record_raw: true,
        labeler: None,
        reconstruction: None,
        warm_clocks: None,
        more_boards: Vec::new(),
    };
    let graph = AcquisitionGraph::spawn(Spawner::new(cfg.clone(), clock.clone()), &session, spec.clone()).await;
    // The emulators: a pty for the board, a NatNet server for the mocap.
    let (master, slave) = tokio_serial::SerialStream::pair().unwrap();
    let path = slave.name().unwrap();
    let server = NatNetServer::bind(&NatNetServerConfig {
        command: "127.0.0.1:0".parse().unwrap(),
        data: "127.0.0.1:0".parse().unwrap(),
        destinations: vec![],
        multicast: None,
        version: params.natnet,
    })
    .await
    .unwrap();
    let command = server.command_addr().unwrap();
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let serial = tokio::spawn(run_serial_source(
        SerialSourceConfig::new(&path, 921_600),
        graph.serial_input(),
        graph.port_events(),
        clock.clone(),
        stop_rx.clone(),
    ));
    let natnet = tokio::spawn(run_natnet_source(
        NatNetSourceConfig::new(command, "127.0.0.1:0".parse().unwrap(), params.natnet),
        graph.datagram_input().unwrap(),
        graph.server_input().unwrap(),
        clock.clone(),
        stop_rx,
    ));
    // The server runs first, fed later, so the client's NAT_CONNECT and keep-alive are
    // answered before the first frame is sent.
    let (feed, frames_in) = tokio::sync::mpsc::channel(1024);
    let pacer = Pacer::start(Pace::RealTime(1.0), 0);
    let served = tokio::spawn(server.run(frames_in, pacer));
    tokio::time::sleep(Duration::from_millis(800)).await;
    let board_events = spawn_world(board_world, serial_event, 1024).unwrap();
    let mut mocap_events = spawn_world(mocap_world, natnet_event, 1024).unwrap();
    let t0 = stretchcap_schemas::Clock::now(&*clock).0;
    let pacer = Pacer::start(Pace::RealTime(1.0), 0);
    let mut master = Some(master);
    let emitter = tokio::spawn(emit_serial(
        board_events,
        move || master.take().ok_or_else(|| std::io::Error::other("reopen")),
        pacer,
    ));
    let forward = tokio::spawn(async move {
        while let Some(e) = mocap_events.recv().await {
            pacer.wait_for(e.host_time_ns()).await;
            if feed.send(e).await.is_err() {
                break;
            }
        }
    });
    let (_, port) = emitter.await.unwrap().unwrap();
    forward.await.unwrap();
    served.await.unwrap().unwrap();
    tokio::time::sleep(Duration::from_millis(700)).await;
    stop_tx.send(true).unwrap();
    serial.await.unwrap();
    natnet.await.unwrap().unwrap();
    drop(port);
    drop(slave);
    let status = graph.shutdown().await;
    session.close(status).unwrap();
    let dir = session.dir().to_path_buf();
    drop(session);

    let synced = StreamReader::<SyncedFrame>::open(&dir).unwrap().read_all().unwrap();
    let clocks = StreamReader::<ClockEstimate>::open(&dir).unwrap().read_all().unwrap();
    let frames = StreamReader::<MocapFrame>::open(&dir).unwrap().read_all().unwrap();
    assert_eq!(frames.len(), (seconds * l.spec.mocap.rate_hz) as usize, "every NatNet frame arrived over loopback");
    // Clock offsets against the truth: the device clock at a host instant T is the sim's
    // clock at T − t0.
    for source in ["board", "mocap"] {
        let last = clocks.iter().rev().find(|c| c.source == source).unwrap();
        let sim_ns = last.host_time_ns.0.saturating_sub(t0);
        let true_device = if source == "board" { board_clock.device_us(sim_ns) } else { mocap_clock.device_us(sim_ns) };
        let err_ms = (last.device_time_us - true_device) * 1e-3;
        eprintln!("{source} clock: estimated device time off by {err_ms:.3} ms");
        // The estimate cannot see the one-way latency (the emulated network's 0.375 ms at
        // least, then the loopback path and a busy host): within 2 ms, a fifth of a frame at
        // 100 Hz.
        assert!(err_ms.abs() < 2.0, "{source}: {err_ms} ms");
    }
    let good: Vec<&SyncedFrame> =
        synced.iter().filter(|f| f.quality == SyncQuality::Good || f.quality == SyncQuality::Partial).collect();
    assert!(good.len() > 40, "{} of {} rounds synchronized", good.len(), synced.len());
    let (mut sum, mut n) = (0.0, 0usize);
    // The true marker centres, on their bases above the sheet.
    let centres = stretchcap_sim::MocapEmulator::new(&truth.spec.mocap, &truth.mesh, &truth.marker_vertices, 0, 0);
    for f in &good {
        let pose = truth.pose(f.host_time_ns.0.saturating_sub(t0) as f64 * 1e-9);
        let at = centres.markers_local(&pose);
        for m in &f.markers {
            let best = at
                .iter()
                .map(|&(c, _)| {
                    let q = pose.limb_to_room.apply(c);
                    ((q[0] - f64::from(m.x_mm)).powi(2)
                        + (q[1] - f64::from(m.y_mm)).powi(2)
                        + (q[2] - f64::from(m.z_mm)).powi(2))
                    .sqrt()
                })
                .fold(f64::INFINITY, f64::min);
            if best < 10.0 {
                sum += best;
                n += 1;
            }
        }
    }
    let mean = sum / n.max(1) as f64;
    eprintln!("synchronized markers: mean error {mean:.3} mm over {n} samples in {} rounds", good.len());
    assert!(n > 500);
    assert!(mean < 0.5, "mean synchronized marker error {mean} mm");

    // Replaying the live session's raw streams gives the same derived streams, byte for byte.
    let again = Session::create(
        &tmp.path().join("replay"),
        cfg.to_json(),
        Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 },
        stretchcap_actors::flush_policy(cfg.flush),
    )
    .unwrap();
    let replay_spec = GraphSpec { sync_wait_ns: stretchcap_stages::synchronizer::WAIT_FOR_THE_END, ..spec };
    let graph = AcquisitionGraph::spawn(Spawner::new(cfg, SystemClock::shared()), &again, replay_spec).await;
    let (serial, datagrams) = read_raw(&dir).unwrap();
    let stats =
        replay_raw(serial, datagrams, graph.serial_batch_input(), graph.datagram_batch_input(), Pace::Max).await;
    assert_eq!(stats.datagrams, frames.len() as u64);
    again.close(graph.shutdown().await).unwrap();
    let replayed = again.dir().to_path_buf();
    drop(again);
    let cells_live = StreamReader::<CellFrame>::open(&dir).unwrap().read_all().unwrap();
    let cells_replay = StreamReader::<CellFrame>::open(&replayed).unwrap().read_all().unwrap();
    assert_eq!(cells_live, cells_replay, "replayed cell frames differ from the live run's");
    let synced_replay = StreamReader::<SyncedFrame>::open(&replayed).unwrap().read_all().unwrap();
    assert_eq!(synced, synced_replay, "replayed synchronized frames differ from the live run's");
}
