//! Errors of the archive; each names the session, stream, table or query at fault.

use std::path::PathBuf;

/// An error pushing to or querying an archive.
#[derive(Debug, thiserror::Error)]
pub enum ArchiveError {
    /// The archive's URL is not one this build can reach.
    #[error("archive `{url}`: {detail}")]
    Location {
        /// The URL as given.
        url: String,
        /// What is wrong with it.
        detail: String,
    },
    /// A session cannot be pushed as it stands (open, damaged, not a session).
    #[error("session {path}: {detail}")]
    Session {
        /// The session directory.
        path: PathBuf,
        /// Why it cannot be pushed.
        detail: String,
    },
    /// The session store could not read the session.
    #[error("session {path}: {source}")]
    Store {
        /// The session directory.
        path: PathBuf,
        /// The store's error.
        #[source]
        source: stretchcap_sessions::SessionError,
    },
    /// A segment of a session could not be read.
    #[error("{path}: {detail}")]
    Segment {
        /// The segment file.
        path: PathBuf,
        /// What the Parquet reader said.
        detail: String,
    },
    /// A stream's rows do not fit a Delta table (a type Delta has no counterpart for, a value
    /// out of range, a column the archive reserves).
    #[error("stream `{stream}` of session `{session}`: {detail}")]
    Schema {
        /// The session's id.
        session: String,
        /// The stream.
        stream: String,
        /// What does not fit.
        detail: String,
    },
    /// Delta Lake refused an operation on a table.
    #[error("table `{table}`: {source}")]
    Delta {
        /// The table's URL.
        table: String,
        /// What delta-rs said.
        #[source]
        source: deltalake::DeltaTableError,
    },
    /// A query failed to plan or run.
    #[error("query `{sql}`: {detail}")]
    Query {
        /// The SQL as given.
        sql: String,
        /// What DataFusion said.
        detail: String,
    },
}

/// The archive's result type.
pub type Result<T> = std::result::Result<T, ArchiveError>;

impl ArchiveError {
    pub(crate) fn delta(table: &url::Url) -> impl FnOnce(deltalake::DeltaTableError) -> ArchiveError + '_ {
        move |source| ArchiveError::Delta { table: table.to_string(), source }
    }
}
