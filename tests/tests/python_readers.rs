//! Session files must be readable by ordinary tools: pyarrow reads a session written here.
//!
//! Needs python3 with pyarrow (`scripts/install.sh` installs it); the test fails, with the
//! reason, if it is missing.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::process::Command;
use std::sync::Arc;

use stretchcap_schemas::DeviceTimeUs;
use stretchcap_schemas::HostTimeNs;
use stretchcap_schemas::streams::{CellFrame, EventKind, MocapFrame, PipelineEvent};
use stretchcap_sessions::{Anchors, FlushPolicy, Session};
use stretchcap_tests::mocap_frame;

#[test]
fn pyarrow_reads_rows_and_schema_metadata() -> Result<(), Box<dyn std::error::Error>> {
    let tmp = tempfile::tempdir()?;
    let dir = tmp.path().join("s");
    let policy = FlushPolicy { rows: 100, interval_ms: 100, segment_rows: 300, ..FlushPolicy::default() };
    let session: Arc<Session> = Session::create(
        &dir,
        serde_json::json!({"test": "pyarrow"}),
        Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 },
        policy,
    )?;
    let mut mocap = session.writer::<MocapFrame>()?;
    let mut cells = session.writer::<CellFrame>()?;
    let mut events = session.writer::<PipelineEvent>()?;
    for i in 0..1000u64 {
        mocap.append(mocap_frame(i, 21), HostTimeNs(i))?;
    }
    for i in 0..40u64 {
        let frame = CellFrame {
            board_epoch: 0,
            round_seq: i,
            device_time_us: DeviceTimeUs(i * 125_000),
            host_time_ns: HostTimeNs(i * 125_000_000),
            complete: true,
            missing_rows: 0,
            cells_pf: vec![100.0 + i as f64; 92],
            area_ratio: vec![1.0; 92],
        };
        cells.append(frame, HostTimeNs(i))?;
    }
    events.append(
        PipelineEvent {
            host_time_ns: HostTimeNs(0),
            stage: "test".into(),
            kind: EventKind::Start,
            epoch: 0,
            count: 0,
            detail: String::new(),
        },
        HostTimeNs(0),
    )?;
    mocap.close()?;
    cells.close()?;
    events.close()?;
    session.close(serde_json::json!({"clean": true}))?;
    drop(session);

    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/python/check_session.py");
    let expected = r#"{"mocap_frames": 1000, "cell_frames": 40, "pipeline_events": 1}"#;
    let out = Command::new("python3")
        .arg(script)
        .arg(&dir)
        .arg(expected)
        .output()
        .map_err(|e| format!("cannot run python3 ({e}); run scripts/install.sh"))?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("No module named 'pyarrow'"), "pyarrow is not installed: run scripts/install.sh");
    assert!(out.status.success(), "pyarrow check failed:\n{}\n{stderr}", String::from_utf8_lossy(&out.stdout));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("mocap_frames: 1000 rows in 4 segment(s)"), "{stdout}");
    Ok(())
}

/// Runs `tests/python/SCRIPT` with the repo's Python package (`python/`) on the path and
/// returns the one JSON object it prints.
fn python_json(script: &str, args: &[&std::path::Path]) -> serde_json::Value {
    let repo = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let out = Command::new("python3")
        .arg(format!("{repo}/tests/python/{script}"))
        .args(args)
        .env("PYTHONPATH", format!("{repo}/python"))
        .output()
        .unwrap_or_else(|e| panic!("cannot run python3 ({e}); run scripts/install.sh"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("No module named"), "a Python module is missing (run scripts/install.sh):\n{stderr}");
    assert!(out.status.success(), "{script} failed:\n{stderr}");
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{script} printed no JSON ({e}): {stderr}"))
}

/// A writer killed mid-session leaves rows in a write-ahead log: `open_session` reads them
/// (the session untouched), and they are the rows `inspect --json` reports once it has
/// recovered the session.
#[test]
fn open_session_reads_a_killed_writers_wal_rows_as_inspect_recovers_them() {
    use std::io::{BufRead, BufReader};
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("killed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_steady-writer"))
        .args([dir.to_str().unwrap(), "2000", "20"])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let mut durable = 0u64;
    while durable < 1_300 {
        durable = lines.next().unwrap().unwrap().strip_prefix("durable ").unwrap().parse().unwrap();
    }
    child.kill().unwrap();
    child.wait().unwrap();

    let before = stretchcap_sessions::peek(&dir).unwrap();
    let mocap = before.streams.iter().find(|s| s.name == "mocap_frames").unwrap();
    assert!(mocap.open_wals >= 1 && mocap.rows < durable, "no rows left in a WAL to read: {mocap:?}");
    let read = python_json("open_session.py", &[&dir]);
    assert_eq!(read["state"], "open", "{read}");
    let after = stretchcap_sessions::peek(&dir).unwrap();
    assert_eq!(after.streams, before.streams, "open_session changed the session");

    let recovered = stretchcap_sessions::inspect(&dir).unwrap();
    for stream in &recovered.streams {
        assert_eq!(read["rows"][&stream.name], stream.rows, "{}: {read}", stream.name);
    }
    assert!(recovered.streams.iter().any(|s| s.name == "mocap_frames" && s.rows >= durable));
}

/// DuckDB reads the units from a segment's Parquet footer without Arrow, and
/// `stretchcap.sessions(root)` lists every session under a folder with its rows.
#[test]
fn duckdb_sees_footer_units_and_lists_sessions() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, frames) in [("s1", 30u64), ("s2", 70)] {
        let policy = FlushPolicy { rows: 10, interval_ms: 100, segment_rows: 20, ..FlushPolicy::default() };
        let anchors = Anchors { wall_origin_ns: 1_765_000_000_000_000_000, monotonic_start_ns: 0 };
        let session = Session::create(
            &tmp.path().join(name),
            serde_json::json!({"session": {"layout": "p.toml"}}),
            anchors,
            policy,
        )
        .unwrap();
        let mut mocap = session.writer::<MocapFrame>().unwrap();
        for i in 0..frames {
            mocap.append(mocap_frame(i, 21), HostTimeNs(i)).unwrap();
        }
        mocap.close().unwrap();
        session.close(serde_json::json!({"clean": true})).unwrap();
    }
    let out = python_json("duckdb_catalog.py", &[tmp.path(), &tmp.path().join("s1")]);
    let kv = &out["kv"];
    assert_eq!(kv["stretchcap.schema"], "mocap_frames", "{kv}");
    assert_eq!(kv["stretchcap.time_column"], "host_time_ns", "{kv}");
    assert_eq!(kv["stretchcap.unit.host_time_ns"], "ns", "{kv}");
    assert_eq!(kv["stretchcap.unit.markers.x_mm"], "mm", "{kv}");
    let sessions = out["sessions"].as_array().unwrap();
    assert_eq!(sessions.len(), 2, "{sessions:?}");
    assert_eq!(sessions[0]["session_id"], "s1");
    assert_eq!(sessions[0]["rows_mocap_frames"], 30);
    assert_eq!(sessions[1]["rows_mocap_frames"], 70);
    assert_eq!(sessions[1]["layout"], "p.toml");
    assert_eq!(sessions[1]["state"], "closed");
}
