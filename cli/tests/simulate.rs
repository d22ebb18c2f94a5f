//! `stretchcap simulate` end to end: a complete session, reproducible from its seed, and
//! clear errors for bad arguments.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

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
    assert_eq!(sim["mocap_frames"], 720);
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
    let rounds = StreamReader::<TruthRound>::open(&a).unwrap().read_all().unwrap();
    assert_eq!(rounds.len() as u64, sim["rounds"].as_u64().unwrap());
    assert!(rounds.iter().all(|r| r.model_pf.len() == 92 && r.vertices_mm.len() > 1000));
    let mocap = StreamReader::<TruthMocapFrame>::open(&a).unwrap().read_all().unwrap();
    assert_eq!(mocap.len(), 720);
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
