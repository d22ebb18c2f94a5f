//! Sessions back out of the archive: the sessions a predicate selects, and one stream of
//! one session as a Parquet file in the archive's (Delta) types, rows in time order.
//! `train --archive` rebuilds local sessions from these (`workflows::archive`).

use std::fs::File;
use std::path::Path;

use deltalake::datafusion::prelude::{col, lit};
use deltalake::parquet::arrow::ArrowWriter;
use futures::TryStreamExt as _;

use crate::compat::SESSION_COLUMN;
use crate::error::{ArchiveError, Result};
use crate::location::{Archive, SESSIONS_TABLE};
use crate::query::{context, json_rows, run};

/// A session the archive holds, as `select_sessions` returns it.
#[derive(Clone, Debug, PartialEq)]
pub struct ArchivedSession {
    /// Its id.
    pub session_id: String,
    /// Its manifest, as pushed.
    pub manifest_json: String,
}

/// The sessions whose catalog row satisfies `predicate` (SQL over the `sessions` table's
/// columns, e.g. `subject = 'P3' AND kind IS NULL`), in the order they were recorded.
pub async fn select_sessions(archive: &Archive, predicate: &str) -> Result<Vec<ArchivedSession>> {
    let ctx = context(archive).await?;
    let sql = format!(
        "SELECT session_id, manifest_json FROM {SESSIONS_TABLE} WHERE {predicate} ORDER BY wall_origin_ns, session_id"
    );
    let rows = json_rows(&run(&ctx, &sql).await?)?;
    Ok(rows
        .into_iter()
        .filter_map(|r| {
            Some(ArchivedSession {
                session_id: r.get("session_id")?.as_str()?.to_string(),
                manifest_json: r.get("manifest_json")?.as_str()?.to_string(),
            })
        })
        .collect())
}

/// Writes stream `stream` of session `session` to the Parquet file `out` (without the
/// session column, ordered by the stream's time column); returns its rows.
pub async fn export_stream(archive: &Archive, session: &str, stream: &str, out: &Path) -> Result<u64> {
    let ctx = context(archive).await?;
    let what = format!("stream `{stream}` of session `{session}`");
    let err = |e: deltalake::datafusion::error::DataFusionError| ArchiveError::Query {
        sql: what.clone(),
        detail: e.to_string(),
    };
    let url = archive.stream_table(stream)?;
    let table = crate::table::open(&url, archive.options())
        .await?
        .ok_or_else(|| ArchiveError::Query { sql: what.clone(), detail: "the archive has no such table".into() })?;
    let time = table.snapshot().ok().and_then(|s| s.metadata().configuration().get("stretchcap.time_column").cloned());
    let mut frame = ctx.table(stream).await.map_err(err)?.filter(col(SESSION_COLUMN).eq(lit(session))).map_err(err)?;
    frame = frame.drop_columns(&[SESSION_COLUMN]).map_err(err)?;
    if let Some(t) = time {
        frame = frame.sort(vec![col(t.as_str()).sort(true, false)]).map_err(err)?;
    }
    let schema = std::sync::Arc::new(frame.schema().as_arrow().clone());
    let mut stream_rows = frame.execute_stream().await.map_err(err)?;
    let file_err = |detail: String| ArchiveError::Segment { path: out.into(), detail };
    let file = File::create(out).map_err(|e| file_err(e.to_string()))?;
    let mut writer = ArrowWriter::try_new(file, schema, None).map_err(|e| file_err(e.to_string()))?;
    let mut rows = 0u64;
    while let Some(batch) = stream_rows.try_next().await.map_err(err)? {
        rows += batch.num_rows() as u64;
        writer.write(&batch).map_err(|e| file_err(e.to_string()))?;
    }
    writer.close().map_err(|e| file_err(e.to_string()))?;
    Ok(rows)
}
