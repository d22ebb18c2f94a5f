//! Configuration errors: each names the file, the position and the key.

use std::path::PathBuf;

/// An error in a configuration file.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// The file.
        file: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The TOML is malformed or does not fit the schema (unknown key, wrong type).
    #[error("{file}:{line}:{column}: {key}: {message}")]
    Invalid {
        /// The file.
        file: PathBuf,
        /// 1-based line of the offending text.
        line: usize,
        /// 1-based column of the offending text.
        column: usize,
        /// The dotted key path (`flush.interval_ms`), or `(top level)`.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// The values parse but are not usable (e.g. a zero flush interval, a missing layout).
    #[error("{file}: {key}: {message}")]
    Value {
        /// The file.
        file: PathBuf,
        /// The dotted key path.
        key: String,
        /// What is wrong.
        message: String,
    },
}
