//! `stretchcap calibrate` on simulated takes: a model trained on one donning of the wrist is
//! calibrated to another from a labeled take and from a rest take; each writes a new model
//! whose card records the calibration (and `eval` reports it), the input model's files stay
//! as they were, and a take of another sensor, one too short or one without labels is
//! refused by name.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::path::Path;
use std::process::{Command, Output};

fn stretchcap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stretchcap")).args(args).output().unwrap()
}

fn ok(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap_or(serde_json::Value::Null)
}

fn refused(o: &Output, says: &[&str]) {
    assert!(!o.status.success(), "accepted: {}", String::from_utf8_lossy(&o.stdout));
    let e = String::from_utf8_lossy(&o.stderr);
    for s in says {
        assert!(e.contains(s), "the error does not say {s:?}: {e}");
    }
}

/// Simulates a take (labeled unless `label` is false) and returns its directory.
fn take(dir: &Path, scenario: &str, extra: &[&str], label: bool) -> String {
    let s = dir.to_str().unwrap().to_string();
    let mut args = vec!["simulate", "--scenario", scenario, "--no-c3d", "--quiet", "--out", &s];
    args.extend(extra);
    ok(&stretchcap(&args));
    if label {
        ok(&stretchcap(&["label", &s, "--quiet"]));
    }
    s
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect();
    out.sort();
    out
}

