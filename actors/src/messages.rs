//! Messages shared by every stage.

/// A batch of rows of one stream, sent to its recorder or to the next stage.
#[derive(Clone, Debug)]
pub struct Rows<R>(pub Vec<R>);

/// Asks a stage to finish everything queued before it (and flush what it buffers); the
/// reply comes once it has. Shutdown drains stages in graph order so nothing is lost.
#[derive(Clone, Copy, Debug, Default)]
pub struct Drain;

/// Asks a recorder to flush, compact and close its stream; sent at shutdown after every
/// stage was drained, so that the session's files are complete when shutdown returns.
#[derive(Clone, Copy, Debug, Default)]
pub struct CloseStream;
