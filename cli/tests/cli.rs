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

#[test]
fn inspect_json_is_the_documented_interface() -> Result<(), Box<dyn std::error::Error>> {
    let tmp = tempfile::tempdir()?;
    let dir = tmp.path().join("s");
    let session = Session::create(
        &dir,
        serde_json::json!({}),
        Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 },
        FlushPolicy::default(),
    )?;
    let mut w = session.writer::<MocapFrame>()?;
    for i in 0..10u64 {
        let marker = MocapMarker { track_id: 1, x_mm: 0.0, y_mm: 0.0, z_mm: 0.0, residual_mm: 0.0, labeled: true };
        w.append(
            MocapFrame {
                frame: FrameIndex(i),
                mocap_time_s: 0.0,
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
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/session"));
}
