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
