//! Every command that reports something has `--json`, which prints exactly one JSON
//! document on stdout: a script parses it whole (serde_json refuses trailing text).

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::path::Path;
use std::process::Command;

fn json(args: &[&str]) -> serde_json::Value {
    let o = Command::new(env!("CARGO_BIN_EXE_stretchcap")).args(args).output().unwrap();
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!("{args:?}: stdout is not one JSON document ({e}):\n{}", String::from_utf8_lossy(&o.stdout))
    })
}

#[test]
fn every_reporting_command_prints_one_json_document() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let r = |rel: &str| repo.join(rel).to_str().unwrap().to_string();
    let take = p("take");

    let v = json(&["simulate", "--scenario", "wrist", "--duration", "30", "--no-c3d", "--json", "--out", &take]);
    assert!(v.is_object());
    json(&["label", &take, "--fill", "--json"]);
    json(&["train", &take, "--model", "linear", "--json", "--out", &p("m")]);
    json(&["eval", &p("m"), "--session", &take, "--json"]);
    json(&["replay", &take, "--out", &p("replayed"), "--json"]);
    json(&["export", "xdf", &take, "--out", &p("take.xdf"), "--json"]);
    let v = json(&["inspect", &take, "--json"]);
    assert!(v["streams"].is_array());
    let v = json(&["config", "check", &r("config/sessions/example.toml"), "--json"]);
    assert_eq!(v["ok"], true);
    json(&["layout", "check", &r("config/sensors/prototype-92.toml"), "--json"]);
    json(&["template", "layout", &r("config/sensors/prototype-92.toml"), "--out", &p("t.csv"), "--json"]);
    let v =
        json(&["import", "mocap", &r("formats/tests/data/sample_01_Eb015pr.c3d"), "--out", &p("imported"), "--json"]);
    assert!(v["import"]["frames"].as_u64().unwrap() > 0, "{v}");
    std::fs::write(p("sq.obj"), "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n").unwrap();
    std::fs::write(p("h.csv"), "vertex,x,y,z\n0,0,0,0\n2,1,1,0.5\n").unwrap();
    let v = json(&["mesh", "deform", "--mesh", &p("sq.obj"), "--handles", &p("h.csv"), "--out", &p("d.obj"), "--json"]);
    assert_eq!(v["result"]["vertices"], 4);
    let layout = r("config/sensors/prototype-92.toml");
    let v = json(&["layout", "mesh", &layout, "--out", &p("rest.obj"), "--json"]);
    assert!(v["vertices"].as_u64().unwrap() > 0, "{v}");
    let v = json(&["layout", "matrix", &layout, "--out", &p("m.csv"), "--json"]);
    assert_eq!(v["cells"], 92, "{v}");
    let v = json(&["layout", "export", &layout, "--out", &p("fab"), "--json"]);
    assert_eq!(v["wrote"].as_array().unwrap().len(), 5, "{v}");
    let v = json(&["layout", "ghosting", &layout, "--out", &p("ghost.svg"), "--json"]);
    assert!(v["naive_ghost_cells"].as_u64().unwrap() > 0, "{v}");
    let v = json(&["sim", "figure", "--scenario", "wrist", "--duration", "5", "--out", &p("wrist.svg"), "--json"]);
    assert_eq!(v["scenario"], "wrist", "{v}");
}

/// Every bench's `--json`: one document with the bench's name, the peak resident memory
/// and its figures (the fields scripts read). Small sizes: figures, not timings, are
/// checked here (benchmarks stay out of the tests' assertions).
#[test]
fn every_bench_prints_one_json_document_with_its_figures() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let layout = repo.join("config/sensors/paper-3x2.toml");
    let bench = |args: &[&str]| {
        let v = json(&[&["bench"][..], args, &["--json"]].concat());
        assert_eq!(v["bench"], args[0], "{v}");
        assert!(v["peak_rss_mb"].as_f64().unwrap() > 1.0, "{v}");
        v
    };
    let v = bench(&["store", "--rows", "5000"]);
    assert!(v["write_rows_per_s"].as_f64().unwrap() > 0.0 && v["rows"] == 5000, "{v}");
    let v = bench(&["sensor", layout.to_str().unwrap(), "--rounds", "20"]);
    assert_eq!(v["layouts"][0]["cells"], 6, "{v}");
    let v = bench(&["acquisition", "--scenario", "wrist", "--seconds", "3", "--repeats", "2"]);
    assert!(v["x_paper"].as_f64().unwrap() > 0.0, "{v}");
    assert_eq!(v["wall_s_runs"].as_array().map(Vec::len), Some(2), "{v}");
    assert_eq!(v["lost"], 0, "{v}");
    let v = bench(&["acquisition", "--rig", "large", "--seconds", "2"]);
    assert_eq!(
        (v["rig"].as_str(), v["boards"].as_u64(), v["markers_per_frame"].as_u64()),
        (Some("large"), Some(4), Some(200)),
        "{v}"
    );
    assert!((v["mocap_hz"].as_f64().unwrap() - 360.0).abs() < 5.0, "{v}");
    assert!(v["x_real_time"].as_f64().unwrap() > 0.0 && v["lost"] == 0, "{v}");
    let v = bench(&["sim", "wrist", "--seconds", "2"]);
    assert_eq!(v["scenarios"][0]["scenario"], "wrist", "{v}");
    let v = bench(&["label", "--frames", "600"]);
    assert!(v["right_percent"].as_f64().unwrap() > 50.0, "{v}");
    let v = bench(&["train", "--rows", "600", "--hidden", "64,64", "--steps", "2", "--predictions", "5"]);
    for field in ["step_ms", "epoch_s", "infer_ms_median"] {
        assert!(v[field].as_f64().unwrap() > 0.0, "{field}: {v}");
    }
    let v = bench(&["live", "--scenario", "wrist", "--frames", "5", "--sizes", "64,64"]);
    let models = v["models"].as_array().unwrap();
    assert_eq!(models[0]["hidden"], serde_json::json!([64, 64]), "{v}");
    assert_eq!((models[0]["precision"].as_str(), models[1]["precision"].as_str()), (Some("f32"), Some("q8")), "{v}");
    assert_eq!(models[1]["hidden"], serde_json::json!([64, 64]), "{v}");
    assert!(models[1]["weights_mb"].as_f64() < models[0]["weights_mb"].as_f64(), "q8 reads fewer bytes: {v}");
    assert_eq!(models[2]["hidden"], serde_json::json!([]), "{v}");
    for field in ["median", "p99", "max"] {
        assert!(models[0]["total_ms"][field].as_f64().unwrap() > 0.0, "{field}: {v}");
    }
    assert!(models[0]["predict_ms_median"].as_f64().is_some() && models[0]["deform_ms_median"].as_f64().is_some());
    let v = bench(&["sessions", "--count", "30", "--page", "7", "--repeats", "3"]);
    assert_eq!(v["sessions"], 30, "{v}");
    assert!(v["listing_ms_p95"].as_f64().unwrap() > 0.0, "{v}");
    let v = bench(&["deform", "--iterations", "2"]);
    assert_eq!(v["methods"].as_array().unwrap().len(), 2, "{v}");
}
