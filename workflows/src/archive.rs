//! `stretchcap archive push SESSION... --to URL` and `stretchcap query --archive URL "SQL"`:
//! sessions published into a lab archive of Delta Lake tables (`stretchcap-archive`), and
//! SQL over it with DataFusion.

use std::path::PathBuf;

use stretchcap_archive::{Archive, SessionPush};

use crate::{Context, Result, runtime};

/// Arguments of `archive push`.
#[derive(Debug)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct PushSpec {
    /// The session directories to push (closed sessions; an open one is refused).
    #[cfg_attr(feature = "clap", arg(required = true))]
    pub sessions: Vec<PathBuf>,
    /// The archive: a local folder, `file://...` or `s3://bucket/prefix` (credentials and
    /// endpoint from the `AWS_*` environment variables).
    #[cfg_attr(feature = "clap", arg(long))]
    pub to: String,
    /// The rig the sessions were recorded on (default: this machine's host name).
    #[cfg_attr(feature = "clap", arg(long))]
    pub rig: Option<String>,
    /// Print what was pushed as JSON.
    #[cfg_attr(feature = "clap", arg(long))]
    pub json: bool,
}

/// Pushes every session of `spec` in order; the first that fails stops the push (the
/// sessions before it have landed whole, the failing one lands whole on a later push).
pub fn push(spec: &PushSpec) -> Result<Vec<SessionPush>> {
    let archive = Archive::parse(&spec.to)?;
    let rig = spec.rig.clone().unwrap_or_else(stretchcap_archive::default_rig);
    runtime()?.block_on(async {
        let mut done = Vec::new();
        for dir in &spec.sessions {
            let pushed = stretchcap_archive::push_session(&archive, dir, &rig)
                .await
                .with_context(|| format!("pushing {} to {}", dir.display(), archive.root()))?;
            done.push(pushed);
        }
        Ok(done)
    })
}

/// Arguments of `query`.
#[derive(Debug)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct QuerySpec {
    /// The SQL (DataFusion's dialect). Tables: `sessions` and one per stream by its name.
    pub sql: String,
    /// The archive to query.
    #[cfg_attr(feature = "clap", arg(long))]
    pub archive: String,
    /// Print the rows as a JSON array of objects instead of a table.
    #[cfg_attr(feature = "clap", arg(long))]
    pub json: bool,
}

/// A query's result.
#[derive(Clone, Debug, PartialEq)]
pub struct QueryOutput {
    /// The rows as JSON objects, in the result's column order.
    pub rows: Vec<serde_json::Value>,
    /// The rows as a table for the terminal.
    pub table: String,
}

/// Runs `spec.sql` over the archive.
pub fn query(spec: &QuerySpec) -> Result<QueryOutput> {
    let archive = Archive::parse(&spec.archive)?;
    runtime()?.block_on(async {
        let batches = stretchcap_archive::query(&archive, &spec.sql).await?;
        Ok(QueryOutput {
            rows: stretchcap_archive::json_rows(&batches)?,
            table: stretchcap_archive::text_table(&batches)?,
        })
    })
}

/// Rebuilds the sessions of `archive` whose catalog row satisfies `predicate` as local
/// sessions under `into` (`into/<session id>`): the pushed manifest, and the streams training
/// reads (`synced_frames`, `labeled_frames`) in their own types again. A session already
/// rebuilt there is kept. Returns the session directories in recording order.
pub fn materialize(archive: &str, predicate: &str, into: &std::path::Path) -> Result<Vec<PathBuf>> {
    use stretchcap_schemas::streams::{LabeledFrame, SyncedFrame};
    let archive = Archive::parse(archive)?;
    let rt = runtime()?;
    let selected = rt.block_on(stretchcap_archive::select_sessions(&archive, predicate))?;
    crate::ensure!(!selected.is_empty(), "no session in {} satisfies `{predicate}`", archive.root());
    std::fs::create_dir_all(into).with_context(|| format!("creating {}", into.display()))?;
    let mut dirs = Vec::new();
    for s in selected {
        let dir = into.join(&s.session_id);
        let what = || format!("rebuilding session {} from {} in {}", s.session_id, archive.root(), dir.display());
        if !dir.join(stretchcap_sessions::MANIFEST_FILE).is_file() {
            let manifest: stretchcap_sessions::Manifest = serde_json::from_str(&s.manifest_json).with_context(what)?;
            let building = into.join(format!(".{}.partial", s.session_id));
            if building.exists() {
                std::fs::remove_dir_all(&building).with_context(what)?;
            }
            let session = stretchcap_sessions::Session::create(
                &building,
                manifest.config.clone(),
                manifest.anchors,
                stretchcap_sessions::FlushPolicy::default(),
            )
            .with_context(what)?;
            rt.block_on(rebuild::<SyncedFrame>(&archive, &session, &s.session_id, &building)).with_context(what)?;
            rt.block_on(rebuild::<LabeledFrame>(&archive, &session, &s.session_id, &building)).with_context(what)?;
            session.close(manifest.final_status.clone().unwrap_or(serde_json::Value::Null)).with_context(what)?;
            drop(session);
            // The pushed manifest, as it was (its id, software, streams and derivations).
            let mut restored = manifest;
            restored.state = stretchcap_sessions::SessionState::Closed;
            restored.write(&building).with_context(what)?;
            std::fs::rename(&building, &dir).with_context(what)?;
        }
        dirs.push(dir);
    }
    Ok(dirs)
}

/// Stream `R` of `session_id` from the archive into `session`: exported as Parquet in the
/// archive's types, cast back to `R`'s (a value that does not fit is an error), appended.
async fn rebuild<R: stretchcap_schemas::StreamRecord>(
    archive: &Archive,
    session: &std::sync::Arc<stretchcap_sessions::Session>,
    session_id: &str,
    dir: &std::path::Path,
) -> Result<u64> {
    use arrow::compute::{CastOptions, cast_with_options};
    let file = dir.join(format!(".export-{}.parquet", R::STREAM));
    let rows = stretchcap_archive::export_stream(archive, session_id, R::STREAM, &file).await?;
    let schema = stretchcap_schemas::schema_of::<R>();
    let options = CastOptions { safe: false, ..Default::default() };
    let mut writer = session.writer::<R>()?;
    let reader = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(&file)?)
        .and_then(|b| b.with_batch_size(8192).build())
        .with_context(|| format!("reading {}", file.display()))?;
    for batch in reader {
        let batch = batch.with_context(|| format!("reading {}", file.display()))?;
        let mut columns = Vec::with_capacity(schema.fields().len());
        for f in schema.fields() {
            let c = batch.column_by_name(f.name()).ok_or_else(|| {
                crate::Error::msg(format!(
                    "{}: the archive's `{}` has no column `{}`",
                    file.display(),
                    R::STREAM,
                    f.name()
                ))
            })?;
            columns.push(
                cast_with_options(c, f.data_type(), &options)
                    .with_context(|| format!("{}: column `{}` back to {}", R::STREAM, f.name(), f.data_type()))?,
            );
        }
        let typed = arrow::record_batch::RecordBatch::try_new(schema.clone(), columns)
            .with_context(|| format!("{}: rebuilding its rows", R::STREAM))?;
        for row in stretchcap_schemas::from_batch::<R>(&typed)? {
            writer.append(row, stretchcap_schemas::HostTimeNs(0))?;
        }
    }
    writer.close()?;
    std::fs::remove_file(&file)?;
    Ok(rows)
}
