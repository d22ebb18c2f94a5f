//! Errors of the session store; every one names the file it concerns.

use std::path::PathBuf;

use stretchcap_schemas::SchemaError;

/// An error reading or writing a session.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// A file-system operation failed.
    #[error("{path}: {op}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What was being done.
        op: &'static str,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// An Arrow IPC (write-ahead log) file could not be written or read.
    #[error("{path}: Arrow IPC: {source}")]
    Ipc {
        /// The WAL file.
        path: PathBuf,
        /// What Arrow said.
        #[source]
        source: arrow::error::ArrowError,
    },
    /// A Parquet segment could not be written or read (truncated or corrupt).
    #[error("{path}: Parquet segment unreadable or corrupt: {source}")]
    Parquet {
        /// The segment file.
        path: PathBuf,
        /// What Parquet said.
        #[source]
        source: parquet::errors::ParquetError,
    },
    /// A file's schema does not fit the stream, or is newer than this build.
    #[error("{path}: {source}")]
    Schema {
        /// The file.
        path: PathBuf,
        /// The schema error.
        #[source]
        source: SchemaError,
    },
    /// The manifest is missing, unreadable or from a newer format.
    #[error("{path}: manifest: {detail}")]
    Manifest {
        /// The manifest file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// A stream name that is not of the record kind asked for.
    #[error("{path}: {detail}")]
    StreamName {
        /// The stream directory the name would be.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// Another writer holds the session or the stream.
    #[error("{path}: {detail}")]
    Busy {
        /// The session or stream directory.
        path: PathBuf,
        /// Who holds it.
        detail: String,
    },
}

impl SessionError {
    /// An I/O error on `path` while doing `op`.
    pub(crate) fn io(path: impl Into<PathBuf>, op: &'static str) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| SessionError::Io { path, op, source }
    }
}
