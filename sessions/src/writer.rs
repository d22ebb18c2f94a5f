//! Appending rows to one stream: buffer, flush to the WAL, compact into segments.

use std::path::PathBuf;

use arrow::datatypes::SchemaRef;
use stretchcap_schemas::{HostTimeNs, StreamRecord, schema_of, to_batch};

use crate::error::SessionError;
use crate::flush::FlushPolicy;
use crate::lease::WriterLease;
use crate::paths::{FileKind, list_stream_files, wal_path};
use crate::recovery::{RecoveredWal, compact_wal};
use crate::wal::WalWriter;

/// What a flush made durable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FlushReport {
    /// Rows written by this flush.
    pub rows: usize,
    /// Rows of this writer that are durable in total.
    pub durable_rows: u64,
}

/// Counters of one stream writer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StreamStats {
    /// Rows accepted by `append`.
    pub accepted_rows: u64,
    /// Rows fsynced to a WAL.
    pub durable_rows: u64,
    /// Flushes done.
    pub flushes: u64,
    /// Segments compacted.
    pub segments: u64,
    /// Bytes of Arrow data flushed (the in-memory size of the batches).
    pub bytes: u64,
    /// Flushes that failed (their rows stayed buffered for the next try).
    pub failed_flushes: u64,
    /// Rows refused because `max_pending_rows` were already waiting for a failing disk.
    pub lost_rows: u64,
}

/// A WAL is compacted into a segment once it holds this many bytes, whatever its rows.
/// A raw datagram's row is ~20 times a board reading's, so a mocap stream that never
/// reached `segment_rows` was compacted whole at close: in a 600 s replay the close spent
/// twice the CPU it does with this bound (`docs/benchmarks.md`, acquisition). About 5 MB of
/// Parquet under zstd.
pub const SEGMENT_BYTES: u64 = 16 << 20;

/// The longest wait between two tries of a failing flush, ns.
const RETRY_MAX_NS: u64 = 5_000_000_000;

/// The single writer of one stream of a session.
pub struct StreamWriter<R: StreamRecord> {
    _lease: WriterLease,
    /// The stream's name (`R::STREAM`, or another stream of its kind).
    stream: String,
    dir: PathBuf,
    schema: SchemaRef,
    policy: FlushPolicy,
    pending: Vec<R>,
    pending_since: Option<HostTimeNs>,
    wal: Option<WalWriter>,
    wal_seq: u64,
    next_seq: u64,
    stats: StreamStats,
    retry: Option<Retry>,
    /// The last full WAL's compaction into a segment, running on a thread of its own.
    compacting: Option<Compaction>,
}

/// A full WAL being compacted in the background: the writer goes on into a new WAL
/// instead of stalling its stream (and, through its mailbox, the stages upstream) while the
/// segment is encoded and fsynced. At most one runs per stream; the next rotation, the
/// close and a drop wait for it. Should the process die first, the WAL is still there and
/// the next open compacts it, as after any crash.
struct Compaction {
    wal: PathBuf,
    thread: std::thread::JoinHandle<Result<RecoveredWal, SessionError>>,
}

/// When a failing flush is tried again: after the flush interval, doubling up to 5 s.
#[derive(Clone, Copy, Debug)]
struct Retry {
    at: HostTimeNs,
    delay_ns: u64,
}

impl<R: StreamRecord> std::fmt::Debug for StreamWriter<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StreamWriter").field("stream", &self.stream).field("stats", &self.stats).finish()
    }
}

impl<R: StreamRecord> StreamWriter<R> {
    /// Opens the writer; called by `Session::writer` after recovering the stream.
    pub(crate) fn new(
        lease: WriterLease,
        dir: PathBuf,
        policy: FlushPolicy,
        stream: &str,
    ) -> Result<Self, SessionError> {
        let files = list_stream_files(&dir).map_err(SessionError::io(&dir, "listing the stream"))?;
        let next_seq = files
            .iter()
            .map(|(k, _)| match k {
                FileKind::Wal(s) | FileKind::Segment(s) | FileKind::PartialSegment(s) => *s,
            })
            .max()
            .map_or(1, |s| s + 1);
        Ok(StreamWriter {
            _lease: lease,
            stream: stream.to_string(),
            dir,
            schema: schema_of::<R>(),
            policy,
            pending: Vec::new(),
            pending_since: None,
            wal: None,
            wal_seq: 0,
            next_seq,
            stats: StreamStats::default(),
            retry: None,
            compacting: None,
        })
    }

    /// Accepts `row`, flushing if the policy says so. While flushes fail, rows stay buffered
    /// up to `max_pending_rows`; rows beyond are counted in [`StreamStats::lost_rows`], and
    /// the flush is tried again on a backoff, not on every row.
    pub fn append(&mut self, row: R, now: HostTimeNs) -> Result<Option<FlushReport>, SessionError> {
        if self.pending.len() >= self.policy.max_pending_rows {
            self.stats.lost_rows += 1;
            return self.tick(now);
        }
        self.pending.push(row);
        self.pending_since.get_or_insert(now);
        self.stats.accepted_rows += 1;
        if self.retry.is_none() && self.pending.len() >= self.policy.rows {
            return self.flush_at(now);
        }
        self.tick(now)
    }

