//! The Python package (`python/`) against the binary's own output: a model trained here and
//! read by `stretchcap.load_model` predicts what the Rust model predicted live, within
//! 1e-4 mm, for each model kind (and through its torch module where PyTorch is installed).

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::process::{Command, Output};

fn stretchcap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stretchcap")).args(args).output().unwrap()
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Runs `tests/python/SCRIPT ARGS` with the repo's package (`python/`) on the path and
/// returns the one JSON object it prints.
fn python_json(script: &str, args: &[String]) -> serde_json::Value {
    let repo = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let out = Command::new("python3")
        .arg(format!("{repo}/tests/python/{script}"))
        .args(args)
        .env("PYTHONPATH", format!("{repo}/python"))
        .output()
        .unwrap_or_else(|e| panic!("cannot run python3 ({e}); run scripts/install.sh"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{script} failed (scripts/install.sh installs its modules):\n{stderr}");
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{script} printed no JSON ({e})"))
}

#[test]
fn load_model_in_python_reproduces_the_rust_models_predictions() {
    let tmp = tempfile::tempdir().unwrap();
    let path = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let take = path("take");
    ok(&stretchcap(&["simulate", "--scenario", "wrist", "--duration", "30", "--no-c3d", "--quiet", "--out", &take]));
    ok(&stretchcap(&["label", &take, "--fill", "--quiet"]));
    let mut pairs = Vec::new();
    for (kind, extra) in [
        ("mlp", &["--hidden", "48,32", "--epochs", "3", "--batch", "32"][..]),
        ("linear", &[][..]),
        ("svr", &["--svr", "10:0.01:0.1"][..]),
    ] {
        let (model, replayed) = (path(&format!("m-{kind}")), path(&format!("r-{kind}")));
        ok(&stretchcap(&[&["train", &take, "--model", kind, "--out", &model][..], extra].concat()));
        ok(&stretchcap(&["replay", &take, "--out", &replayed, "--model", &model, "--quiet"]));
        pairs.push(model);
        pairs.push(replayed);
    }
    let report = python_json("load_model.py", &pairs);
    eprintln!("{report}");
    if report["torch"].is_null() {
        eprintln!("PyTorch is not installed: the torch modules were not checked (pip install torch)");
    }
    for (dir, row) in report["models"].as_object().unwrap() {
        assert!(row["rounds"].as_u64().unwrap() > 100, "{dir}: {row}");
        assert!(row["numpy_max_diff_mm"].as_f64().unwrap() < 1e-4, "{dir}: {row}");
        if let Some(t) = row["torch_max_diff_mm"].as_f64() {
            assert!(t < 1e-4, "{dir}: {row}");
        }
    }
}

/// `export xdf` as labs read XDF: pyxdf, with its default clock synchronization and
/// dejittering, gets every sample and timestamp of the cell, synchronized and mocap streams.
#[test]
fn pyxdf_reads_an_exported_session_with_identical_samples_and_times() {
    let tmp = tempfile::tempdir().unwrap();
    let take = tmp.path().join("take");
    let xdf = tmp.path().join("take.xdf");
    ok(&stretchcap(&[
        "simulate",
        "--scenario",
        "wrist",
        "--duration",
        "10",
        "--no-c3d",
        "--quiet",
        "--out",
        take.to_str().unwrap(),
    ]));
    let o = stretchcap(&["export", "xdf", take.to_str().unwrap(), "--out", xdf.to_str().unwrap(), "--json"]);
    ok(&o);
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let read =
        python_json("xdf_roundtrip.py", &[take.to_str().unwrap().to_string(), xdf.to_str().unwrap().to_string()]);
    eprintln!("{read}");
    for s in summary["streams"].as_array().unwrap() {
        let name = s["name"].as_str().unwrap();
        assert!(s["samples"].as_u64().unwrap() > 50, "{s}");
        assert_eq!(read[name]["samples"], s["samples"], "{name}");
        assert_eq!(read[name]["channels"], s["channels"], "{name}");
    }
    assert_eq!(read["cell_frames"]["units"], serde_json::json!(["pF"]));
}
