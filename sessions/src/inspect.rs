//! A summary of a session for people and scripts (`stretchcap inspect`).

use std::path::Path;

use arrow::array::UInt64Array;
use parquet::arrow::ProjectionMask;
use serde::Serialize;
use stretchcap_schemas::{TIME_COLUMN_KEY, schema_version_of};

use crate::error::SessionError;
use crate::flush::FlushPolicy;
use crate::manifest::{Manifest, SessionState};
use crate::paths::{FileKind, list_stream_files, stream_dir};
use crate::recovery::RecoveryReport;
use crate::segment::{footer_rows, open_footer};
use crate::session::{Session, stream_names};

/// One stream's summary.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StreamSummary {
    /// The stream's name.
    pub name: String,
    /// Rows in its readable segments.
    pub rows: u64,
    /// Readable segments.
    pub segments: u64,
    /// The earliest host time (ns), if any rows.
    pub first_ns: Option<u64>,
    /// The latest host time (ns), if any rows.
    pub last_ns: Option<u64>,
    /// The schema version in its files (the highest found).
    pub schema_version: Option<u32>,
    /// Segments that could not be read, each with its error.
    pub broken_segments: Vec<String>,
    /// WALs not yet compacted (only when another process is writing the session).
    pub open_wals: u64,
}

/// A session's summary.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SessionSummary {
    /// The session's id.
    pub session_id: String,
    /// The session format version.
    pub format_version: u32,
    /// The software that wrote it.
    pub software_version: String,
    /// Open (being written or crashed) or closed.
    pub state: SessionState,
    /// Whether another process holds the session (then no recovery was attempted).
    pub busy: bool,
    /// The streams.
    pub streams: Vec<StreamSummary>,
    /// Rows recovered from WALs by this inspection.
    pub recovered_rows: u64,
    /// What this inspection's recovery did.
    pub recovery: RecoveryReport,
    /// How many recoveries the session has seen in all.
    pub recoveries_total: usize,
    /// Why it was closed (its final status's `stopped_because`), once closed.
    pub stopped_because: Option<String>,
    /// Whether it was closed by a recovery after its writer died (final status
    /// `recovered: true`), not by its writer.
    pub closed_by_recovery: bool,
}

/// Summarizes the session at `dir`, recovering it first unless another process writes it.
pub fn inspect(dir: &Path) -> Result<SessionSummary, SessionError> {
    let (manifest, recovery, busy) = match Session::open(dir, FlushPolicy::default()) {
        Ok((session, report)) => (session.manifest(), report, false),
        Err(SessionError::Busy { .. }) => (Manifest::read(dir)?, RecoveryReport::default(), true),
        Err(e) => return Err(e),
    };
    summarize(dir, &manifest, recovery, busy)
}

/// Summarizes the session at `dir` as it is on disk, touching nothing: no recovery, no
/// lock (a listing of sessions, some of them being written). `busy` means the manifest says
/// open: being written, or interrupted and not yet recovered. Rows still in write-ahead
/// logs are not counted.
pub fn peek(dir: &Path) -> Result<SessionSummary, SessionError> {
    let manifest = Manifest::read(dir)?;
    let busy = manifest.state == crate::SessionState::Open;
    summarize(dir, &manifest, RecoveryReport::default(), busy)
}

fn summarize(
    dir: &Path,
    manifest: &Manifest,
    recovery: RecoveryReport,
    busy: bool,
) -> Result<SessionSummary, SessionError> {
    let mut streams = Vec::new();
    for name in stream_names(dir)? {
        streams.push(summarize_stream(dir, &name)?);
    }
    Ok(SessionSummary {
        session_id: manifest.session_id.clone(),
        format_version: manifest.format_version,
        software_version: manifest.software.version.clone(),
        state: manifest.state,
        busy,
        streams,
        recovered_rows: recovery.recovered_rows(),
        recovery,
        recoveries_total: manifest.recoveries.len(),
        stopped_because: manifest
            .final_status
            .as_ref()
            .and_then(|f| f.get("stopped_because"))
            .and_then(|v| v.as_str())
            .map(str::to_string),
        closed_by_recovery: manifest
            .final_status
            .as_ref()
            .and_then(|f| f.get("recovered"))
            .and_then(|v| v.as_bool())
            .unwrap_or(false),
    })
}

fn summarize_stream(session: &Path, name: &str) -> Result<StreamSummary, SessionError> {
    let dir = stream_dir(session, name);
    let mut out = StreamSummary {
        name: name.to_string(),
        rows: 0,
        segments: 0,
        first_ns: None,
        last_ns: None,
        schema_version: None,
        broken_segments: Vec::new(),
        open_wals: 0,
    };
    for (kind, path) in list_stream_files(&dir).map_err(SessionError::io(&dir, "listing the stream"))? {
        match kind {
            FileKind::Segment(_) => match segment_span(&path) {
                Ok(span) => {
                    out.rows += span.rows;
                    out.segments += 1;
                    out.schema_version = out.schema_version.max(span.version);
                    out.first_ns = min_opt(out.first_ns, span.first);
                    out.last_ns = out.last_ns.max(span.last);
                }
                Err(e) => out.broken_segments.push(e.to_string()),
            },
            FileKind::Wal(_) => out.open_wals += 1,
            FileKind::PartialSegment(_) => {}
        }
    }
    Ok(out)
}

fn min_opt(a: Option<u64>, b: Option<u64>) -> Option<u64> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, None) => a,
        (None, b) => b,
    }
}

struct Span {
    rows: u64,
    version: Option<u32>,
    first: Option<u64>,
    last: Option<u64>,
}

/// Rows, schema version and time span of one segment, reading only its time column.
fn segment_span(path: &Path) -> Result<Span, SessionError> {
    let perr = |source| SessionError::Parquet { path: path.to_path_buf(), source };
    let builder = open_footer(path)?;
    let schema = builder.schema().clone();
    let rows = footer_rows(&builder);
    let version = schema_version_of(&schema);
    let mut span = Span { rows, version, first: None, last: None };
    let Some(time_col) = schema.metadata().get(TIME_COLUMN_KEY).cloned() else {
        return Ok(span);
    };
    let mask = ProjectionMask::columns(builder.parquet_schema(), [time_col.as_str()]);
    let reader = builder.with_projection(mask).build().map_err(perr)?;
    for batch in reader {
        let batch = batch.map_err(|source| SessionError::Ipc { path: path.to_path_buf(), source })?;
        let Some(col) = batch.column(0).as_any().downcast_ref::<UInt64Array>() else {
            break;
        };
        if let Some(min) = arrow::compute::min(col) {
            span.first = min_opt(span.first, Some(min));
        }
        if let Some(max) = arrow::compute::max(col) {
            span.last = span.last.max(Some(max));
        }
    }
    Ok(span)
}
