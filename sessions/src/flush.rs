//! When buffered rows are made durable, and when a WAL becomes a segment.

use serde::{Deserialize, Serialize};

/// The write-ahead log's flush and compaction policy.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlushPolicy {
    /// Flush (write + fsync) once this many rows are buffered.
    pub rows: usize,
    /// Flush once the oldest buffered row has waited this long, in ms.
    pub interval_ms: u64,
    /// Compact the WAL into a Parquet segment once it holds this many rows.
    pub segment_rows: u64,
    /// Rows kept in memory while flushes fail (a full disk): rows beyond them are counted
    /// as lost, so a writer that cannot write stays bounded.
    pub max_pending_rows: usize,
}

impl Default for FlushPolicy {
    fn default() -> Self {
        Self { rows: 4096, interval_ms: 100, segment_rows: 100_000, max_pending_rows: 65_536 }
    }
}

impl FlushPolicy {
    /// The flush interval in ns.
    pub fn interval_ns(&self) -> u64 {
        self.interval_ms.saturating_mul(1_000_000)
    }
}
