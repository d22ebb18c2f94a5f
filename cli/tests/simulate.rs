//! `stretchcap simulate` end to end: a complete session, reproducible from its seed, and
//! clear errors for bad arguments.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

mod common;

use std::path::Path;
use std::process::Command;

use stretchcap_schemas::streams::{RawDatagram, RawSerialChunk, TruthMocapFrame, TruthRound, TruthTrack};
use stretchcap_sessions::StreamReader;

fn stretchcap(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_stretchcap")).args(args).output().unwrap()
}

fn simulate(out: &Path, seed: &str) -> serde_json::Value {
    let o = stretchcap(&[
        "simulate",
        "--scenario",
        "wrist",
        "--duration",
        "3",
        "--seed",
        seed,
        "--corrupt",
        "1e-4",
        "--udp-loss",
        "0.01",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn simulate_writes_a_complete_session_that_its_seed_reproduces() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, c) = (dir.path().join("a"), dir.path().join("b"), dir.path().join("c"));
    let summary = simulate(&a, "4");
    simulate(&b, "4");
    simulate(&c, "5");
    let sim = &summary["simulation"];
    assert_eq!(sim["mocap_frames"], 300, "3 s at the shipped 100 Hz");
    assert!(sim["rounds"].as_u64().unwrap() >= 20, "{sim}");
    assert!(sim["bytes_corrupted"].as_u64().unwrap() > 0);
    assert!(a.join("mocap.c3d").is_file());
    let inspect = stretchcap(&["inspect", "--json", a.to_str().unwrap()]);
    let inspect: serde_json::Value = serde_json::from_slice(&inspect.stdout).unwrap();
    assert_eq!(inspect["state"], "closed");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["config"]["kind"], "simulation");
    assert_eq!(manifest["config"]["seed"], 4);
    assert!(manifest["config"]["layout_toml"].as_str().unwrap().contains("prototype-92"));

    let serial = |p: &Path| StreamReader::<RawSerialChunk>::open(p).unwrap().read_all().unwrap();
    let natnet = |p: &Path| StreamReader::<RawDatagram>::open(p).unwrap().read_all().unwrap();
    assert_eq!(serial(&a), serial(&b), "same seed, same serial bytes");
    assert_eq!(natnet(&a), natnet(&b), "same seed, same NatNet packets");
    assert_ne!(serial(&a), serial(&c), "another seed, another take");
    // The derived streams come from the same graph a recording runs, and are reproducible.
    let cells = |p: &Path| StreamReader::<stretchcap_schemas::streams::CellFrame>::open(p).unwrap().read_all().unwrap();
    let synced =
        |p: &Path| StreamReader::<stretchcap_schemas::streams::SyncedFrame>::open(p).unwrap().read_all().unwrap();
    assert_eq!(cells(&a), cells(&b), "same seed, same cell frames");
    assert_eq!(synced(&a), synced(&b), "same seed, same synchronized frames");
    assert!(cells(&a).len() as u64 + 2 >= sim["rounds"].as_u64().unwrap(), "the graph found the rounds");
    let rounds = StreamReader::<TruthRound>::open(&a).unwrap().read_all().unwrap();
    assert_eq!(rounds.len() as u64, sim["rounds"].as_u64().unwrap());
    assert!(rounds.iter().all(|r| r.model_pf.len() == 92 && r.vertices_mm.len() > 1000));
    let mocap = StreamReader::<TruthMocapFrame>::open(&a).unwrap().read_all().unwrap();
    assert_eq!(mocap.len(), 300);
    assert!(mocap.iter().all(|f| f.markers_mm.len() == 21 && f.limb_to_room.len() == 12));
    let tracks = StreamReader::<TruthTrack>::open(&a).unwrap().read_all().unwrap();
    for f in &mocap {
        for (m, &id) in f.marker_tracks.iter().enumerate() {
            if id >= 0 {
                let t = tracks
                    .iter()
                    .find(|t| t.track_id == id && t.first_frame.0 <= f.frame.0 && f.frame.0 <= t.last_frame.0)
                    .unwrap();
                assert_eq!(t.marker, Some(m as u32), "frame {}: track {id}", f.frame.0);
            }
        }
    }
}

