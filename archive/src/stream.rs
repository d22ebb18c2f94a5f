//! One stream of one session into its table: every segment, in order, in one commit.

use std::collections::HashMap;
use std::fs::File;
use std::path::Path;

use deltalake::arrow::datatypes::SchemaRef;
use deltalake::parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use deltalake::writer::{DeltaWriter as _, RecordBatchWriter};
use stretchcap_sessions::SegmentInfo;

use crate::compat::{SESSION_COLUMN, table_schema, to_table_batch};
use crate::error::{ArchiveError, Result};
use crate::location::Archive;
use crate::table::{COMMIT_ATTEMPTS, create, holds, lost_race, open, session_commit};

/// What pushing one stream did.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct StreamPush {
    /// The stream.
    pub stream: String,
    /// Rows it holds in the session.
    pub rows: u64,
    /// Whether they were written now (`false`: the table already held the session).
    pub written: bool,
}

/// Rows per segment batch read back from the session.
const BATCH_ROWS: usize = 8192;

/// Pushes stream `name` of session `session` (its `segments`, in order) into its table.
pub async fn push_stream(
    archive: &Archive,
    session: &str,
    name: &str,
    segments: &[SegmentInfo],
    rows: u64,
) -> Result<StreamPush> {
    let url = archive.stream_table(name)?;
    let Some(first) = segments.first() else {
        return Ok(StreamPush { stream: name.into(), rows: 0, written: false });
    };
    let (source_schema, configuration) = segment_schema(&first.path)?;
    let wanted = table_schema(&source_schema).map_err(|detail| schema_error(session, name, detail))?;
    for _ in 0..COMMIT_ATTEMPTS {
        let mut table = match open(&url, archive.options()).await? {
            Some(table) => table,
            None => {
                let made =
                    create(&url, archive.options(), name, &wanted, &[SESSION_COLUMN], configuration.clone()).await?;
                match made {
                    Some(table) => table,
                    None => continue,
                }
            }
        };
        if holds(&table, &url, session).await? {
            return Ok(StreamPush { stream: name.into(), rows, written: false });
        }
        same_schema_version(&table, &configuration).map_err(|detail| schema_error(session, name, detail))?;
        let mut writer = RecordBatchWriter::for_table(&table)
            .map_err(ArchiveError::delta(&url))?
            .with_commit_properties(session_commit(session));
        let target = writer.arrow_schema();
        let mut written = 0u64;
        for segment in segments {
            for batch in read_segment(&segment.path)? {
                let batch = batch?;
                written += batch.num_rows() as u64;
                let batch = to_table_batch(&batch, &target, session)
                    .map_err(|detail| schema_error(session, name, format!("{}: {detail}", segment.path.display())))?;
                writer.write(batch).await.map_err(ArchiveError::delta(&url))?;
            }
        }
        if written != rows {
            return Err(ArchiveError::Session {
                path: first.path.clone(),
                detail: format!("stream `{name}` read {written} rows, its footers count {rows}"),
            });
        }
        match writer.flush_and_commit(&mut table).await {
            Ok(_) => return Ok(StreamPush { stream: name.into(), rows, written: true }),
            Err(e) if lost_race(&e) => continue,
            Err(e) => return Err(ArchiveError::Delta { table: url.to_string(), source: e }),
        }
    }
    Err(ArchiveError::Delta {
        table: url.to_string(),
        source: deltalake::DeltaTableError::Generic(format!(
            "session `{session}`: lost the commit race {COMMIT_ATTEMPTS} times"
        )),
    })
}

/// A table holds one schema version of its stream: a session written with another is
/// refused by name rather than cast into columns that mean something else.
fn same_schema_version(
    table: &deltalake::DeltaTable,
    segment: &HashMap<String, String>,
) -> std::result::Result<(), String> {
    let key = "stretchcap.schema_version";
    let held = table.snapshot().ok().and_then(|s| s.metadata().configuration().get(key).cloned());
    match (held, segment.get(key)) {
        (Some(held), Some(ours)) if &held != ours => Err(format!(
            "is schema version {ours}, the archive's table holds version {held} (a table holds one version)"
        )),
        _ => Ok(()),
    }
}

fn schema_error(session: &str, stream: &str, detail: String) -> ArchiveError {
    ArchiveError::Schema { session: session.into(), stream: stream.into(), detail }
}

/// A segment's Arrow schema and its footer's `stretchcap.*` entries (the stream's schema
/// name, version, time column and units), which become the table's configuration.
fn segment_schema(path: &Path) -> Result<(SchemaRef, HashMap<String, String>)> {
    let builder = reader(path)?;
    let config = builder
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .into_iter()
        .flatten()
        .filter(|kv| kv.key.starts_with("stretchcap."))
        .filter_map(|kv| kv.value.clone().map(|v| (kv.key.clone(), v)))
        .collect();
    Ok((builder.schema().clone(), config))
}

fn reader(path: &Path) -> Result<ParquetRecordBatchReaderBuilder<File>> {
    let file = File::open(path).map_err(|e| ArchiveError::Segment { path: path.into(), detail: e.to_string() })?;
    ParquetRecordBatchReaderBuilder::try_new(file)
        .map_err(|e| ArchiveError::Segment { path: path.into(), detail: e.to_string() })
}

fn read_segment(path: &Path) -> Result<impl Iterator<Item = Result<deltalake::arrow::array::RecordBatch>> + use<'_>> {
    let rows = reader(path)?
        .with_batch_size(BATCH_ROWS)
        .build()
        .map_err(|e| ArchiveError::Segment { path: path.into(), detail: e.to_string() })?;
    Ok(rows.map(move |b| b.map_err(|e| ArchiveError::Segment { path: path.into(), detail: e.to_string() })))
}
