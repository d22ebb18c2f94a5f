//! `archive push`: sessions into the archive, each stream to its table, then the catalog row.

use std::path::Path;

use deltalake::writer::{DeltaWriter as _, RecordBatchWriter};
use serde::Serialize;
use stretchcap_sessions::{Manifest, SessionState, list_segments, peek};

use crate::catalog::{SessionRow, session_batch, sessions_schema};
use crate::error::{ArchiveError, Result};
use crate::location::{Archive, SESSIONS_TABLE};
use crate::stream::{StreamPush, push_stream};
use crate::table::{COMMIT_ATTEMPTS, create, holds, lost_race, open, session_commit};

/// What pushing one session did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SessionPush {
    /// The session's id.
    pub session_id: String,
    /// Its directory.
    pub path: String,
    /// Whether the archive already held it whole (then nothing was written).
    pub already_archived: bool,
    /// Each stream.
    pub streams: Vec<StreamPush>,
    /// Its catalog row.
    pub row: SessionRow,
}

impl SessionPush {
    /// Rows written by this push (0 when the archive already held the session).
    pub fn rows_written(&self) -> u64 {
        self.streams.iter().filter(|s| s.written).map(|s| s.rows).sum()
    }
}

/// Pushes the session at `dir` into `archive`, as recorded by `rig`. The session itself is
/// only read: an open session (being written, or left by a writer that died: `stretchcap
/// inspect` recovers it) or one with unreadable segments is refused.
pub async fn push_session(archive: &Archive, dir: &Path, rig: &str) -> Result<SessionPush> {
    let store = |source| ArchiveError::Store { path: dir.into(), source };
    let manifest = Manifest::read(dir).map_err(store)?;
    let summary = peek(dir).map_err(store)?;
    if manifest.state == SessionState::Open {
        return Err(ArchiveError::Session {
            path: dir.into(),
            detail: "is open: being written, or its writer died (`stretchcap inspect` recovers and closes it)".into(),
        });
    }
    if let Some(s) = summary.streams.iter().find(|s| !s.broken_segments.is_empty() || s.open_wals > 0) {
        return Err(ArchiveError::Session {
            path: dir.into(),
            detail: format!(
                "stream `{}` has {} unreadable segment(s) and {} write-ahead log(s) not compacted: {}",
                s.name,
                s.broken_segments.len(),
                s.open_wals,
                s.broken_segments.join("; ")
            ),
        });
    }
    let row = SessionRow::of(dir, &manifest, &summary, rig)?;
    let id = manifest.session_id.as_str();
    let catalog = archive.sessions_table()?;
    if let Some(table) = open(&catalog, archive.options()).await?
        && holds(&table, &catalog, id).await?
    {
        if let Some(theirs) = archived_origin(archive, id).await?
            && theirs != row.wall_origin_ns
        {
            return Err(ArchiveError::Session {
                path: dir.into(),
                detail: format!(
                    "the archive holds another session with the id `{id}` (its host time zero at {theirs} ns since the epoch, this one's at {} ns); give this one another id",
                    row.wall_origin_ns
                ),
            });
        }
        let streams = summary
            .streams
            .iter()
            .map(|s| StreamPush { stream: s.name.clone(), rows: s.rows, written: false })
            .collect();
        return Ok(SessionPush {
            session_id: id.into(),
            path: dir.display().to_string(),
            already_archived: true,
            streams,
            row,
        });
    }
    let mut streams = Vec::new();
    for s in &summary.streams {
        let segments = list_segments(dir, &s.name).map_err(store)?;
        streams.push(push_stream(archive, id, &s.name, &segments, s.rows).await?);
    }
    push_row(archive, &row).await?;
    Ok(SessionPush { session_id: id.into(), path: dir.display().to_string(), already_archived: false, streams, row })
}

/// The wall-clock origin of the archived session `id`, if the catalog lists it.
async fn archived_origin(archive: &Archive, id: &str) -> Result<Option<i64>> {
    let sql = format!("SELECT wall_origin_ns FROM {SESSIONS_TABLE} WHERE session_id = '{}'", id.replace('\'', "''"));
    let rows = crate::query::json_rows(&crate::query::query(archive, &sql).await?)?;
    Ok(rows.first().and_then(|r| r.get("wall_origin_ns")).and_then(|v| v.as_i64()))
}

/// Appends `row` to the sessions table, once per session (the same application
/// transaction as the streams).
async fn push_row(archive: &Archive, row: &SessionRow) -> Result<()> {
    let url = archive.sessions_table()?;
    let batch = session_batch(row)?;
    for _ in 0..COMMIT_ATTEMPTS {
        let mut table = match open(&url, archive.options()).await? {
            Some(t) => t,
            None => match create(&url, archive.options(), SESSIONS_TABLE, &sessions_schema(), &[], Default::default())
                .await?
            {
                Some(t) => t,
                None => continue,
            },
        };
        if holds(&table, &url, &row.session_id).await? {
            return Ok(());
        }
        let mut writer = RecordBatchWriter::for_table(&table)
            .map_err(ArchiveError::delta(&url))?
            .with_commit_properties(session_commit(&row.session_id));
        writer.write(batch.clone()).await.map_err(ArchiveError::delta(&url))?;
        match writer.flush_and_commit(&mut table).await {
            Ok(_) => return Ok(()),
            Err(e) if lost_race(&e) => continue,
            Err(e) => return Err(ArchiveError::Delta { table: url.to_string(), source: e }),
        }
    }
    Err(ArchiveError::Delta {
        table: url.to_string(),
        source: deltalake::DeltaTableError::Generic(format!(
            "session `{}`: lost the commit race {COMMIT_ATTEMPTS} times",
            row.session_id
        )),
    })
}

/// The name a push records as the rig when none is given: this machine's host name.
pub fn default_rig() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into())
}
