//! `stretchcap train` and `eval` on simulated, labeled sessions: every model kind trains
//! and evaluates with the documented JSON; the MLP resumes a killed run from its checkpoint
//! to the same weights as an uninterrupted run; a model refuses another sensor's session.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;

use stretchcap_schemas::streams::TrainingEpoch;
use stretchcap_sessions::StreamReader;

fn stretchcap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stretchcap")).args(args).output().unwrap()
}

fn ok(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap_or(serde_json::Value::Null)
}

fn labeled(dir: &Path, scenario: &str, seconds: &str, seed: &str) -> String {
    let s = dir.to_str().unwrap().to_string();
    ok(&stretchcap(&[
        "simulate",
        "--scenario",
        scenario,
        "--duration",
        seconds,
        "--seed",
        seed,
        "--no-c3d",
        "--quiet",
        "--out",
        &s,
    ]));
    ok(&stretchcap(&["label", &s, "--fill", "--quiet"]));
    s
}

const TINY: [&str; 6] = ["--hidden", "48,48", "--batch", "32", "--lr", "0.001"];

#[test]
fn every_model_trains_evaluates_and_a_killed_mlp_run_resumes_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    let train = labeled(&tmp.path().join("train"), "elbow", "60", "3");
    let test = labeled(&tmp.path().join("test"), "elbow", "20", "4");

    for kind in ["linear", "svr", "mlp"] {
        let out = tmp.path().join(format!("m-{kind}"));
        let o = out.to_str().unwrap();
        let mut args = vec!["train", &train, "--model", kind, "--out", o, "--json", "--epochs", "8"];
        args.extend(TINY);
        if kind == "svr" {
            args.extend(["--svr", "10:0.01:0.05"]);
        }
        let j = ok(&stretchcap(&args));
        assert!(j["train_rows"].as_u64().unwrap() > 300, "{j}");
        assert!(j["validation_mean_mm"].as_f64().unwrap() < 15.0, "{kind}: {j}");
        assert!(out.join("model.json").is_file() && out.join("weights.safetensors").is_file());
        assert!(!out.join("checkpoint").exists(), "the checkpoint is removed once the model is written");
        let epochs = StreamReader::<TrainingEpoch>::open(&out).unwrap().read_all().unwrap();
        assert_eq!(epochs.len(), if kind == "mlp" { 8 } else { 1 }, "{kind}: one recorded row per epoch/candidate");

        let e = ok(&stretchcap(&["eval", o, "--session", &test, "--json"]));
        for key in ["frames", "mean_mm", "std_mm", "max_mm"] {
            assert!(e[key].is_number(), "{key} missing in {e}");
        }
        assert_eq!(e["model"], kind);
        let per_marker = e["per_marker_mean_mm"].as_array().unwrap();
        assert_eq!(per_marker.len(), 21);
        let mean = e["mean_mm"].as_f64().unwrap();
        assert!(mean > 0.0 && mean < 15.0, "{kind}: mean {mean} mm");
        assert!(e["max_mm"].as_f64().unwrap() >= mean);
        let plot = std::fs::read_to_string(e["plot"].as_str().unwrap()).unwrap();
        assert!(plot.starts_with("<svg") && plot.contains("polyline"));
        // Loaded twice, the same model gives the same numbers.
        let again = ok(&stretchcap(&["eval", o, "--session", &test, "--json"]));
        assert_eq!(again["mean_mm"], e["mean_mm"]);
    }

    // An MLP saved to predict in q8: its card says so, eval reports it and comes within a
    // hair of the same weights in f32; a baseline refuses q8 before it trains.
    let q8 = tmp.path().join("m-q8");
    let q = q8.to_str().unwrap();
    let mut args = vec!["train", &train, "--out", q, "--epochs", "8", "--precision", "q8", "--quiet"];
    args.extend(TINY);
    ok(&stretchcap(&args));
    let card: serde_json::Value = serde_json::from_slice(&std::fs::read(q8.join("model.json")).unwrap()).unwrap();
    assert_eq!(card["inference_precision"], "q8");
    let e_q8 = ok(&stretchcap(&["eval", q, "--session", &test, "--json"]));
    let e_f32 = ok(&stretchcap(&["eval", q, "--session", &test, "--precision", "f32", "--json"]));
    assert_eq!((e_q8["precision"].as_str(), e_f32["precision"].as_str()), (Some("q8"), Some("f32")));
    let (a, b) = (e_q8["mean_mm"].as_f64().unwrap(), e_f32["mean_mm"].as_f64().unwrap());
    assert!(a != b && (a - b).abs() < 0.02 * b, "q8 {a} mm against f32 {b} mm");
    let o = stretchcap(&["train", &train, "--model", "linear", "--precision", "q8", "--out", q, "--quiet"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("q8") && err.contains("linear"), "{err}");
    assert!(q8.join("model.json").is_file(), "a refused run leaves the model it would have replaced");

    // An uninterrupted run, then the same run killed after its second checkpoint and rerun.
    let straight = tmp.path().join("straight");
    let mut args =
        vec!["train", &train, "--out", straight.to_str().unwrap(), "--epochs", "30", "--patience", "30", "--quiet"];
    args.extend(TINY);
    ok(&stretchcap(&args));
    let killed = tmp.path().join("killed");
    let k = killed.to_str().unwrap();
    let mut args = vec!["train", &train, "--out", k, "--epochs", "30", "--patience", "30", "--checkpoint-every", "1"];
    args.extend(TINY);
    let mut child = Command::new(env!("CARGO_BIN_EXE_stretchcap"))
        .args(&args)
        .arg("--quiet")
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let state = killed.join("checkpoint").join("state.json");
    let mut waited = 0;
    while !std::fs::read_to_string(&state).is_ok_and(|s| s.contains("\"epoch\": 3")) {
        assert!(waited < 6000, "no checkpoint of epoch 3 after 60 s");
        if child.try_wait().unwrap().is_some() {
            panic!("the run finished before it could be killed; make it longer");
        }
        std::thread::sleep(Duration::from_millis(10));
        waited += 1;
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!killed.join("model.json").exists());
    let o = stretchcap(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains("resumed from the checkpoint of epoch"), "{said}");
    assert_eq!(
        std::fs::read(straight.join("weights.safetensors")).unwrap(),
        std::fs::read(killed.join("weights.safetensors")).unwrap(),
        "the resumed run ends with the uninterrupted run's weights"
    );

    // A model of the 92-cell sleeve refuses the 6-cell patch.
    let other = tmp.path().join("other");
    let other = other.to_str().unwrap();
    ok(&stretchcap(&["simulate", "--scenario", "poke", "--duration", "10", "--no-c3d", "--quiet", "--out", other]));
    let o = stretchcap(&["eval", tmp.path().join("m-linear").to_str().unwrap(), "--session", other, "--json"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("trained for another sensor") && err.contains("layout"), "{err}");
}

#[test]
fn a_short_predictor_study_writes_its_table_with_the_command() {
    let tmp = tempfile::tempdir().unwrap();
    let work = tmp.path().join("study");
    let md = tmp.path().join("predictors.md");
    let o = stretchcap(&[
        "study",
        "predictors",
        "--scenarios",
        "wrist",
        "--models",
        "linear,mlp",
        "--train-s",
        "40",
        "--test-s",
        "15",
        "--hidden",
        "32,32",
        "--epochs",
        "4",
        "--work",
        work.to_str().unwrap(),
        "--out",
        md.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = std::fs::read_to_string(&md).unwrap();
    assert!(table.starts_with("Made by `stretchcap study predictors --scenarios wrist"), "{table}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(md.with_extension("json")).unwrap()).unwrap();
    assert!(json["command"].as_str().unwrap().starts_with("stretchcap study predictors --scenarios wrist"));
    let models: Vec<&str> = json["rows"].as_array().unwrap().iter().map(|r| r["model"].as_str().unwrap()).collect();
    assert_eq!(models, ["linear", "mlp", "mlp"]);
    let precisions: Vec<&str> =
        json["rows"].as_array().unwrap().iter().map(|r| r["precision"].as_str().unwrap()).collect();
    assert_eq!(precisions, ["f32", "f32", "q8"], "the MLP is scored again in q8");
    assert_eq!(json["rows"][1]["hidden"], "32,32");
    assert!(json["rows"][0]["mean_mm"].as_f64().unwrap() > 0.0);
    let rows: Vec<&str> = table.lines().filter(|l| l.starts_with("| wrist |")).collect();
    assert_eq!(rows.len(), 3, "{table}");
    for (row, model) in rows.iter().zip(["linear", "mlp", "mlp (q8)"]) {
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        assert_eq!(cells[2], model);
        let mean: f64 = cells[3].parse().unwrap();
        assert!(mean > 0.0 && mean < 30.0, "{row}");
    }
    // A second run reuses the labeled sessions (same scenario, seed, duration).
    let before = std::fs::metadata(work.join("wrist-train/manifest.json")).unwrap().modified().unwrap();
    let o = stretchcap(&[
        "study",
        "predictors",
        "--scenarios",
        "wrist",
        "--models",
        "linear",
        "--train-s",
        "40",
        "--test-s",
        "15",
        "--work",
        work.to_str().unwrap(),
        "--out",
        md.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(before, std::fs::metadata(work.join("wrist-train/manifest.json")).unwrap().modified().unwrap());
    // ... and keeps the models an earlier run finished with the same settings: the MLP's
    // weights are not written again, and its row is the same.
    let weights = work.join("wrist-train/models/mlp/weights.safetensors");
    let before = std::fs::metadata(&weights).unwrap().modified().unwrap();
    let again = tmp.path().join("again.md");
    let args = ["study", "predictors", "--scenarios", "wrist", "--models", "linear,mlp", "--train-s", "40"];
    let more = ["--test-s", "15", "--hidden", "32,32", "--epochs", "4", "--work", work.to_str().unwrap()];
    let o = stretchcap(&[&args[..], &more[..], &["--out", again.to_str().unwrap(), "--json"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(before, std::fs::metadata(&weights).unwrap().modified().unwrap(), "the MLP was trained again");
    // `--json`: the table's JSON on stdout, one document, with where both files went.
    let printed: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(printed["json_path"], again.with_extension("json").to_str().unwrap());
    assert_eq!(printed["markdown_path"], again.to_str().unwrap());
    let row = |p: &std::path::Path| {
        let j: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p.with_extension("json")).unwrap()).unwrap();
        j["rows"][1].clone()
    };
    assert_eq!(row(&again), json["rows"][1]);
    assert_eq!(printed["rows"][1], json["rows"][1]);
}