#[test]
fn bad_arguments_are_named_in_the_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    let o = stretchcap(&["simulate", "--scenario", "knee", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("knee") && err.contains("elbow"), "{err}");
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "name = \"x\"\nlayout = \"../sensors/prototype-92.toml\"\n[deformation]\nkind = \"bend\"\nflexion = [0, 1]\n",
    )
    .unwrap();
    let o = stretchcap(&["simulate", "--scenario", bad.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("bad.toml:") && err.contains("deformation"), "{err}");
    let o = stretchcap(&["simulate", "--corrupt", "2", "--out", out.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("--corrupt"));
}

/// A simulated session replayed through the acquisition graph: every raw row arrives, the
/// cells match the truth, and the synchronized markers sit on the true markers.
#[test]
fn replaying_a_simulated_session_recovers_the_truth() {
    use stretchcap_schemas::streams::{CellFrame, ClockEstimate, SyncedFrame};
    let dir = tempfile::tempdir().unwrap();
    let (sim, rep) = (dir.path().join("sim"), dir.path().join("rep"));
    let o = stretchcap(&[
        "simulate",
        "--scenario",
        "elbow",
        "--duration",
        "12",
        "--seed",
        "7",
        "--corrupt",
        "2e-5",
        "--out",
        sim.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = stretchcap(&["replay", sim.to_str().unwrap(), "--out", rep.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let truth_rounds = StreamReader::<TruthRound>::open(&sim).unwrap().read_all().unwrap();
    let cells = StreamReader::<CellFrame>::open(&rep).unwrap().read_all().unwrap();
    let mut matched = 0;
    for c in cells.iter().filter(|c| c.complete) {
        if let Some(t) = truth_rounds.iter().find(|t| t.end_host_ns == c.host_time_ns) {
            let worst = c.cells_pf.iter().zip(&t.seen_pf).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(worst < 1.0, "round at {}: worst cell error {worst} pF", c.host_time_ns.0);
            matched += 1;
        }
    }
    assert!(matched * 10 >= truth_rounds.len() * 8, "{matched} of {} rounds matched", truth_rounds.len());

    // The simulated host timeline is the replay's: clock estimates compare directly.
    let clocks = StreamReader::<ClockEstimate>::open(&rep).unwrap().read_all().unwrap();
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sim.join("manifest.json")).unwrap()).unwrap();
    let board = &manifest["config"]["board"];
    let last = clocks.iter().rev().find(|c| c.source == "board").unwrap();
    let truth_us = board["clock_offset_us"].as_f64().unwrap()
        + last.host_time_ns.0 as f64 * 1e-3 * (1.0 + board["clock_drift_ppm"].as_f64().unwrap() * 1e-6);
    assert!(
        (last.device_time_us - truth_us).abs() < 1_000.0,
        "board clock off by {} µs",
        last.device_time_us - truth_us
    );

    let truth_mocap = StreamReader::<TruthMocapFrame>::open(&sim).unwrap().read_all().unwrap();
    let synced = StreamReader::<SyncedFrame>::open(&rep).unwrap().read_all().unwrap();
    let (mean, n) = common::synced_marker_error(&synced, &truth_mocap, |t| t as f64);
    assert!(n > 300, "{n} synchronized marker samples");
    assert!(mean < 0.5, "synchronized markers {mean} mm from the truth");
}

/// A session of a rig (a second board's `raw_serial.board1` beside the first's) is refused
/// by `replay`, which knows one board's layout, rather than replayed without that board.
#[test]
fn replay_refuses_a_rig_of_several_boards_naming_the_further_board() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim");
    simulate(&sim, "3");
    let streams = sim.join("streams");
    let second = streams.join("raw_serial.board1");
    std::fs::create_dir_all(&second).unwrap();
    for f in std::fs::read_dir(streams.join("raw_serial")).unwrap() {
        let f = f.unwrap();
        std::fs::copy(f.path(), second.join(f.file_name())).unwrap();
    }
    let rows = StreamReader::<RawSerialChunk>::open_named(&sim, "raw_serial.board1").unwrap().read_all().unwrap();
    assert!(!rows.is_empty());
    let o = stretchcap(&["replay", sim.to_str().unwrap(), "--out", dir.path().join("rep").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("raw_serial.board1") && err.contains("more than one board"), "{err}");
    assert!(!dir.path().join("rep").exists(), "a refused replay made its session");
}

/// UDP loss, duplicates and reordering: duplicates are dropped and counted, every other
/// frame is kept, and the rounds still synchronize.
#[test]
fn udp_faults_are_absorbed_and_counted() {
    use stretchcap_schemas::streams::{EventKind, MocapFrame, PipelineEvent, SyncQuality, SyncedFrame, TruthFault};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    let o = stretchcap(&[
        "simulate",
        "--scenario",
        "forearm",
        "--duration",
        "8",
        "--udp-loss",
        "0.03",
        "--udp-duplicate",
        "0.03",
        "--udp-reorder",
        "0.03",
        "--no-c3d",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let faults = StreamReader::<TruthFault>::open(&out).unwrap().read_all().unwrap();
    let count = |k: &str| faults.iter().filter(|f| f.kind == k).count();
    let (lost, dup, late) = (count("udp_lost"), count("udp_duplicated"), count("udp_reordered"));
    assert!(lost > 10 && dup > 10 && late > 10, "{lost} {dup} {late}");
    let frames = StreamReader::<MocapFrame>::open(&out).unwrap().read_all().unwrap();
    // 8 s at the shipped 100 Hz.
    assert_eq!(frames.len(), 8 * 100 - lost, "every frame not lost is kept once");
    let numbers: std::collections::HashSet<u64> = frames.iter().map(|f| f.frame.0).collect();
    assert_eq!(numbers.len(), frames.len(), "no duplicate survives");
    let events = StreamReader::<PipelineEvent>::open(&out).unwrap().read_all().unwrap();
    let dropped = events.iter().filter(|e| e.kind == EventKind::Drop && e.detail.contains("duplicate")).count();
    assert_eq!(dropped, dup, "each duplicate is a counted drop event");
    let synced = StreamReader::<SyncedFrame>::open(&out).unwrap().read_all().unwrap();
    let good = synced.iter().filter(|f| f.quality == SyncQuality::Good).count();
    assert!(good * 2 > synced.len(), "{good} of {} rounds good", synced.len());
}

/// With stderr not a terminal (CI, a job runner, a log file), a long command still says
/// what it is doing: plain lines, not bars drawn into nothing.
#[test]
fn a_plain_stderr_gets_progress_lines() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    let o =
        stretchcap(&["simulate", "--scenario", "wrist", "--duration", "5", "--no-c3d", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<&str> = stderr.lines().collect();
    assert!(lines.iter().any(|l| l.starts_with("1000/1000 simulating wrist")), "{stderr:?}");
    assert!(!stderr.contains('\r') && !stderr.contains('\u{1b}'), "terminal drawing on a plain stderr: {stderr:?}");
}
