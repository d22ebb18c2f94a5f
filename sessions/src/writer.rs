//! Appending rows to one stream: buffer, flush to the WAL, compact into segments.

use std::path::PathBuf;

use arrow::datatypes::SchemaRef;
use stretchcap_schemas::{HostTimeNs, StreamRecord, schema_of, to_batch};

use crate::error::SessionError;
use crate::flush::FlushPolicy;
use crate::lease::WriterLease;
use crate::paths::{FileKind, list_stream_files, wal_path};
use crate::recovery::compact_wal;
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
}

/// The single writer of one stream of a session.
pub struct StreamWriter<R: StreamRecord> {
    _lease: WriterLease,
    dir: PathBuf,
    schema: SchemaRef,
    policy: FlushPolicy,
    pending: Vec<R>,
    pending_since: Option<HostTimeNs>,
    wal: Option<WalWriter>,
    wal_seq: u64,
    next_seq: u64,
    stats: StreamStats,
}

impl<R: StreamRecord> std::fmt::Debug for StreamWriter<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StreamWriter").field("stream", &R::STREAM).field("stats", &self.stats).finish()
    }
}

impl<R: StreamRecord> StreamWriter<R> {
    /// Opens the writer; called by `Session::writer` after recovering the stream.
    pub(crate) fn new(lease: WriterLease, dir: PathBuf, policy: FlushPolicy) -> Result<Self, SessionError> {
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
            dir,
            schema: schema_of::<R>(),
            policy,
            pending: Vec::new(),
            pending_since: None,
            wal: None,
            wal_seq: 0,
            next_seq,
            stats: StreamStats::default(),
        })
    }

    /// Accepts `row`, flushing if the policy says so.
    pub fn append(&mut self, row: R, now: HostTimeNs) -> Result<Option<FlushReport>, SessionError> {
        self.pending.push(row);
        self.pending_since.get_or_insert(now);
        self.stats.accepted_rows += 1;
        if self.pending.len() >= self.policy.rows {
            return self.flush();
        }
        self.tick(now)
    }

    /// Flushes if the oldest buffered row has waited longer than the flush interval.
    pub fn tick(&mut self, now: HostTimeNs) -> Result<Option<FlushReport>, SessionError> {
        match self.pending_since {
            Some(since) if now.saturating_since(since) >= self.policy.interval_ns() => self.flush(),
            _ => Ok(None),
        }
    }

    /// Writes the buffered rows to the WAL as one batch and fsyncs it.
    ///
    /// On failure the rows stay buffered (and the WAL is abandoned for a new one), so a
    /// later flush can retry without losing what was accepted.
    pub fn flush(&mut self) -> Result<Option<FlushReport>, SessionError> {
        if self.pending.is_empty() {
            return Ok(None);
        }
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
        if let Err(e) = wal.append_durable(&batch) {
            // A half-written IPC message poisons the file: start a fresh WAL next time;
            // recovery keeps this one's intact batches.
            self.wal = None;
            return Err(e);
        }
        let rows = self.pending.len();
        self.pending.clear();
        self.pending_since = None;
        self.stats.durable_rows += rows as u64;
        self.stats.flushes += 1;
        self.stats.bytes += batch.get_array_memory_size() as u64;
        if self.wal.as_ref().is_some_and(|w| w.rows() >= self.policy.segment_rows) {
            self.rotate()?;
        }
        Ok(Some(FlushReport { rows, durable_rows: self.stats.durable_rows }))
    }

    /// Closes the current WAL and compacts it into a Parquet segment.
    fn rotate(&mut self) -> Result<(), SessionError> {
        if let Some(wal) = self.wal.take() {
            let path = wal.finish()?;
            let recovered = compact_wal(R::STREAM, &self.dir, &path, self.wal_seq)?;
            if recovered.discarded_bytes > 0 {
                tracing::warn!(stream = R::STREAM, file = %recovered.file, "WAL had an unreadable tail at compaction");
            }
            self.stats.segments += 1;
        }
        Ok(())
    }

    /// Flushes, compacts and closes the stream.
    pub fn close(mut self) -> Result<StreamStats, SessionError> {
        self.flush()?;
        self.rotate()?;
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
            tracing::error!(stream = R::STREAM, error = %e, "could not flush on drop");
        }
        if let Some(wal) = self.wal.take()
            && let Err(e) = wal.finish()
        {
            tracing::error!(stream = R::STREAM, error = %e, "could not close the WAL on drop");
        }
    }
}
