//! Errors of the actor spine.

/// An error starting or running a stage.
#[derive(Debug, thiserror::Error)]
pub enum SpineError {
    /// The session store failed.
    #[error(transparent)]
    Session(#[from] stretchcap_sessions::SessionError),
    /// A downstream stage is not running (stopped for good).
    #[error("edge `{edge}`: the receiving stage is not running")]
    Disconnected {
        /// The edge's name.
        edge: String,
    },
    /// A stage could not start.
    #[error("stage `{stage}` could not start: {detail}")]
    Start {
        /// The stage.
        stage: String,
        /// Why.
        detail: String,
    },
}
