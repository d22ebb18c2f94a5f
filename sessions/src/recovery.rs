//! Recovery after a crash: every WAL left in a stream directory becomes a segment.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::SessionError;
use crate::paths::{FileKind, QUARANTINE_DIR, list_stream_files, segment_path};
use crate::segment::{open_footer, write_segment};
use crate::wal::WalBatches;

/// What recovery did with one WAL.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecoveredWal {
    /// The stream.
    pub stream: String,
    /// The WAL's file name.
    pub file: String,
    /// Rows recovered into a segment.
    pub rows: u64,
    /// Bytes of a torn or corrupt tail that could not be read.
    pub discarded_bytes: u64,
    /// Why reading stopped before the end of the file, if it did.
    pub reason: Option<String>,
    /// Where the original file was kept, if it was not fully readable.
    pub quarantined: Option<String>,
}

/// What one recovery pass did.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecoveryReport {
    /// Each WAL recovered.
    pub wals: Vec<RecoveredWal>,
    /// Unfinished compaction files removed (their WAL was still there).
    pub removed_partial_segments: Vec<String>,
    /// WALs whose segment already existed (compaction finished, deletion not), removed.
    pub removed_compacted_wals: Vec<String>,
}

impl RecoveryReport {
    /// Total rows recovered from WALs.
    pub fn recovered_rows(&self) -> u64 {
        self.wals.iter().map(|w| w.rows).sum()
    }

    /// Whether recovery found nothing to do.
    pub fn is_empty(&self) -> bool {
        self.wals.is_empty() && self.removed_partial_segments.is_empty() && self.removed_compacted_wals.is_empty()
    }

    /// Adds another report's findings to this one.
    pub fn merge(&mut self, other: RecoveryReport) {
        self.wals.extend(other.wals);
        self.removed_partial_segments.extend(other.removed_partial_segments);
        self.removed_compacted_wals.extend(other.removed_compacted_wals);
    }
}

fn file_name(path: &Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

/// Moves `path` into the stream's quarantine folder, returning its new path.
fn quarantine(dir: &Path, path: &Path) -> Result<PathBuf, SessionError> {
    let qdir = dir.join(QUARANTINE_DIR);
    std::fs::create_dir_all(&qdir).map_err(SessionError::io(&qdir, "creating the quarantine folder"))?;
    let target = qdir.join(file_name(path));
    std::fs::rename(path, &target).map_err(SessionError::io(path, "moving to quarantine"))?;
    Ok(target)
}

/// Turns the WAL `wal` (sequence `seq`) into segment `seq`, then removes the WAL.
///
/// A WAL whose header is unreadable is quarantined with zero rows recovered; one with a
/// torn tail gives a segment of its intact batches and is quarantined for inspection.
pub fn compact_wal(stream: &str, dir: &Path, wal: &Path, seq: u64) -> Result<RecoveredWal, SessionError> {
    let mut out = RecoveredWal {
        stream: stream.to_string(),
        file: file_name(wal),
        rows: 0,
        discarded_bytes: 0,
        reason: None,
        quarantined: None,
    };
    let mut batches = match WalBatches::open(wal) {
        Ok(b) => b,
        Err(e) => {
            out.discarded_bytes = std::fs::metadata(wal).map(|m| m.len()).unwrap_or(0);
            out.reason = Some(format!("header unreadable: {e}"));
            out.quarantined = Some(quarantine(dir, wal)?.display().to_string());
            return Ok(out);
        }
    };
    let schema = batches.schema();
    // Streamed: one WAL batch in memory at a time. No segment for a WAL without rows.
    let mut rows = (&mut batches).filter(|b| b.num_rows() > 0).peekable();
    if rows.peek().is_some() {
        out.rows = write_segment(&segment_path(dir, seq), &schema, &mut rows)?;
    }
    drop(rows);
    out.discarded_bytes = batches.discarded_bytes();
    out.reason = batches.stop_reason();
    if out.discarded_bytes > 0 {
        out.quarantined = Some(quarantine(dir, wal)?.display().to_string());
    } else {
        std::fs::remove_file(wal).map_err(SessionError::io(wal, "removing the compacted WAL"))?;
    }
    Ok(out)
}

/// Recovers one stream directory; the caller must hold the session lock.
pub fn recover_stream(stream: &str, dir: &Path) -> Result<RecoveryReport, SessionError> {
    let mut report = RecoveryReport::default();
    let files = list_stream_files(dir).map_err(SessionError::io(dir, "listing the stream"))?;
    let segments: Vec<u64> =
        files.iter().filter_map(|(k, _)| if let FileKind::Segment(s) = k { Some(*s) } else { None }).collect();
    for (kind, path) in &files {
        match *kind {
            FileKind::PartialSegment(_) => {
                std::fs::remove_file(path).map_err(SessionError::io(path, "removing a partial segment"))?;
                report.removed_partial_segments.push(file_name(path));
            }
            FileKind::Wal(seq) if segments.contains(&seq) && open_footer(&segment_path(dir, seq)).is_ok() => {
                std::fs::remove_file(path).map_err(SessionError::io(path, "removing a compacted WAL"))?;
                report.removed_compacted_wals.push(file_name(path));
            }
            FileKind::Wal(seq) => {
                let recovered = compact_wal(stream, dir, path, seq)?;
                tracing::info!(
                    stream,
                    file = %recovered.file,
                    rows = recovered.rows,
                    discarded_bytes = recovered.discarded_bytes,
                    "recovered write-ahead log"
                );
                report.wals.push(recovered);
            }
            FileKind::Segment(_) => {}
        }
    }
    Ok(report)
}
