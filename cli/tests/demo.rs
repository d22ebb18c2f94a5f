//! `stretchcap demo`, shortened: two takes through the board emulator's pty and the mocap
//! emulator's UDP, labeled, three models trained, the test take reconstructed live, scored
//! and replayed. The table must be there, finite and sane, and the replay must reproduce
//! the live reconstruction bit for bit (the demo itself fails otherwise).

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::process::Command;

use stretchcap_schemas::streams::{CellFrame, ReconstructedMesh, ReconstructionLatency};
use stretchcap_sessions::StreamReader;

#[test]
fn a_short_demo_records_trains_reconstructs_live_and_reports() {
    let exe = env!("CARGO_BIN_EXE_stretchcap");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let o = Command::new(exe)
        .args(["demo", "--train-s", "30", "--test-s", "12", "--epochs", "15", "--quiet", "--json"])
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    // `--json`: the report as one document.
    let report: serde_json::Value = serde_json::from_str(&stdout).expect("demo --json printed one JSON document");
    eprintln!("{}", std::fs::read_to_string(out.join("accuracy.md")).unwrap());
    for model in ["mlp", "linear", "svr"] {
        let row = report["rows"].as_array().unwrap().iter().find(|r| r["model"] == model).expect(model);
        let s = &row["stats"];
        let (mean, std, max) =
            (s["mean_mm"].as_f64().unwrap(), s["std_mm"].as_f64().unwrap(), s["max_mm"].as_f64().unwrap());
        assert!(mean.is_finite() && mean > 0.0 && mean < 15.0, "{model}: mean {mean} mm");
        assert!(std >= 0.0 && max >= mean, "{model}: {row}");
    }
    let same = &report["replay_identical"];
    assert_eq!(same[0], same[1], "the replay reproduced {same} meshes");
    for f in ["report.html", "accuracy.md", "plots/mlp-error.svg", "models/mlp/model.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // Every round the board delivered live was reconstructed, and its latency recorded.
    let test = out.join("test");
    let cells = StreamReader::<CellFrame>::open(&test).unwrap().read_all().unwrap();
    let meshes = StreamReader::<ReconstructedMesh>::open(&test).unwrap().read_all().unwrap();
    let latency = StreamReader::<ReconstructionLatency>::open(&test).unwrap().read_all().unwrap();
    assert!(cells.len() >= 60, "{} cell frames in 12 s", cells.len());
    assert_eq!(meshes.len(), cells.len());
    assert_eq!(latency.len(), cells.len());
    assert!(latency.iter().all(|l| l.latency_ns >= l.predict_ns + l.deform_ns));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("<svg") && html.contains("mlp"), "the report has no plots");

    // The report as a browser draws it: headless Chromium's DOM holds the surface figure,
    // its triangles and the markers (dots) beside the predictions (rings).
    let profile = tempfile::tempdir().unwrap();
    let dom = Command::new("chromium")
        .args(["--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run", "--dump-dom"])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg(format!("file://{}", out.join("report.html").display()))
        .output()
        .expect("chromium (scripts/install.sh installs it)");
    let dom = String::from_utf8_lossy(&dom.stdout);
    let figure = dom.split("<figure id=\"surface\">").nth(1).expect("the page has no surface figure");
    let figure = &figure[..figure.find("</figure>").unwrap()];
    let triangles = figure.matches("<polygon").count();
    let circles = figure.matches("<circle").count();
    eprintln!("surface figure: {triangles} triangles, {circles} markers and predictions");
    assert!(triangles > 2 * 1000, "{triangles} triangles in two panels");
    assert!(circles >= 2 * 21, "{circles} dots and rings for 21 markers in two panels");
    let figure = |id: &str| {
        let f = dom.split(&format!("<figure id=\"{id}\">")).nth(1).unwrap_or_else(|| panic!("no figure {id}"));
        f[..f.find("</figure>").unwrap()].to_string()
    };
    assert!(figure("marker-errors").matches("<circle").count() >= 2 * 21, "each marker on the layout");
    assert!(figure("cell-traces").matches("<polyline").count() >= 92, "a trace per cell");
}
