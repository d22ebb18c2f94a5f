//! `stretchcap import mocap`: C3D and Motive CSV files become sessions whose `mocap_frames`
//! read like a recorded session's.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::process::Command;

use stretchcap_schemas::streams::MocapFrame;
use stretchcap_sessions::StreamReader;

fn stretchcap(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_stretchcap")).args(args).output().unwrap()
}

/// The simulator's C3D export, imported back, gives the frames the NatNet path recorded.
#[test]
fn a_simulated_takes_c3d_imports_to_its_mocap_frames() {
    let dir = tempfile::tempdir().unwrap();
    let (sim, imported) = (dir.path().join("sim"), dir.path().join("imported"));
    let o = stretchcap(&[
        "simulate",
        "--scenario",
        "wrist",
        "--duration",
        "4",
        "--seed",
        "5",
        "--out",
        sim.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let c3d = sim.join("mocap.c3d");
    let o = stretchcap(&["import", "mocap", c3d.to_str().unwrap(), "--out", imported.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let live = StreamReader::<MocapFrame>::open(&sim).unwrap().read_all().unwrap();
    let back = StreamReader::<MocapFrame>::open(&imported).unwrap().read_all().unwrap();
    assert_eq!(live.len(), back.len());
    let sorted = |f: &MocapFrame| {
        let mut p: Vec<[f32; 3]> = f.markers.iter().map(|m| [m.x_mm, m.y_mm, m.z_mm]).collect();
        p.sort_by(|a, b| a.partial_cmp(b).unwrap());
        p
    };
    for (a, b) in live.iter().zip(&back) {
        let (pa, pb) = (sorted(a), sorted(b));
        assert_eq!(pa.len(), pb.len(), "frame {}", a.frame.0);
        for (p, q) in pa.iter().zip(&pb) {
            assert!((0..3).all(|k| (p[k] - q[k]).abs() < 0.01), "frame {}: {p:?} vs {q:?}", a.frame.0);
        }
    }
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(imported.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["config"]["format"], "c3d");
    assert_eq!(manifest["config"]["rate_hz"], 100.0);

    // An imported session has no layout: `label` asks for one, then labels it like any other.
    let i = imported.to_str().unwrap();
    let o = stretchcap(&["label", i, "--json"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--layout"));
    let layout = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sensors/prototype-92.toml");
    let o = stretchcap(&["label", i, "--json", "--layout", layout.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["from_rounds"], false, "a mocap-only session is labeled per mocap frame");
    assert_eq!(j["frames"].as_u64().unwrap() as usize, back.len());
    assert!(j["tracks_assigned"].as_u64().unwrap() >= 18, "{j}");
}

#[test]
fn a_motive_csv_export_imports_and_bad_files_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("take.csv");
    std::fs::write(
        &csv,
        "Format Version,1.23,Take Name,t,Capture Frame Rate,120.000000,Export Frame Rate,120.000000,Length Units,Millimeters,Coordinate Space,Global\n\n\
,Type,Marker,Marker,Marker\n,Name,Unlabeled 1000,Unlabeled 1000,Unlabeled 1000\n,ID,1:1000,1:1000,1:1000\n,,Position,Position,Position\n\
Frame,Time (Seconds),X,Y,Z\n0,0.000000,1.5,2.5,3.5\n1,0.008333,1.6,2.5,3.5\n",
    )
    .unwrap();
    let out = dir.path().join("s");
    let o = stretchcap(&["import", "mocap", csv.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let frames = StreamReader::<MocapFrame>::open(&out).unwrap().read_all().unwrap();
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[1].markers[0].x_mm, 1.6);
    assert_eq!(frames[1].markers[0].track_id, 1);

    std::fs::write(&csv, "Format Version,1.23,Export Frame Rate,120\n,Type,Marker\n,Name,m\nFrame,Time (Seconds),X\n")
        .unwrap();
    let o = stretchcap(&["import", "mocap", csv.to_str().unwrap(), "--out", dir.path().join("t").to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("take.csv: line 4") && err.contains("no marker position columns"), "{err}");
    let o = stretchcap(&["import", "mocap", dir.path().join("x.trc").to_str().unwrap(), "--out", "unused"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("--format"));
}
