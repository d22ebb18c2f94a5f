//! The write-ahead log: an Arrow IPC stream file, one batch per flush, fsynced.

use std::fs::File;
use std::io::{BufReader, BufWriter, Read};
use std::path::{Path, PathBuf};

use arrow::datatypes::SchemaRef;
use arrow::ipc::reader::StreamReader;
use arrow::ipc::writer::StreamWriter;
use arrow::record_batch::RecordBatch;

use crate::error::SessionError;

/// An open WAL being appended to.
pub struct WalWriter {
    path: PathBuf,
    writer: StreamWriter<BufWriter<File>>,
    rows: u64,
}

impl WalWriter {
    /// Creates the WAL at `path` and makes its schema header durable.
    pub fn create(path: &Path, schema: &SchemaRef) -> Result<WalWriter, SessionError> {
        let file = File::options()
            .create_new(true)
            .write(true)
            .open(path)
            .map_err(SessionError::io(path, "creating the WAL"))?;
        let writer = StreamWriter::try_new(BufWriter::new(file), schema)
            .map_err(|source| SessionError::Ipc { path: path.to_path_buf(), source })?;
        let mut wal = WalWriter { path: path.to_path_buf(), writer, rows: 0 };
        wal.sync()?;
        Ok(wal)
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Appends `batch` and makes it durable (write, flush, fsync).
    pub fn append_durable(&mut self, batch: &RecordBatch) -> Result<(), SessionError> {
        self.writer.write(batch).map_err(|source| SessionError::Ipc { path: self.path.clone(), source })?;
        self.rows += batch.num_rows() as u64;
        self.sync()
    }

    fn sync(&mut self) -> Result<(), SessionError> {
        self.writer.flush().map_err(|source| SessionError::Ipc { path: self.path.clone(), source })?;
        self.writer.get_ref().get_ref().sync_data().map_err(SessionError::io(&self.path, "fsync of the WAL"))
    }

    /// Writes the end-of-stream marker and closes the file.
    pub fn finish(mut self) -> Result<PathBuf, SessionError> {
        self.writer.finish().map_err(|source| SessionError::Ipc { path: self.path.clone(), source })?;
        self.sync()?;
        Ok(self.path)
    }
}

/// What could be read back from a WAL.
pub struct WalContents {
    /// The schema in the WAL's header.
    pub schema: SchemaRef,
    /// Every intact batch, in order.
    pub batches: Vec<RecordBatch>,
    /// Bytes after the last intact batch that could not be read (a torn or corrupt tail).
    pub discarded_bytes: u64,
    /// Why reading stopped early, if it did.
    pub stop_reason: Option<String>,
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

/// Reads every intact batch of the WAL at `path`, tolerating a torn tail.
///
/// Fails only if the header (schema) itself cannot be read.
pub fn read_wal(path: &Path) -> Result<WalContents, SessionError> {
    let file = File::open(path).map_err(SessionError::io(path, "opening the WAL"))?;
    let len = file.metadata().map_err(SessionError::io(path, "stat of the WAL"))?.len();
    let counting = CountingReader { inner: BufReader::new(file), consumed: 0 };
    let mut reader = StreamReader::try_new(counting, None)
        .map_err(|source| SessionError::Ipc { path: path.to_path_buf(), source })?;
    let schema = reader.schema();
    let mut batches = Vec::new();
    let mut good_end = reader.get_ref().consumed;
    let mut stop_reason = None;
    loop {
        match reader.next() {
            Some(Ok(batch)) => {
                batches.push(batch);
                good_end = reader.get_ref().consumed;
            }
            Some(Err(e)) => {
                stop_reason = Some(e.to_string());
                break;
            }
            None => {
                good_end = reader.get_ref().consumed;
                break;
            }
        }
    }
    let discarded_bytes = len.saturating_sub(good_end);
    if discarded_bytes > 0 && stop_reason.is_none() {
        stop_reason = Some("bytes after the end-of-stream marker".into());
    }
    Ok(WalContents { schema, batches, discarded_bytes, stop_reason })
}
