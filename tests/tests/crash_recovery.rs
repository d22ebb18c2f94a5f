//! A real process records at a steady rate and is killed with SIGKILL; reopening the session
//! must give back every row made durable before the kill, with no manual repair.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

use stretchcap_schemas::streams::MocapFrame;
use stretchcap_sessions::{FlushPolicy, Session, SessionState, StreamReader, inspect};
use stretchcap_tests::mocap_frame;

#[test]
fn sigkill_loses_nothing_flushed() -> Result<(), Box<dyn std::error::Error>> {
    let tmp = tempfile::tempdir()?;
    let dir = tmp.path().join("crashy");
    let mut child = Command::new(env!("CARGO_BIN_EXE_steady-writer"))
        .args([dir.to_str().ok_or("path")?, "2000", "20"])
        .stdout(Stdio::piped())
        .spawn()?;
    let stdout = child.stdout.take().ok_or("no stdout")?;
    let mut lines = BufReader::new(stdout).lines();
    // Wait for enough flushes that at least one segment was compacted (500 rows) and a
    // WAL is open, then kill without warning.
    let mut durable = 0u64;
    while durable < 1_300 {
        let line = lines.next().ok_or("writer exited early")??;
        durable = line.strip_prefix("durable ").ok_or("unexpected output")?.parse()?;
    }
    child.kill()?; // SIGKILL
    child.wait()?;

    let (_session, report) = Session::open(&dir, FlushPolicy::default())?;
    drop(_session);
    assert!(report.recovered_rows() > 0, "the open WAL must be recovered: {report:?}");
    let rows = StreamReader::<MocapFrame>::open(&dir)?.read_all()?;
    assert!(
        rows.len() as u64 >= durable,
        "{} rows after recovery, but {durable} were reported durable before the kill",
        rows.len()
    );
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row, &mocap_frame(i as u64, 21), "row {i} differs");
    }
    let summary = inspect(&dir)?;
    assert_eq!(summary.state, SessionState::Open, "killed, so never closed");
    assert_eq!(summary.streams[0].rows, rows.len() as u64);
    assert!(summary.streams[0].broken_segments.is_empty());
    Ok(())
}
