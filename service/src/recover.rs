//! Sessions the service left open when it was killed (SIGKILL, the OOM killer, a power
//! cut): on start, each is opened with recovery (its write-ahead logs compacted into
//! segments, as `inspect` does) and closed as recovered.

use std::path::Path;

use stretchcap_sessions::{FlushPolicy, Manifest, Session, SessionError, SessionState};

/// What the recovery of one interrupted session did.
#[derive(Debug)]
pub struct Recovered {
    /// The session's id.
    pub id: String,
    /// Rows brought back from write-ahead logs, or why the session could not be recovered.
    pub outcome: Result<u64, SessionError>,
}

/// Why a recovered session was closed, as its final status says.
pub const RECOVERED_BECAUSE: &str =
    "recovered when the service started: the service that recorded it ended without closing it (killed or crashed)";

/// Recovers and closes every session under `output_dir` whose manifest says open and whose
/// lock no other process holds (a session another process writes is left alone).
pub fn recover_interrupted(output_dir: &Path) -> Vec<Recovered> {
    let Ok(entries) = std::fs::read_dir(output_dir) else { return Vec::new() };
    let mut dirs: Vec<_> = entries.flatten().map(|e| e.path()).collect();
    dirs.sort();
    let mut out = Vec::new();
    for dir in dirs {
        let open = Manifest::read(&dir).is_ok_and(|m| m.state == SessionState::Open);
        if !open {
            continue;
        }
        let id = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let outcome = match Session::open(&dir, FlushPolicy::default()) {
            Err(SessionError::Busy { .. }) => continue,
            Err(e) => Err(e),
            Ok((session, report)) => {
                let rows = report.recovered_rows();
                let status = serde_json::json!({
                    "clean": false,
                    "stopped_because": RECOVERED_BECAUSE,
                    "recovered": true,
                    "recovered_rows": rows,
                });
                session.close(status).map(|()| rows)
            }
        };
        out.push(Recovered { id, outcome });
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use stretchcap_schemas::HostTimeNs;
    use stretchcap_schemas::streams::PipelineEvent;
    use stretchcap_sessions::{Anchors, StreamReader};

    fn event(t: u64) -> PipelineEvent {
        PipelineEvent {
            host_time_ns: HostTimeNs(t),
            stage: "board".into(),
            kind: stretchcap_schemas::streams::EventKind::Start,
            epoch: 0,
            count: 1,
            detail: String::new(),
        }
    }

    /// Copies a directory tree: what a process killed at this instant leaves on disk.
    fn copy_tree(from: &Path, to: &Path) {
        std::fs::create_dir_all(to).unwrap();
        for e in std::fs::read_dir(from).unwrap().flatten() {
            if e.file_type().unwrap().is_dir() {
                copy_tree(&e.path(), &to.join(e.file_name()));
            } else {
                std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
            }
        }
    }

    #[test]
    fn an_abandoned_session_is_recovered_and_closed_and_a_closed_one_left_alone() {
        let root = tempfile::tempdir().unwrap();
        let scratch = tempfile::tempdir().unwrap();
        let anchors = Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 };
        let policy = FlushPolicy { rows: 10, ..FlushPolicy::default() };
        let live = Session::create(&scratch.path().join("a"), serde_json::json!({}), anchors, policy).unwrap();
        let mut w = live.writer::<PipelineEvent>().unwrap();
        for t in 0..25 {
            w.append(event(t), HostTimeNs(t)).unwrap();
        }
        // A process killed now: 20 rows flushed to the WAL, 5 only in memory.
        copy_tree(&scratch.path().join("a"), &root.path().join("a"));
        drop(w);
        let closed = Session::create(&root.path().join("b"), serde_json::json!({}), anchors, policy).unwrap();
        closed.close(serde_json::json!({"stopped_because": "stopped"})).unwrap();
        drop(closed);

        let recovered = recover_interrupted(root.path());
        assert_eq!(recovered.len(), 1, "{recovered:?}");
        assert_eq!(recovered[0].id, "a");
        assert_eq!(*recovered[0].outcome.as_ref().unwrap(), 20);
        let summary = stretchcap_sessions::peek(&root.path().join("a")).unwrap();
        assert_eq!(summary.state, SessionState::Closed);
        assert!(summary.closed_by_recovery);
        assert_eq!(summary.stopped_because.as_deref(), Some(RECOVERED_BECAUSE));
        let rows = StreamReader::<PipelineEvent>::open(&root.path().join("a")).unwrap().read_all().unwrap();
        assert_eq!(rows.len(), 20);
        assert!(recover_interrupted(root.path()).is_empty(), "recovered twice");
    }
}
