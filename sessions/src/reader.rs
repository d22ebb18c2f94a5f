//! Reading a stream back in order, across its segments.

use std::path::{Path, PathBuf};

use arrow::record_batch::RecordBatch;
use parquet::arrow::arrow_reader::ParquetRecordBatchReader;
use stretchcap_schemas::{StreamRecord, check_schema, from_batch};

use crate::error::SessionError;
use crate::paths::{FileKind, list_stream_files, stream_dir};
use crate::segment::open_segment;

/// One segment of a stream.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SegmentInfo {
    /// Its sequence number.
    pub seq: u64,
    /// Its path.
    pub path: PathBuf,
}

/// The segments of stream `name` in the session at `session`, in order.
pub fn list_segments(session: &Path, name: &str) -> Result<Vec<SegmentInfo>, SessionError> {
    let dir = stream_dir(session, name);
    let files = list_stream_files(&dir).map_err(SessionError::io(&dir, "listing the stream"))?;
    Ok(files
        .into_iter()
        .filter_map(|(kind, path)| match kind {
            FileKind::Segment(seq) => Some(SegmentInfo { seq, path }),
            _ => None,
        })
        .collect())
}

/// An ordered reader over the rows of stream `R`, segment after segment.
///
/// A segment that cannot be read yields one error naming it; the reader then moves on to
/// the next segment, so every intact segment stays readable.
pub struct StreamReader<R: StreamRecord> {
    segments: std::vec::IntoIter<SegmentInfo>,
    current: Option<(PathBuf, ParquetRecordBatchReader)>,
    _rows: std::marker::PhantomData<R>,
}

impl<R: StreamRecord> StreamReader<R> {
    /// A reader over stream `R` of the session at `session`.
    pub fn open(session: &Path) -> Result<Self, SessionError> {
        Self::open_named(session, R::STREAM)
    }

    /// A reader over the stream `name` of kind `R` (see [`crate::Session::named_writer`]).
    pub fn open_named(session: &Path, name: &str) -> Result<Self, SessionError> {
        crate::session::check_stream_name::<R>(name, &stream_dir(session, name))?;
        Ok(StreamReader {
            segments: list_segments(session, name)?.into_iter(),
            current: None,
            _rows: std::marker::PhantomData,
        })
    }

    /// Every row of every segment; fails on the first unreadable segment.
    pub fn read_all(self) -> Result<Vec<R>, SessionError> {
        let mut rows = Vec::new();
        for batch in self {
            rows.extend(batch?);
        }
        Ok(rows)
    }

    fn next_batch(&mut self) -> Option<Result<RecordBatch, SessionError>> {
        loop {
            if let Some((path, reader)) = self.current.as_mut() {
                match reader.next() {
                    Some(Ok(batch)) => return Some(Ok(batch)),
                    Some(Err(source)) => {
                        let path = path.clone();
                        self.current = None;
                        return Some(Err(SessionError::Ipc { path, source }));
                    }
                    None => self.current = None,
                }
            }
            let segment = self.segments.next()?;
            match open_segment(&segment.path) {
                Ok((schema, reader)) => {
                    let name = segment.path.display().to_string();
                    if let Err(source) = check_schema::<R>(&schema, &name) {
                        return Some(Err(SessionError::Schema { path: segment.path, source }));
                    }
                    self.current = Some((segment.path, reader));
                }
                Err(e) => return Some(Err(e)),
            }
        }
    }
}

impl<R: StreamRecord> Iterator for StreamReader<R> {
    type Item = Result<Vec<R>, SessionError>;

    /// The next batch of rows, in order.
    fn next(&mut self) -> Option<Self::Item> {
        let batch = self.next_batch()?;
        Some(batch.and_then(|b| {
            let path = self.current.as_ref().map(|(p, _)| p.clone()).unwrap_or_default();
            from_batch::<R>(&b).map_err(|source| SessionError::Schema { path, source })
        }))
    }
}