#[test]
fn a_model_is_calibrated_to_a_new_donning_from_mocap_or_rest_into_a_new_model() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path();
    let train = take(&p.join("train"), "wrist", &["--duration", "60", "--seed", "1"], true);
    let model = p.join("model");
    let m = model.to_str().unwrap();
    ok(&stretchcap(&["train", &train, "--model", "linear", "--out", m, "--quiet"]));
    let card: serde_json::Value = serde_json::from_slice(&std::fs::read(model.join("model.json")).unwrap()).unwrap();
    assert_eq!(card["rest_cells_pf"].as_array().map(Vec::len), Some(92), "the card records the rest baseline");
    let before = files(&model);

    let donned = ["--duration", "30", "--donning", "2"];
    let cal = take(&p.join("cal"), "wrist", &[&donned[..], &["--seed", "11"]].concat(), true);
    let test = take(&p.join("test"), "wrist", &[&donned[..], &["--seed", "12"]].concat(), true);
    let rest = take(&p.join("rest"), "wrist", &[&donned[..], &["--seed", "13", "--still"]].concat(), false);

    let by_mocap = p.join("by-mocap");
    let j = ok(&stretchcap(&["calibrate", m, "--session", &cal, "--out", by_mocap.to_str().unwrap(), "--json"]));
    assert_eq!(j["method"], "mocap_input_affine", "{j}");
    assert!(j["rows"].as_u64().unwrap() >= 40, "{j}");
    let [a, b] = [0, 1].map(|i| j["held_out_rms_mm"][i].as_f64().unwrap());
    assert!(b <= a, "the held-out rows got worse: {a} → {b}");

    let by_rest = p.join("by-rest");
    let j = ok(&stretchcap(&["calibrate", m, "--rest", &rest, "--out", by_rest.to_str().unwrap(), "--json"]));
    assert_eq!(j["method"], "rest_common", "{j}");
    assert!(j["rows"].as_u64().unwrap() >= 8, "{j}");

    // A rest take of the training donning as the reference; the new donning's rest is then
    // compared against it. A model last calibrated from mocap needs such a reference first.
    let rest0 = take(&p.join("rest0"), "wrist", &["--duration", "5", "--seed", "14", "--still"], false);
    let referenced = p.join("referenced");
    let r = referenced.to_str().unwrap();
    let j = ok(&stretchcap(&["calibrate", m, "--rest", &rest0, "--reference", "--out", r, "--json"]));
    assert_eq!(j["method"], "rest_reference", "{j}");
    let by_ref = p.join("by-reference");
    let b = by_ref.to_str().unwrap();
    let j = ok(&stretchcap(&["calibrate", r, "--rest", &rest, "--per-cell", "--out", b, "--json"]));
    assert_eq!(j["method"], "rest_baseline", "{j}");
    let card: serde_json::Value = serde_json::from_slice(&std::fs::read(by_ref.join("model.json")).unwrap()).unwrap();
    let methods: Vec<&str> =
        card["calibrations"].as_array().unwrap().iter().map(|c| c["method"].as_str().unwrap()).collect();
    assert_eq!(methods, ["rest_reference", "rest_baseline"], "{card}");
    let bm = by_mocap.to_str().unwrap();
    let o2 = p.join("o2").to_str().unwrap().to_string();
    refused(&stretchcap(&["calibrate", bm, "--rest", &rest, "--out", &o2]), &["labeled take", "--reference"]);

    for (dir, method) in [(&by_mocap, "mocap_input_affine"), (&by_rest, "rest_common"), (&by_ref, "rest_reference")] {
        let e = ok(&stretchcap(&["eval", dir.to_str().unwrap(), "--session", &test, "--json"]));
        assert_eq!(e["calibrations"][0]["method"], method, "{e}");
        assert!(e["mean_mm"].as_f64().unwrap().is_finite(), "{e}");
    }
    // The weight refits are for MLPs: a small one, refitted both ways into new models.
    let mlp = p.join("mlp");
    let mm = mlp.to_str().unwrap();
    ok(&stretchcap(&["train", &train, "--hidden", "32,32", "--epochs", "6", "--out", mm, "--quiet"]));
    let mlp_before = files(&mlp);
    for (method, recorded) in [("output-layer", "mocap_output_layer"), ("fine-tune", "mocap_fine_tune")] {
        let out = p.join(method);
        let o = out.to_str().unwrap();
        let j = ok(&stretchcap(&["calibrate", mm, "--session", &cal, "--method", method, "--out", o, "--json"]));
        assert_eq!(j["method"], recorded, "{j}");
        let [a, b] = [0, 1].map(|i| j["held_out_rms_mm"][i].as_f64().unwrap());
        assert!(b <= a, "{method}: the held-out rows got worse: {a} → {b}");
        let e = ok(&stretchcap(&["eval", o, "--session", &test, "--json"]));
        assert_eq!(e["calibrations"][0]["method"], recorded, "{e}");
        assert!(e["mean_mm"].as_f64().unwrap().is_finite(), "{e}");
        refused(
            &stretchcap(&["calibrate", m, "--session", &cal, "--method", method, "--out", o]),
            &["refits an MLP", "linear"],
        );
    }
    assert_eq!(files(&mlp), mlp_before, "a weight refit changed the input model");

    let plain =
        ok(&stretchcap(&["eval", m, "--session", &test, "--json", "--plot", p.join("e.svg").to_str().unwrap()]));
    assert_eq!(plain["calibrations"].as_array().map(Vec::len), Some(0), "{plain}");
    assert_eq!(files(&model), before, "the input model was changed");

    // Refusals, each naming the take and the reason.
    let other = take(&p.join("other"), "biceps", &["--duration", "8"], true);
    let o = p.join("o").to_str().unwrap().to_string();
    refused(&stretchcap(&["calibrate", m, "--session", &other, "--out", &o]), &["other", "another sensor"]);
    refused(
        &stretchcap(&["calibrate", m, "--session", &cal, "--seconds", "1", "--out", &o]),
        &["cal", "needs at least 20"],
    );
    refused(&stretchcap(&["calibrate", m, "--session", &rest, "--out", &o]), &["rest", "label"]);
    refused(&stretchcap(&["calibrate", m, "--session", &cal, "--out", m]), &["is the model being calibrated"]);
    assert_eq!(files(&model), before, "a refused calibration changed the input model");
}

