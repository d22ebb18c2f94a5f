//! The crate's error type.

/// What went wrong while fitting, evaluating, saving or loading a model.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// The data cannot be used as given (shapes, sizes, non-finite values).
    #[error("bad data: {0}")]
    Data(String),
    /// A hyperparameter or option is out of range.
    #[error("bad setting: {0}")]
    Setting(String),
    /// A tensor operation failed inside candle.
    #[error("tensor: {0}")]
    Tensor(#[from] candle_core::Error),
    /// A linear system could not be solved.
    #[error("linear algebra: {0}")]
    Linalg(String),
    /// The support vector solver refused its input.
    #[error("support vector regression: {0}")]
    Svr(String),
    /// A checkpoint file could not be read or written.
    #[error("{path}: {message}")]
    Checkpoint {
        /// The file.
        path: String,
        /// What failed.
        message: String,
    },
    /// The model was trained for another sensor layout or marker set.
    #[error("{0}")]
    Incompatible(String),
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, LearnError>;
