//! `query --archive URL "SQL"`: DataFusion over the archive's tables, read in place.
//!
//! Every table is registered under its own name: `sessions` and one per stream
//! (`raw_serial`, `cell_frames`, `labeled_frames`, ...), each stream table with its
//! `session_id` partition column. A rig's further boards' streams keep their names whole,
//! dot included (`"cell_frames.board1"`, quoted in SQL), rather than reading as a schema
//! and a table.

use deltalake::DeltaTableBuilder;
use deltalake::arrow::array::RecordBatch;
use deltalake::datafusion::common::TableReference;
use deltalake::datafusion::prelude::SessionContext;
use deltalake::delta_datafusion::DeltaSessionContext;
use futures::TryStreamExt as _;
use url::Url;

use crate::error::{ArchiveError, Result};
use crate::location::{Archive, SESSIONS_TABLE, STREAMS_DIR};
use crate::table::open;

/// The archive's tables: `sessions` (if any session was pushed) and one per stream, by name.
pub async fn list_tables(archive: &Archive) -> Result<Vec<(String, Url)>> {
    let root = archive.root();
    let store = DeltaTableBuilder::from_url(root.clone())
        .map_err(ArchiveError::delta(root))?
        .with_storage_options(archive.options().clone())
        .build_storage()
        .map_err(ArchiveError::delta(root))?
        .object_store(None);
    let listed = match store.list_with_delimiter(Some(&deltalake::Path::from(STREAMS_DIR))).await {
        Ok(listed) => listed.common_prefixes,
        // Nothing pushed yet.
        Err(deltalake::ObjectStoreError::NotFound { .. }) => Vec::new(),
        Err(e) => {
            return Err(ArchiveError::Location {
                url: root.to_string(),
                detail: format!("listing `{STREAMS_DIR}/`: {e}"),
            });
        }
    };
    let mut tables = Vec::new();
    if open(&archive.sessions_table()?, archive.options()).await?.is_some() {
        tables.push((SESSIONS_TABLE.to_string(), archive.sessions_table()?));
    }
    let mut names: Vec<String> = listed.iter().filter_map(|p| p.filename().map(str::to_string)).collect();
    names.sort();
    for name in names {
        tables.push((name.clone(), archive.stream_table(&name)?));
    }
    Ok(tables)
}

/// A DataFusion context with every table of `archive` registered.
pub async fn context(archive: &Archive) -> Result<SessionContext> {
    let ctx: SessionContext = DeltaSessionContext::default().into();
    for (name, url) in list_tables(archive).await? {
        let Some(table) = open(&url, archive.options()).await? else {
            continue;
        };
        table.update_datafusion_session(&ctx.state()).map_err(ArchiveError::delta(&url))?;
        let provider = table.table_provider().await.map_err(|e| ArchiveError::Query {
            sql: String::new(),
            detail: format!("reading `{name}` ({url}): {e}"),
        })?;
        ctx.register_table(TableReference::bare(name.as_str()), provider)
            .map_err(|e| ArchiveError::Query { sql: String::new(), detail: format!("registering `{name}`: {e}") })?;
    }
    Ok(ctx)
}

/// Runs `sql` over `archive` and collects the result.
pub async fn query(archive: &Archive, sql: &str) -> Result<Vec<RecordBatch>> {
    let ctx = context(archive).await?;
    run(&ctx, sql).await
}

/// Runs `sql` on a context built by [`context`].
pub async fn run(ctx: &SessionContext, sql: &str) -> Result<Vec<RecordBatch>> {
    let err = |e: deltalake::datafusion::error::DataFusionError| ArchiveError::Query {
        sql: sql.into(),
        detail: e.to_string(),
    };
    let frame = ctx.sql(sql).await.map_err(err)?;
    frame.execute_stream().await.map_err(err)?.try_collect().await.map_err(err)
}

/// The result as JSON objects, one per row, in column order.
pub fn json_rows(batches: &[RecordBatch]) -> Result<Vec<serde_json::Value>> {
    let err = |e: String| ArchiveError::Query { sql: String::new(), detail: format!("writing JSON: {e}") };
    let mut writer = deltalake::arrow::json::ArrayWriter::new(Vec::new());
    for b in batches {
        writer.write(b).map_err(|e| err(e.to_string()))?;
    }
    writer.finish().map_err(|e| err(e.to_string()))?;
    let bytes = writer.into_inner();
    if bytes.is_empty() {
        return Ok(Vec::new());
    }
    serde_json::from_slice(&bytes).map_err(|e| err(e.to_string()))
}

/// The result as a table for the terminal.
pub fn text_table(batches: &[RecordBatch]) -> Result<String> {
    deltalake::arrow::util::pretty::pretty_format_batches(batches)
        .map(|t| t.to_string())
        .map_err(|e| ArchiveError::Query { sql: String::new(), detail: format!("formatting: {e}") })
}
