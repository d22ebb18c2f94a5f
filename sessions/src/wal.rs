//! The write-ahead log: an Arrow IPC stream file, one batch per flush, fsynced.

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use arrow::datatypes::SchemaRef;
use arrow::ipc::reader::StreamReader;
use arrow::ipc::writer::StreamWriter;
use arrow::record_batch::RecordBatch;

use crate::error::SessionError;

/// An open WAL being appended to. Each batch is encoded in memory first and then written
/// at the end of the last intact batch, so a write that fails (a full disk) is cut off
/// again and the same file takes the retry: one WAL however often a flush is retried.
pub struct WalWriter {
    path: PathBuf,
    encoder: StreamWriter<Vec<u8>>,
    file: File,
    good_len: u64,
    rows: u64,
}

impl WalWriter {
    /// Creates the WAL at `path` and makes its schema header durable; a WAL that could not
    /// take its header is removed again.
    pub fn create(path: &Path, schema: &SchemaRef) -> Result<WalWriter, SessionError> {
        let file = File::options()
            .create_new(true)
            .write(true)
            .open(path)
            .map_err(SessionError::io(path, "creating the WAL"))?;
        let encoder = StreamWriter::try_new(Vec::new(), schema)
            .map_err(|source| SessionError::Ipc { path: path.to_path_buf(), source })?;
        let mut wal = WalWriter { path: path.to_path_buf(), encoder, file, good_len: 0, rows: 0 };
        if let Err(e) = wal.write_encoded() {
            drop(wal);
            let _ = std::fs::remove_file(path);
            return Err(e);
        }
        Ok(wal)
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Bytes written so far (intact batches and the header).
    pub fn bytes(&self) -> u64 {
        self.good_len
    }

    /// Appends `batch` and makes it durable (write, fsync). On failure the file is cut
    /// back to its last intact batch and stays usable.
    pub fn append_durable(&mut self, batch: &RecordBatch) -> Result<(), SessionError> {
        self.encoder.write(batch).map_err(|source| SessionError::Ipc { path: self.path.clone(), source })?;
        self.write_encoded()?;
        self.rows += batch.num_rows() as u64;
        Ok(())
    }

    /// Writes what the encoder holds after the last intact bytes and fsyncs.
    fn write_encoded(&mut self) -> Result<(), SessionError> {
        let bytes = std::mem::take(self.encoder.get_mut());
        let result = self
            .file
            .seek(SeekFrom::Start(self.good_len))
            .and_then(|_| self.file.write_all(&bytes))
            .map_err(SessionError::io(&self.path, "writing the WAL"))
            .and_then(|()| self.file.sync_data().map_err(SessionError::io(&self.path, "fsync of the WAL")));
        match result {
            Ok(()) => {
                self.good_len += bytes.len() as u64;
                Ok(())
            }
            Err(e) => {
                // Best effort: a torn tail left here is cut off by recovery anyway.
                let _ = self.file.set_len(self.good_len);
                Err(e)
            }
        }
    }

    /// Writes the end-of-stream marker and closes the file.
    pub fn finish(mut self) -> Result<PathBuf, SessionError> {
        self.encoder.finish().map_err(|source| SessionError::Ipc { path: self.path.clone(), source })?;
        self.write_encoded()?;
        Ok(self.path)
    }
}

/// Counts the bytes the IPC reader actually consumed.
struct CountingReader<R> {
    inner: R,
    consumed: u64,
}

impl<R: Read> Read for CountingReader<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.consumed += n as u64;
        Ok(n)
    }
}

/// The intact batches of a WAL, read one at a time, tolerating a torn tail.
///
/// Compaction streams them into the segment, so a WAL never has to fit in memory at once;
/// once the iterator is done, [`WalBatches::discarded_bytes`] and
/// [`WalBatches::stop_reason`] say how much of the file could not be read, and why.
pub struct WalBatches {
    reader: StreamReader<CountingReader<BufReader<File>>>,
    len: u64,
    good_end: u64,
    stop_reason: Option<String>,
    done: bool,
}

impl WalBatches {
    /// Opens the WAL at `path`; fails only if its header (schema) cannot be read.
    pub fn open(path: &Path) -> Result<WalBatches, SessionError> {
        let file = File::open(path).map_err(SessionError::io(path, "opening the WAL"))?;
        let len = file.metadata().map_err(SessionError::io(path, "stat of the WAL"))?.len();
        let counting = CountingReader { inner: BufReader::new(file), consumed: 0 };
        let reader = StreamReader::try_new(counting, None)
            .map_err(|source| SessionError::Ipc { path: path.to_path_buf(), source })?;
        let good_end = reader.get_ref().consumed;
        Ok(WalBatches { reader, len, good_end, stop_reason: None, done: false })
    }

    /// The schema in the WAL's header.
    pub fn schema(&self) -> SchemaRef {
        self.reader.schema()
    }

    /// Bytes after the last intact batch read so far (all of them once iteration is done).
    pub fn discarded_bytes(&self) -> u64 {
        self.len.saturating_sub(self.good_end)
    }

    /// Why reading stopped before the end of the file, if it did (known once done).
    pub fn stop_reason(&self) -> Option<String> {
        match &self.stop_reason {
            None if self.done && self.discarded_bytes() > 0 => Some("bytes after the end-of-stream marker".into()),
            reason => reason.clone(),
        }
    }
}

impl Iterator for WalBatches {
    type Item = RecordBatch;

    fn next(&mut self) -> Option<RecordBatch> {
        if self.done {
            return None;
        }
        match self.reader.next() {
            Some(Ok(batch)) => {
                self.good_end = self.reader.get_ref().consumed;
                Some(batch)
            }
            Some(Err(e)) => {
                self.stop_reason = Some(e.to_string());
                self.done = true;
                None
            }
            None => {
                self.good_end = self.reader.get_ref().consumed;
                self.done = true;
                None
            }
        }
    }
}
