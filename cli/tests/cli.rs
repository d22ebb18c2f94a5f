//! The CLI's contracts: `inspect --json` shape, `config check` errors.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::process::Command;

use stretchcap_schemas::FrameIndex;
use stretchcap_schemas::HostTimeNs;
use stretchcap_schemas::streams::{MocapFrame, MocapMarker};
use stretchcap_sessions::{Anchors, FlushPolicy, Session};

fn stretchcap(args: &[&str]) -> std::process::Output {
    match Command::new(env!("CARGO_BIN_EXE_stretchcap")).args(args).output() {
        Ok(o) => o,
        Err(e) => panic!("cannot run stretchcap: {e}"),
    }
}

fn new_session(dir: &std::path::Path) -> Result<std::sync::Arc<Session>, Box<dyn std::error::Error>> {
    Ok(Session::create(
        dir,
        serde_json::json!({}),
        Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 },
        FlushPolicy::default(),
    )?)
}

#[test]
fn inspect_json_is_the_documented_interface() -> Result<(), Box<dyn std::error::Error>> {
    let tmp = tempfile::tempdir()?;
    let dir = tmp.path().join("s");
    let session = new_session(&dir)?;
    let mut w = session.writer::<MocapFrame>()?;
    for i in 0..10u64 {
        let marker = MocapMarker { track_id: 1, x_mm: 0.0, y_mm: 0.0, z_mm: 0.0, residual_mm: 0.0, labeled: true };
        w.append(
            MocapFrame {
                frame: FrameIndex(i),
                mocap_time_s: 0.0,
                transmit_time_s: 0.003,
                host_time_ns: HostTimeNs(100 + i),
                markers: vec![marker],
            },
            HostTimeNs(i),
        )?;
    }
    drop(w); // not closed: inspect must recover the WAL
    drop(session);
    let out = stretchcap(&["inspect", dir.to_str().ok_or("path")?, "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)?;
    let s = &v["streams"][0];
    assert_eq!(s["name"], "mocap_frames");
    assert_eq!(s["rows"], 10);
    assert_eq!(s["segments"], 1);
    assert_eq!(s["first_ns"], 100);
    assert_eq!(s["last_ns"], 109);
    assert_eq!(v["recovered_rows"], 10);
    // The human form works too.
    let out = stretchcap(&["inspect", dir.to_str().ok_or("path")?]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("mocap_frames"));
    Ok(())
}

#[test]
fn config_check_accepts_the_examples_and_points_at_errors() -> Result<(), Box<dyn std::error::Error>> {
    let example = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/sessions/example.toml");
    let out = stretchcap(&["config", "check", example]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));

    let tmp = tempfile::tempdir()?;
    let bad = tmp.path().join("bad.toml");
    std::fs::write(
        &bad,
        std::fs::read_to_string(example)?.replace("baud = 115200", "baud = 115200\nparity = \"even\""),
    )?;
    let out = stretchcap(&["config", "check", bad.to_str().ok_or("path")?]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml:"), "{err}");
    assert!(err.contains("sources.board"), "{err}");
    assert!(err.contains("parity"), "{err}");
    Ok(())
}

#[test]
fn inspect_of_a_missing_session_names_it() {
    let out = stretchcap(&["inspect", "/nonexistent/session"]);
    assert_eq!(out.status.code(), Some(3), "not found");
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/session"));
}

/// The README's exit codes: usage 2, not found 3, unreachable 5, failed 1.
#[test]
fn exit_codes_say_why_a_command_failed() {
    assert_eq!(stretchcap(&["inspekt"]).status.code(), Some(2), "usage");
    assert_eq!(stretchcap(&["train", "--epochs", "many", "S"]).status.code(), Some(2), "usage");
    let closed = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
    let out = stretchcap(&["ctl", "--server", &format!("http://{closed}"), "status"]);
    assert_eq!(out.status.code(), Some(5), "unreachable: {}", String::from_utf8_lossy(&out.stderr));
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[session]\nname = 5\n").unwrap();
    let out = stretchcap(&["config", "check", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "failed: {}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn layout_check_json_matrix_and_exports() -> Result<(), Box<dyn std::error::Error>> {
    let layout = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/sensors/prototype-92.toml");
    let out = stretchcap(&["layout", "check", layout, "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)?;
    assert_eq!(v["cells"], 92);
    assert_eq!((v["top_strips"].as_u64(), v["bottom_strips"].as_u64()), (Some(12), Some(12)));
    assert_eq!((v["rows_m1"].as_u64(), v["rank"].as_u64()), (Some(92), Some(92)));
    assert!(v["rows_m2"].as_u64().unwrap_or(0) > 0);
    assert!(v["condition"].as_f64().unwrap_or(0.0) >= 1.0);
    assert!(v["vertices"].as_u64().unwrap_or(0) > 92 && v["triangles"].as_u64().unwrap_or(0) > 92);
    assert_eq!(v["markers"], 21);
    assert_eq!(v["cell_strips"].as_array().map(Vec::len), Some(92));

    let tmp = tempfile::tempdir()?;
    let csv = tmp.path().join("m.csv");
    let out = stretchcap(&["layout", "matrix", layout, "--out", csv.to_str().ok_or("path")?]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&csv)?;
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1 + 168, "a header and one line per measurement");
    assert_eq!(lines[0].split(',').count(), 2 + 92);
    assert!(lines[1..].iter().all(|l| l.split(',').skip(2).all(|e| e == "0" || e == "1")));

    let dir = tmp.path().join("export");
    let out = stretchcap(&["layout", "export", layout, "--out", dir.to_str().ok_or("path")?]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for f in ["schedule.csv", "schedule.json", "etch-top.svg", "etch-bottom.svg", "outline-cut.svg"] {
        assert!(std::fs::metadata(dir.join(f))?.len() > 100, "{f}");
    }
    let schedule: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("schedule.json"))?)?;
    assert_eq!(schedule.as_array().map(Vec::len), Some(168));

    let obj = tmp.path().join("m.obj");
    let out = stretchcap(&["layout", "mesh", layout, "--out", obj.to_str().ok_or("path")?]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::read_to_string(&obj)?.lines().any(|l| l.starts_with("f ")));
    Ok(())
}

#[test]
fn a_bad_layout_file_names_itself() -> Result<(), Box<dyn std::error::Error>> {
    let tmp = tempfile::tempdir()?;
    let bad = tmp.path().join("open.toml");
    let good = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../config/sensors/paper-3x2.toml"))?;
    std::fs::write(&bad, good.replace("[0.0, 60.0], [0.0, 0.0]]", "[0.0, 60.0]]"))?;
    let out = stretchcap(&["layout", "check", bad.to_str().ok_or("path")?]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("open.toml") && err.contains("outline is open"), "{err}");
    Ok(())
}

#[test]
fn inspect_into_a_closed_pipe_ends_quietly() -> Result<(), Box<dyn std::error::Error>> {
    // `stretchcap inspect S | head -1` where the reader has already gone: EPIPE on the
    // first write, which must not be a panic.
    let tmp = tempfile::tempdir()?;
    let dir = tmp.path().join("s");
    let session = new_session(&dir)?;
    session.close(serde_json::json!({}))?;
    drop(session);
    for json in [false, true] {
        let (reader, writer) = std::io::pipe()?;
        drop(reader);
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_stretchcap"));
        cmd.args(["inspect", dir.to_str().ok_or("path")?]);
        if json {
            cmd.arg("--json");
        }
        let out = cmd.stdout(writer).stderr(std::process::Stdio::piped()).output()?;
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success() && !stderr.contains("panicked"), "json {json}: {:?} {stderr}", out.status);
    }
    Ok(())
}
