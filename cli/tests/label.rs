//! `stretchcap label` on a simulated session: JSON summary, streams and manifest note,
//! assignments against the simulator's truth, corrections re-run, and the report pictures.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::process::Command;

use stretchcap_schemas::streams::{LabelAssignment, LabelStatus, LabeledFrame, TruthTrack};
use stretchcap_sessions::{Manifest, StreamReader};

fn stretchcap(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_stretchcap")).args(args).output().unwrap()
}

#[test]
fn label_a_simulated_session_then_correct_it() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim");
    let s = sim.to_str().unwrap();
    let o = stretchcap(&["simulate", "--scenario", "wrist", "--duration", "30", "--seed", "2", "--no-c3d", "--out", s]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = dir.path().join("report");
    let o = stretchcap(&["label", s, "--json", "--report", report.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in ["tracks_in", "tracks_assigned", "outliers", "frames", "frames_kept", "frames_filled"] {
        assert!(j[key].is_u64(), "{key} missing in {j}");
    }
    assert!(j["from_rounds"].as_bool().unwrap());
    assert_eq!(j["frames_filled"], 0);

    // Each assigned piece against the truth segment it lies in.
    let rows = StreamReader::<LabelAssignment>::open(&sim).unwrap().read_all().unwrap();
    let truth = StreamReader::<TruthTrack>::open(&sim).unwrap().read_all().unwrap();
    let (mut right, mut wrong) = (0u64, 0u64);
    for r in rows.iter().filter(|r| r.vertex.is_some()) {
        let t = truth
            .iter()
            .find(|t| {
                t.track_id == r.track_id && t.first_frame.0 <= r.first_frame.0 && r.first_frame.0 <= t.last_frame.0
            })
            .unwrap();
        if t.vertex == r.vertex {
            right += u64::from(r.frames);
        } else {
            wrong += u64::from(r.frames);
        }
    }
    assert!(wrong * 1000 <= right, "{wrong} observations on the wrong vertex, {right} right");
    let frames = StreamReader::<LabeledFrame>::open(&sim).unwrap().read_all().unwrap();
    assert_eq!(frames.len() as u64, j["frames"].as_u64().unwrap());
    assert_eq!(frames.iter().filter(|f| f.kept).count() as u64, j["frames_kept"].as_u64().unwrap());
    let m = Manifest::read(&sim).unwrap();
    assert_eq!(m.derived["label"]["summary"]["pieces"], j["pieces"]);
    for f in ["label-bars-before.svg", "label-bars-after.svg", "marker-traces.svg"] {
        assert!(std::fs::read_to_string(report.join(f)).unwrap().starts_with("<svg"), "{f}");
    }

    // Reject the longest assigned piece's track and fill: the streams are replaced.
    let longest = rows.iter().filter(|r| r.status == LabelStatus::Assigned).max_by_key(|r| r.frames).unwrap();
    let corrections = dir.path().join("fix.toml");
    std::fs::write(&corrections, format!("[[reject]]\ntrack = {}\n", longest.track_id)).unwrap();
    let o = stretchcap(&["label", s, "--json", "--fill", "--corrections", corrections.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let again: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(again["rejected"].as_u64().unwrap() >= 1);
    assert!(again["frames_filled"].as_u64().unwrap() > 0);
    assert!(again["frames_kept"].as_u64().unwrap() > j["frames_kept"].as_u64().unwrap());
    let rows_again = StreamReader::<LabelAssignment>::open(&sim).unwrap().read_all().unwrap();
    assert_eq!(rows_again.len() as u64, again["pieces"].as_u64().unwrap(), "the old rows were replaced");
    assert!(rows_again.iter().filter(|r| r.track_id == longest.track_id).all(|r| r.status == LabelStatus::Rejected));

    // A bad corrections file is named.
    std::fs::write(&corrections, "[[reject]]\ntrak = 3\n").unwrap();
    let o = stretchcap(&["label", s, "--corrections", corrections.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("fix.toml") && err.contains("trak"), "{err}");
}