/// A short `study calibration`: its table holds the in-session row and, pooled over the new
/// donnings, the uncalibrated, rest and per-method, per-length mocap rows, with the command
/// first.
#[test]
fn a_short_calibration_study_writes_every_case() {
    let tmp = tempfile::tempdir().unwrap();
    let work = tmp.path().join("study");
    let md = tmp.path().join("calibration.md");
    let args = ["study", "calibration", "--train-s", "40", "--test-s", "15", "--hidden", "32,32", "--epochs", "4"];
    let more = ["--new-donnings", "1", "--seconds", "5,10", "--work", work.to_str().unwrap(), "--out"];
    ok(&stretchcap(&[&args[..], &more[..], &[md.to_str().unwrap()]].concat()));
    let table = std::fs::read_to_string(&md).unwrap();
    assert!(table.starts_with("Made by `stretchcap study calibration --train-s 40"), "{table}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(md.with_extension("json")).unwrap()).unwrap();
    let cases: Vec<(String, String, f64)> = json["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let text = |k: &str| r[k].as_str().unwrap().to_string();
            (text("case"), text("method"), r["seconds"].as_f64().unwrap())
        })
        .collect();
    let mut want = vec![("in-session", "none", 0.0), ("uncalibrated", "none", 0.0)];
    for rest_s in [3.0, 5.0, 10.0] {
        for method in ["per-cell-vs-training-rows", "per-cell-vs-reference-take", "common-vs-reference-take"] {
            want.push(("rest", method, rest_s));
        }
    }
    for method in ["input-affine", "output-layer", "fine-tune"] {
        want.extend([("mocap", method, 5.0), ("mocap", method, 10.0)]);
    }
    let want: Vec<(String, String, f64)> = want.into_iter().map(|(c, m, s)| (c.into(), m.into(), s)).collect();
    assert_eq!(cases, want, "{json}");
    for r in json["rows"].as_array().unwrap() {
        let (mean, max) = (r["mean_mm"].as_f64().unwrap(), r["max_mm"].as_f64().unwrap());
        assert!(mean > 0.0 && mean <= max, "{r}");
    }
}

/// `study drift` on a minute's take with a pause at rest every 15 s: both cases are scored
/// on the first and last parts, and the tracking found the pauses (the first sets the
/// reference, the later ones follow the drift).
#[test]
fn a_short_drift_study_scores_both_cases_and_follows_the_drift_through_the_pauses() {
    let tmp = tempfile::tempdir().unwrap();
    let work = tmp.path().join("study");
    let md = tmp.path().join("drift.md");
    let args = ["study", "drift", "--train-s", "40", "--test-s", "15", "--hidden", "32,32", "--epochs", "4"];
    let more = ["--take-s", "60", "--part-s", "20", "--rest-pauses", "15,5", "--work", work.to_str().unwrap(), "--out"];
    ok(&stretchcap(&[&args[..], &more[..], &[md.to_str().unwrap()]].concat()));
    let table = std::fs::read_to_string(&md).unwrap();
    assert!(table.starts_with("Made by `stretchcap study drift --train-s 40"), "{table}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(md.with_extension("json")).unwrap()).unwrap();
    let rows = json["rows"].as_array().unwrap();
    let cases: Vec<&str> = rows.iter().map(|r| r["case"].as_str().unwrap()).collect();
    assert_eq!(cases, ["uncorrected", "drift-tracked"], "{json}");
    for r in rows {
        assert!(r["first_frames"].as_u64().unwrap() > 20 && r["last_frames"].as_u64().unwrap() > 20, "{r}");
        let ratio = r["last_mean_mm"].as_f64().unwrap() / r["first_mean_mm"].as_f64().unwrap();
        assert!((ratio - r["last_over_first"].as_f64().unwrap()).abs() < 0.01, "{r}");
    }
    assert!(rows[1]["drift_updates"].as_u64().unwrap() >= 1, "{json}");
}
