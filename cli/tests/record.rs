//! `stretchcap record` end to end: the board emulator on a pty and the mocap emulator on
//! UDP loopback, each its own process, recorded through the real serial and UDP paths and
//! checked against the simulator's truth for the same world.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

mod common;

use std::process::{Command, Stdio};
use std::time::Duration;

use stretchcap_schemas::streams::{
    CellFrame, ClockEstimate, LabelAssignment, LabeledFrame, MocapFrame, SyncQuality, SyncedFrame, TruthClock,
    TruthMocapFrame, TruthRound, TruthTrack,
};
use stretchcap_sessions::{Manifest, StreamReader};

/// The tests here run emulators and `record` in real time; on a 2-core machine two at once
/// starve each other's clock fits (6 of 68 synchronized frames good in CI), so they take
/// turns.
static REAL_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    REAL_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The board emulator (the wrist scenario, seed 3) for `seconds` on a pty linked at `link`,
/// writing its take's truth to `take` if given.
fn start_board(link: &std::path::Path, seconds: &str, take: Option<&std::path::Path>) -> std::process::Child {
    let mut board = Command::new(env!("CARGO_BIN_EXE_stretchcap"));
    board.args(["sim", "board", "--scenario", "wrist", "--seed", "3", "--duration", seconds]);
    board.args(["--link", link.to_str().unwrap()]);
    if let Some(take) = take {
        board.args(["--take", take.to_str().unwrap()]);
    }
    board.stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap()
}