    /// Flushes if the oldest buffered row has waited longer than the flush interval (or,
    /// after a failed flush, once its retry is due).
    pub fn tick(&mut self, now: HostTimeNs) -> Result<Option<FlushReport>, SessionError> {
        let due = match (self.retry, self.pending_since) {
            (Some(r), _) => now >= r.at,
            (None, Some(since)) => now.saturating_since(since) >= self.policy.interval_ns(),
            (None, None) => false,
        };
        if due { self.flush_at(now) } else { Ok(None) }
    }

    fn flush_at(&mut self, now: HostTimeNs) -> Result<Option<FlushReport>, SessionError> {
        let result = self.flush();
        if result.is_err() {
            let delay_ns = self.retry.map_or(self.policy.interval_ns(), |r| r.delay_ns.saturating_mul(2));
            let delay_ns = delay_ns.clamp(1_000_000, RETRY_MAX_NS);
            self.retry = Some(Retry { at: HostTimeNs(now.0.saturating_add(delay_ns)), delay_ns });
        }
        result
    }

    /// Whether the last flush failed (the rows wait for the next try).
    pub fn failing(&self) -> bool {
        self.retry.is_some()
    }

    /// Writes the buffered rows to the WAL as one batch and fsyncs it.
    ///
    /// On failure the rows stay buffered and the WAL is cut back to its last intact batch,
    /// so a later flush retries into the same file without losing what was accepted.
    pub fn flush(&mut self) -> Result<Option<FlushReport>, SessionError> {
        if self.pending.is_empty() {
            self.retry = None;
            return Ok(None);
        }
        let result = self.write_pending();
        if result.is_err() {
            self.stats.failed_flushes += 1;
        } else {
            self.retry = None;
        }
        result
    }

    fn write_pending(&mut self) -> Result<Option<FlushReport>, SessionError> {
        let batch =
            to_batch(&self.pending).map_err(|source| SessionError::Schema { path: self.dir.clone(), source })?;
        let wal = match &mut self.wal {
            Some(wal) => wal,
            None => {
                let seq = self.next_seq;
                self.next_seq += 1;
                self.wal_seq = seq;
                self.wal.insert(WalWriter::create(&wal_path(&self.dir, seq), &self.schema)?)
            }
        };
        wal.append_durable(&batch)?;
        let rows = self.pending.len();
        self.pending.clear();
        self.pending_since = None;
        self.stats.durable_rows += rows as u64;
        self.stats.flushes += 1;
        self.stats.bytes += batch.get_array_memory_size() as u64;
        if self.wal.as_ref().is_some_and(|w| w.rows() >= self.policy.segment_rows || w.bytes() >= SEGMENT_BYTES) {
            self.rotate()?;
        }
        Ok(Some(FlushReport { rows, durable_rows: self.stats.durable_rows }))
    }

    /// Closes the current WAL and compacts it into a Parquet segment in the background,
    /// once the previous compaction is done. A failed compaction is reported here, after
    /// the next has started: its WAL stays on disk, and the next open of the stream
    /// compacts it, so no row is lost.
    fn rotate(&mut self) -> Result<(), SessionError> {
        let previous = self.join_compaction();
        if let Some(wal) = self.wal.take() {
            let path = wal.finish()?;
            let (dir, seq, file, stream) = (self.dir.clone(), self.wal_seq, path.clone(), self.stream.clone());
            let thread = std::thread::Builder::new()
                .name(format!("compact-{stream}"))
                .spawn(move || compact_wal(&stream, &dir, &file, seq))
                .map_err(SessionError::io(&path, "starting the WAL's compaction"))?;
            self.compacting = Some(Compaction { wal: path, thread });
        }
        previous
    }

    /// Waits for the compaction in progress, if any.
    fn join_compaction(&mut self) -> Result<(), SessionError> {
        let Some(c) = self.compacting.take() else { return Ok(()) };
        let recovered = c.thread.join().map_err(|_| SessionError::Io {
            path: c.wal.clone(),
            op: "compacting the WAL",
            source: std::io::Error::other("the compaction thread panicked"),
        })??;
        if recovered.discarded_bytes > 0 {
            tracing::warn!(stream = %self.stream, file = %recovered.file, "WAL had an unreadable tail at compaction");
        }
        self.stats.segments += 1;
        Ok(())
    }

    /// Flushes, compacts and closes the stream; returns once every segment is written.
    pub fn close(mut self) -> Result<StreamStats, SessionError> {
        self.flush()?;
        self.rotate()?;
        self.join_compaction()?;
        Ok(self.stats)
    }

    /// This writer's counters.
    pub fn stats(&self) -> StreamStats {
        self.stats
    }

    /// Rows accepted but not yet durable.
    pub fn pending_rows(&self) -> usize {
        self.pending.len()
    }
}

impl<R: StreamRecord> Drop for StreamWriter<R> {
    /// Makes buffered rows durable (a panicking stage must not lose accepted rows) and
    /// closes the WAL; the next open of the stream compacts it.
    fn drop(&mut self) {
        if let Err(e) = self.flush() {
            tracing::error!(stream = %self.stream, error = %e, "could not flush on drop");
        }
        if let Some(wal) = self.wal.take()
            && let Err(e) = wal.finish()
        {
            tracing::error!(stream = %self.stream, error = %e, "could not close the WAL on drop");
        }
        // The lease is released after this: no compaction may still be writing the stream.
        if let Err(e) = self.join_compaction() {
            tracing::error!(stream = %self.stream, error = %e, "compaction failed; the next open compacts the WAL");
        }
    }
}
