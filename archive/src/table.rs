//! Opening, creating and committing to one Delta table, idempotently per session.
//!
//! A session lands in a table in one commit that carries a Delta application transaction
//! (`txn`) with the app id `stretchcap-session:<id>`. Before writing, the pusher looks for
//! that id in the table's log and skips the table if it is there, so a session pushed twice
//! lands once. Two processes pushing at once race on the log: Delta's optimistic
//! concurrency lets one commit win; the other sees a conflict (the same app id, or a version
//! taken), reloads and tries again, and then either finds its session there or appends
//! after the winner.

use std::collections::HashMap;

use deltalake::arrow::datatypes::SchemaRef;
use deltalake::kernel::engine::arrow_conversion::TryIntoKernel as _;
use deltalake::kernel::transaction::{CommitProperties, TransactionError};
use deltalake::kernel::{StructType, Transaction};
use deltalake::operations::create::CreateBuilder;
use deltalake::{DeltaTable, DeltaTableBuilder, DeltaTableError};
use url::Url;

use crate::error::{ArchiveError, Result};

/// How many times a push retries a table after losing a commit race.
pub const COMMIT_ATTEMPTS: usize = 8;

/// The application-transaction id that marks a session as landed in a table.
pub fn app_id(session: &str) -> String {
    format!("stretchcap-session:{session}")
}

/// The commit properties of a session's commit: its application transaction.
pub fn session_commit(session: &str) -> CommitProperties {
    CommitProperties::default().with_application_transaction(Transaction::new(app_id(session), 1))
}

/// The table at `url`, or `None` if there is none yet.
pub async fn open(url: &Url, options: &HashMap<String, String>) -> Result<Option<DeltaTable>> {
    // delta-rs refuses a local table location that does not exist.
    if let Ok(path) = url.to_file_path()
        && !path.join("_delta_log").is_dir()
    {
        return Ok(None);
    }
    let builder = DeltaTableBuilder::from_url(url.clone())
        .map_err(ArchiveError::delta(url))?
        .with_storage_options(options.clone());
    match builder.load().await {
        Ok(table) => Ok(Some(table)),
        Err(DeltaTableError::NotATable(_)) => Ok(None),
        Err(e) => Err(ArchiveError::Delta { table: url.to_string(), source: e }),
    }
}

/// The configuration (`stretchcap.schema`, `stretchcap.unit.*`, ...) of the archive's table
/// of `stream`, or `None` if nothing has been pushed into it yet.
pub async fn configuration(archive: &crate::Archive, stream: &str) -> Result<Option<HashMap<String, String>>> {
    let url = archive.stream_table(stream)?;
    let Some(table) = open(&url, archive.options()).await? else {
        return Ok(None);
    };
    let state = table.snapshot().map_err(ArchiveError::delta(&url))?;
    Ok(Some(state.metadata().configuration().clone()))
}

/// Whether `session` has landed in `table`.
pub async fn holds(table: &DeltaTable, url: &Url, session: &str) -> Result<bool> {
    let state = table.snapshot().map_err(ArchiveError::delta(url))?;
    let version = state
        .transaction_version(table.log_store().as_ref(), app_id(session))
        .await
        .map_err(ArchiveError::delta(url))?;
    Ok(version.is_some())
}

/// Creates the table at `url` with `schema`, partitioned by `partitions`, its
/// `configuration` the stream's schema metadata. `None` if another process created it first.
pub async fn create(
    url: &Url,
    options: &HashMap<String, String>,
    name: &str,
    schema: &SchemaRef,
    partitions: &[&str],
    configuration: HashMap<String, String>,
) -> Result<Option<DeltaTable>> {
    let delta: StructType = schema.as_ref().try_into_kernel().map_err(|e| ArchiveError::Delta {
        table: url.to_string(),
        source: DeltaTableError::Generic(format!("converting the schema: {e}")),
    })?;
    if let Ok(path) = url.to_file_path() {
        std::fs::create_dir_all(&path).map_err(|e| ArchiveError::Location {
            url: url.to_string(),
            detail: format!("creating {}: {e}", path.display()),
        })?;
    }
    let made = CreateBuilder::new()
        .with_location(url.as_str())
        .with_storage_options(options.clone())
        .with_table_name(name)
        .with_columns(delta.fields().cloned())
        .with_partition_columns(partitions.iter().map(|p| p.to_string()))
        .with_configuration(configuration.into_iter().map(|(k, v)| (k, Some(v))))
        // Our keys are `stretchcap.*`, not Delta's own properties.
        .with_raise_if_key_not_exists(false)
        .await;
    match made {
        Ok(table) => Ok(Some(table)),
        // Lost the race to create it: the caller reloads.
        Err(e) if lost_race(&e) || open(url, options).await?.is_some() => Ok(None),
        Err(e) => Err(ArchiveError::Delta { table: url.to_string(), source: e }),
    }
}

/// Whether `e` is another writer's commit winning over ours (then reload and retry).
pub fn lost_race(e: &DeltaTableError) -> bool {
    match e {
        DeltaTableError::VersionAlreadyExists(_) => true,
        DeltaTableError::Transaction { source } => matches!(
            source,
            TransactionError::CommitConflict(_)
                | TransactionError::VersionAlreadyExists(_)
                | TransactionError::MaxCommitAttempts(_)
        ),
        _ => false,
    }
}
