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

/// An error and its causes, joined by ": ": how logs, replies and the binary print one.
pub fn error_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut out = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        out.push_str(": ");
        out.push_str(&c.to_string());
        cause = c.source();
    }
    out
}