/// Waits until the board emulator's pty link exists (at most 5 s).
fn wait_for_link(link: &std::path::Path) {
    for _ in 0..100 {
        if link.exists() {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("the board emulator made no pty link at {} in 5 s", link.display());
}

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

#[test]
fn record_captures_the_emulators_through_pty_and_udp() {
    let _turn = one_at_a_time();
    let exe = env!("CARGO_BIN_EXE_stretchcap");
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("board-tty");
    let (command, data) = (free_udp_port(), free_udp_port());
    let mut board = start_board(&link, "9", Some(&dir.path().join("board-take.json")));
    let mut mocap = Command::new(exe)
        .args(["sim", "mocap", "--scenario", "wrist", "--seed", "3", "--duration", "9"])
        .args(["--command", &format!("127.0.0.1:{command}"), "--data", &format!("127.0.0.1:{data}")])
        .args(["--take", dir.path().join("mocap-take.json").to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for_link(&link);
    let layout = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sensors/prototype-92.toml");
    let config = dir.path().join("lab.toml");
    std::fs::write(
        &config,
        format!(
            "[session]\nname = \"wrist\"\noutput_dir = \"out\"\nlayout = {:?}\n\n[sources.board]\nkind = \"serial\"\nport = {:?}\nbaud = 921600\n\n[sources.mocap]\nkind = \"natnet\"\nserver = \"127.0.0.1\"\ncommand_port = {command}\ndata_port = 0\n\n[label]\nonline = true\n",
            layout.display().to_string(),
            link.display().to_string()
        ),
    )
    .unwrap();
    let out = dir.path().join("session");
    let o = Command::new(exe)
        .args(["record", "--config", config.to_str().unwrap(), "--duration", "7", "--out", out.to_str().unwrap()])
        .arg("--json")
        .output()
        .unwrap();
    let _ = board.kill();
    let _ = mocap.kill();
    let _ = board.wait();
    let _ = mocap.wait();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cells = StreamReader::<CellFrame>::open(&out).unwrap().read_all().unwrap();
    let frames = StreamReader::<MocapFrame>::open(&out).unwrap().read_all().unwrap();
    let synced = StreamReader::<SyncedFrame>::open(&out).unwrap().read_all().unwrap();
    // About 7 s at ~8 Hz and 100 Hz.
    assert!(cells.len() >= 45, "{} cell frames", cells.len());
    assert!(frames.len() >= 580, "{} mocap frames", frames.len());
    let good = synced.iter().filter(|f| f.quality == SyncQuality::Good).count();
    assert!(good >= 20, "{good} of {} synchronized frames good", synced.len());
    assert!(cells.iter().all(|c| c.cells_pf.len() == 92));
    // `--json`: one document, the session's summary, with the rows the readers read.
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = |stream: &str| {
        summary["streams"].as_array().unwrap().iter().find(|s| s["name"] == stream).map(|s| s["rows"].as_u64().unwrap())
    };
    assert_eq!(rows("cell_frames"), Some(cells.len() as u64), "{summary}");
    assert_eq!(rows("mocap_frames"), Some(frames.len() as u64), "{summary}");
    assert_eq!(rows("synced_frames"), Some(synced.len() as u64), "{summary}");
    let status = String::from_utf8_lossy(&o.stderr);
    assert!(status.contains("board ") && status.contains("Hz") && status.contains("offset board"), "{status}");

    // The truth: the same world simulated, its host timeline placed on the recording's by
    // the wall-clock instants both processes noted (see `sim board --take`).
    let truth = dir.path().join("truth");
    let s = Command::new(exe)
        .args(["simulate", "--scenario", "wrist", "--seed", "3", "--duration", "9", "--no-c3d"])
        .args(["--out", truth.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
    let recording_wall = Manifest::read(&out).unwrap().anchors.wall_origin_ns;
    let to_world = |take: &str| {
        let t: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join(take)).unwrap()).unwrap();
        let shift =
            recording_wall - t["wall_ns_at_take_start"].as_i64().unwrap() + t["take_start_ns"].as_i64().unwrap();
        move |host_ns: u64| (host_ns as i64 + shift) as f64
    };
    let (board_world, mocap_world) = (to_world("board-take.json"), to_world("mocap-take.json"));

    // Cells: each complete round against the true round at the same board-clock instant
    // (not by arrival: rounds the pty buffered before `record` opened it arrive late).
    let rounds = StreamReader::<TruthRound>::open(&truth).unwrap().read_all().unwrap();
    let true_clocks = StreamReader::<TruthClock>::open(&truth).unwrap().read_all().unwrap();
    let board_truth = true_clocks.iter().find(|c| c.source == "board").unwrap();
    let board_us = |host_ns: u64| board_truth.offset_us + host_ns as f64 * 1e-3 * (1.0 + board_truth.drift_ppm * 1e-6);
    let (matched, worst) = common::matched_rounds(&cells, &rounds, board_us);
    eprintln!("cells: {matched} of {} rounds matched the truth, worst cell {worst:.3} pF", cells.len());
    assert!(matched * 10 >= cells.len() * 9, "{matched} of {} rounds matched", cells.len());
    assert!(worst < 1.0, "worst cell error {worst} pF");

    // Clock offsets: the estimated device time at the last estimate against the true clock.
    let clocks = StreamReader::<ClockEstimate>::open(&out).unwrap().read_all().unwrap();
    for (source, world) in [("board", &board_world as &dyn Fn(u64) -> f64), ("mocap", &mocap_world)] {
        let last = clocks.iter().rev().find(|c| c.source == source).unwrap();
        let tc = true_clocks.iter().find(|c| c.source == source).unwrap();
        let true_us = tc.offset_us + world(last.host_time_ns.0) * 1e-3 * (1.0 + tc.drift_ppm * 1e-6);
        let err_ms = (last.device_time_us - true_us) * 1e-3;
        eprintln!("{source} clock: estimated device time off by {err_ms:.3} ms");
        // The estimate cannot see the one-way latency (the emulated network's 0.375 ms at
        // least, the loopback path, and across processes the take's start stamp): within
        // 2 ms, a fifth of a frame at 100 Hz.
        assert!(err_ms.abs() < 2.0, "{source} clock off by {err_ms} ms");
    }

    // Synchronized markers against the true markers at the same instant. The markers came
    // from the mocap emulator, whose world started a few ms apart from the board's (two
    // processes), so the round's instant is placed on the mocap's timeline: placing it on
    // the board's made the check measure that start-up gap (0.3–2.5 mm from run to run).
    let truth_mocap = StreamReader::<TruthMocapFrame>::open(&truth).unwrap().read_all().unwrap();
    let (mean, n) = common::synced_marker_error(&synced, &truth_mocap, mocap_world);
    eprintln!("synchronized markers: mean {mean:.3} mm from the truth over {n} samples");
    assert!(n > 300, "{n} synchronized marker samples");
    assert!(mean < 0.5, "synchronized markers {mean} mm from the truth");

    // Online labels, decided while recording, against the tracks' true markers (the live
    // emulator issues the same track ids as the simulated truth).
    let labels = StreamReader::<LabelAssignment>::open(&out).unwrap().read_all().unwrap();
    let tracks = StreamReader::<TruthTrack>::open(&truth).unwrap().read_all().unwrap();
    let (mut right, mut wrong) = (0, 0);
    for l in labels.iter().filter(|l| l.vertex.is_some()) {
        let t = tracks.iter().find(|t| t.track_id == l.track_id).unwrap();
        if t.marker == l.marker {
            right += 1
        } else {
            wrong += 1;
            eprintln!(
                "track {} piece {} status {:?} marker {:?} truth {:?} frames {}..{} d {:.1}",
                l.track_id, l.piece, l.status, l.marker, t.marker, l.first_frame.0, l.last_frame.0, l.mean_distance_mm
            );
        }
    }
    let labeled = StreamReader::<LabeledFrame>::open(&out).unwrap().read_all().unwrap();
    eprintln!("online labels: {right} tracks right, {wrong} wrong; {} labeled rounds", labeled.len());
    assert!(right >= 15 && wrong == 0, "{right} right, {wrong} wrong");
    assert_eq!(labeled.len(), synced.len(), "every round labeled");
}

fn lab_config(dir: &std::path::Path, board: &str, command: u16, data: u16) -> std::path::PathBuf {
    let layout = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sensors/prototype-92.toml");
    let config = dir.join(format!("lab-{data}.toml"));
    std::fs::write(
        &config,
        format!(
            "[session]\nname = \"wrist\"\noutput_dir = \"out\"\nlayout = {:?}\n\n[sources.board]\nkind = \"serial\"\nport = {board:?}\nbaud = 921600\n\n[sources.mocap]\nkind = \"natnet\"\nserver = \"127.0.0.1\"\ncommand_port = {command}\ndata_port = {data}\n",
            layout.display().to_string(),
        ),
    )
    .unwrap();
    config
}

/// A source that cannot start fails `record` at once, naming its address and the reason,
/// and leaves no session behind: a data port another program holds, a board not there.
#[test]
fn record_fails_loudly_when_a_source_cannot_start() {
    let _turn = one_at_a_time();
    let exe = env!("CARGO_BIN_EXE_stretchcap");
    let dir = tempfile::tempdir().unwrap();
    let run = |config: &std::path::Path, out: &std::path::Path| {
        Command::new(exe)
            .args(["record", "--config", config.to_str().unwrap(), "--duration", "3", "--quiet"])
            .args(["--out", out.to_str().unwrap()])
            .output()
            .unwrap()
    };

    // The board emulator runs, but the NatNet data port is taken.
    let link = dir.path().join("board-tty");
    let mut board = start_board(&link, "20", None);
    wait_for_link(&link);
    let holder = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let taken = holder.local_addr().unwrap().port();
    let out = dir.path().join("taken");
    let o = run(&lab_config(dir.path(), link.to_str().unwrap(), free_udp_port(), taken), &out);
    let _ = board.kill();
    let _ = board.wait();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "record with a taken data port exited 0: {err}");
    assert!(err.contains(&format!("127.0.0.1:{taken}")) && err.contains("in use"), "{err}");
    assert!(!out.exists(), "a session was left at {}", out.display());

    // No board at the configured path.
    let missing = dir.path().join("no-such-tty");
    let out = dir.path().join("no-board");
    let o = run(&lab_config(dir.path(), missing.to_str().unwrap(), free_udp_port(), 0), &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "record without a board exited 0: {err}");
    assert!(err.contains(missing.to_str().unwrap()), "{err}");
    assert!(!out.exists(), "a session was left at {}", out.display());
    drop(holder);
}

/// Records 4 s of the mocap emulator (and the board, which `record` needs) with the NatNet
/// server unicasting or multicasting (Motive's default), and returns the mocap frames and
/// where their datagrams came from.
fn record_mocap(dir: &std::path::Path, multicast: bool) -> (Vec<MocapFrame>, Vec<String>) {
    record_mocap_as(dir, multicast, "4.1")
}

/// [`record_mocap`] from a server speaking NatNet `natnet`.
fn record_mocap_as(dir: &std::path::Path, multicast: bool, natnet: &str) -> (Vec<MocapFrame>, Vec<String>) {
    let exe = env!("CARGO_BIN_EXE_stretchcap");
    let tag = format!("{}-{natnet}", if multicast { "multicast" } else { "unicast" });
    let link = dir.join(format!("tty-{tag}"));
    let (command, data) = (free_udp_port(), free_udp_port());
    let mut board = start_board(&link, "8", None);
    let mut mocap = Command::new(exe);
    mocap.args(["sim", "mocap", "--scenario", "wrist", "--seed", "3", "--duration", "8", "--natnet", natnet]);
    mocap.args(["--command", &format!("127.0.0.1:{command}"), "--data", &format!("127.0.0.1:{data}")]);
    if multicast {
        mocap.args(["--multicast", &format!("239.255.42.99:{data}")]);
    }
    let mut mocap = mocap.stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    wait_for_link(&link);
    let out = dir.join(&tag);
    let o = Command::new(exe)
        .args(["record", "--config", lab_config(dir, link.to_str().unwrap(), command, 0).to_str().unwrap()])
        .args(["--duration", "4", "--quiet", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    for child in [&mut board, &mut mocap] {
        let _ = child.kill();
        let _ = child.wait();
    }
    assert!(o.status.success(), "{tag}: {}", String::from_utf8_lossy(&o.stderr));
    let frames = StreamReader::<MocapFrame>::open(&out).unwrap().read_all().unwrap();
    let raw = StreamReader::<stretchcap_schemas::streams::RawDatagram>::open(&out).unwrap().read_all().unwrap();
    (frames, raw.into_iter().map(|d| d.source).collect())
}

/// Motive multicasts by default: with the emulator multicasting, `record` joins the group
/// SERVERINFO announces and records the same frames as from a unicasting server (the same
/// world, frame for frame, none missing), every datagram from the group's sender alone.
#[test]
fn record_takes_multicast_frames_as_it_takes_unicast_ones() {
    let _turn = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let (unicast, _) = record_mocap(dir.path(), false);
    let (multicast, sources) = record_mocap(dir.path(), true);
    for (tag, frames) in [("unicast", &unicast), ("multicast", &multicast)] {
        assert!(frames.len() >= 300, "{tag}: {} frames in 4 s at 100 Hz", frames.len());
        let numbers: Vec<u64> = frames.iter().map(|f| f.frame.0).collect();
        assert!(numbers.windows(2).all(|w| w[1] == w[0] + 1), "{tag}: a frame is missing or twice");
    }
    let by_number: std::collections::HashMap<u64, &MocapFrame> = unicast.iter().map(|f| (f.frame.0, f)).collect();
    let mut common = 0;
    for f in &multicast {
        if let Some(u) = by_number.get(&f.frame.0) {
            common += 1;
            let key = |m: &stretchcap_schemas::streams::MocapMarker| (m.track_id, m.x_mm, m.y_mm, m.z_mm);
            assert_eq!(
                f.markers.iter().map(key).collect::<Vec<_>>(),
                u.markers.iter().map(key).collect::<Vec<_>>(),
                "frame {}",
                f.frame.0
            );
            assert_eq!(f.mocap_time_s, u.mocap_time_s);
        }
    }
    assert!(common >= 200, "only {common} frames in both recordings");
    let senders: std::collections::BTreeSet<&String> = sources.iter().collect();
    assert_eq!(senders.len(), 1, "datagrams from {senders:?}");
}

/// Motive 2.x streams NatNet 3.0: the client decodes by the version SERVERINFO announces,
/// and records the same frames (positions, track ids, times) as from a 4.1 server.
#[test]
fn record_decodes_a_natnet_3_0_server_as_it_decodes_4_1() {
    let _turn = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let (new, _) = record_mocap(dir.path(), false);
    let (old, _) = record_mocap_as(dir.path(), false, "3.0");
    assert!(old.len() >= 300, "NatNet 3.0: {} frames in 4 s at 100 Hz", old.len());
    let by_number: std::collections::HashMap<u64, &MocapFrame> = new.iter().map(|f| (f.frame.0, f)).collect();
    let key = |m: &stretchcap_schemas::streams::MocapMarker| (m.track_id, m.x_mm, m.y_mm, m.z_mm);
    let mut common = 0;
    for f in &old {
        if let Some(n) = by_number.get(&f.frame.0) {
            common += 1;
            assert_eq!(f.markers.iter().map(key).collect::<Vec<_>>(), n.markers.iter().map(key).collect::<Vec<_>>());
            assert_eq!(f.mocap_time_s, n.mocap_time_s, "frame {}", f.frame.0);
        }
    }
    assert!(common >= 200, "only {common} frames in both recordings");
}

/// `live`: the board alone through the pty, a model trained on a simulated take of the same
/// world, markers predicted and the mesh deformed for every complete round; `--json`
/// prints the session's summary, with the rows the readers read.
#[test]
fn live_reconstructs_from_the_board_alone_and_reports_json() {
    let _turn = one_at_a_time();
    let exe = env!("CARGO_BIN_EXE_stretchcap");
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let take = path("take");
    let model = path("model");
    let steps: [&[&str]; 3] = [
        &["simulate", "--scenario", "wrist", "--seed", "4", "--duration", "30", "--no-c3d", "--quiet", "--out", &take],
        &["label", &take, "--fill", "--quiet"],
        &["train", &take, "--model", "linear", "--quiet", "--out", &model],
    ];
    for args in steps {
        let o = Command::new(exe).args(args).output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    }
    let link = dir.path().join("board-tty");
    let mut board = start_board(&link, "8", None);
    wait_for_link(&link);
    let out = dir.path().join("live");
    // The config names a mocap; `live` does not use it (nothing listens on its ports).
    let config = lab_config(dir.path(), link.to_str().unwrap(), free_udp_port(), 0);
    let o = Command::new(exe)
        .args(["live", "--config", config.to_str().unwrap(), "--model", &model])
        .args(["--duration", "4", "--quiet", "--json", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let _ = board.kill();
    let _ = board.wait();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("not one JSON document ({e}): {}", String::from_utf8_lossy(&o.stdout)));
    let rows = |stream: &str| {
        summary["streams"].as_array().unwrap().iter().find(|s| s["name"] == stream).map(|s| s["rows"].as_u64().unwrap())
    };
    let cells = StreamReader::<CellFrame>::open(&out).unwrap().read_all().unwrap();
    let predictions =
        StreamReader::<stretchcap_schemas::streams::ModelPrediction>::open(&out).unwrap().read_all().unwrap();
    let meshes =
        StreamReader::<stretchcap_schemas::streams::ReconstructedMesh>::open(&out).unwrap().read_all().unwrap();
    // About 4 s at ~8 Hz.
    let complete = cells.iter().filter(|c| c.complete).count();
    assert!(complete >= 20, "{complete} complete cell frames");
    assert!(predictions.len() * 10 >= complete * 9, "{} predictions of {complete} rounds", predictions.len());
    assert_eq!(meshes.len(), predictions.len());
    assert_eq!(rows("cell_frames"), Some(cells.len() as u64), "{summary}");
    assert_eq!(rows("model_predictions"), Some(predictions.len() as u64), "{summary}");
    assert_eq!(rows("reconstructed_meshes"), Some(meshes.len() as u64), "{summary}");
    assert!(rows("mocap_frames").is_none_or(|n| n == 0), "{summary}");
}
