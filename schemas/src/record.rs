//! The [`StreamRecord`] trait and the conversions between rows and Arrow record batches.

use std::collections::HashMap;
use std::sync::Arc;

use arrow::array::ArrayRef;
use arrow::datatypes::{FieldRef, Schema, SchemaRef};
use arrow::record_batch::RecordBatch;
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Schema metadata key naming the stream (e.g. `mocap_frames`).
pub const SCHEMA_NAME_KEY: &str = "stretchcap.schema";
/// Schema metadata key holding the schema version, a decimal integer.
pub const SCHEMA_VERSION_KEY: &str = "stretchcap.schema_version";
/// Schema metadata key naming the host-time column used for time spans.
pub const TIME_COLUMN_KEY: &str = "stretchcap.time_column";

/// A row type of one stream.
pub trait StreamRecord: Serialize + DeserializeOwned + Clone + Send + Sync + 'static {
    /// The stream's name, also its folder in a session.
    const STREAM: &'static str;
    /// The schema version this build writes and the newest it reads.
    const VERSION: u32;
    /// The name of the host-time column (ns) that orders the stream.
    const TIME_COLUMN: &'static str = "host_time_ns";
    /// The Arrow fields, in order, with units in their metadata.
    fn fields() -> Vec<FieldRef>;
    /// The row's host time in ns (the value of [`Self::TIME_COLUMN`]).
    fn host_time_ns(&self) -> u64;
    /// `rows` as Arrow columns in the order of `fields` ([`Self::fields`]), built directly;
    /// `None` (the default) leaves it to serde_arrow. The streams written at the highest
    /// rates build their own (`crate::columns`), tested to equal serde_arrow's.
    fn columns(rows: &[Self], fields: &[FieldRef]) -> Option<Result<Vec<ArrayRef>, SchemaError>> {
        let _ = (rows, fields);
        None
    }
}

/// Errors converting or checking stream data.
#[derive(Debug, thiserror::Error)]
pub enum SchemaError {
    /// Rows could not be converted to or from Arrow.
    #[error("stream `{stream}`: cannot convert rows: {source}")]
    Convert {
        /// The stream.
        stream: &'static str,
        /// What serde_arrow said.
        #[source]
        source: serde_arrow::Error,
    },
    /// The batch does not have the stream's columns.
    #[error("stream `{stream}`: columns do not match the schema: {detail}")]
    Mismatch {
        /// The stream.
        stream: &'static str,
        /// What differs.
        detail: String,
    },
    /// A file carries a schema newer than this build can read.
    #[error(
        "stream `{stream}` in {file}: schema version {found} is newer than this build reads \
         (up to {supported}); upgrade stretchcap to read it"
    )]
    NewerVersion {
        /// The stream.
        stream: String,
        /// The file.
        file: String,
        /// The version in the file.
        found: u32,
        /// The newest version this build reads.
        supported: u32,
    },
    /// A file's schema metadata is missing or names another stream.
    #[error("{file}: {detail}")]
    BadMetadata {
        /// The file.
        file: String,
        /// What is wrong.
        detail: String,
    },
}

/// The stream's Arrow schema with name, version and time-column metadata.
pub fn schema_of<R: StreamRecord>() -> SchemaRef {
    let metadata = HashMap::from([
        (SCHEMA_NAME_KEY.to_string(), R::STREAM.to_string()),
        (SCHEMA_VERSION_KEY.to_string(), R::VERSION.to_string()),
        (TIME_COLUMN_KEY.to_string(), R::TIME_COLUMN.to_string()),
    ]);
    Arc::new(Schema::new_with_metadata(R::fields(), metadata))
}

/// Rows → one record batch carrying the stream's full schema.
pub fn to_batch<R: StreamRecord>(rows: &[R]) -> Result<RecordBatch, SchemaError> {
    let schema = schema_of::<R>();
    let columns = match R::columns(rows, schema.fields()) {
        Some(columns) => columns?,
        None => serde_columns(rows, schema.fields())?,
    };
    RecordBatch::try_new(schema, columns)
        .map_err(|e| SchemaError::Mismatch { stream: R::STREAM, detail: e.to_string() })
}

/// `rows` as Arrow columns through serde_arrow: every stream's default, and the known
/// answer for the streams that build their own.
pub(crate) fn serde_columns<R: StreamRecord>(rows: &[R], fields: &[FieldRef]) -> Result<Vec<ArrayRef>, SchemaError> {
    let batch = serde_arrow::to_record_batch(fields, &rows)
        .map_err(|source| SchemaError::Convert { stream: R::STREAM, source })?;
    Ok(batch.columns().to_vec())
}

/// A record batch → rows. The batch's columns must match the stream's fields by name and type.
pub fn from_batch<R: StreamRecord>(batch: &RecordBatch) -> Result<Vec<R>, SchemaError> {
    let expected = R::fields();
    let schema = batch.schema();
    if schema.fields().len() != expected.len() {
        return Err(SchemaError::Mismatch {
            stream: R::STREAM,
            detail: format!("{} columns, expected {}", schema.fields().len(), expected.len()),
        });
    }
    for (got, want) in schema.fields().iter().zip(&expected) {
        if got.name() != want.name() || got.data_type() != want.data_type() {
            return Err(SchemaError::Mismatch {
                stream: R::STREAM,
                detail: format!(
                    "column `{}: {}` where `{}: {}` was expected",
                    got.name(),
                    got.data_type(),
                    want.name(),
                    want.data_type()
                ),
            });
        }
    }
    serde_arrow::from_record_batch(batch).map_err(|source| SchemaError::Convert { stream: R::STREAM, source })
}

/// The schema version recorded in `schema`'s metadata, if any.
pub fn schema_version_of(schema: &Schema) -> Option<u32> {
    schema.metadata().get(SCHEMA_VERSION_KEY).and_then(|v| v.parse().ok())
}

/// Checks that `schema` (read from `file`) is stream `R` at a version this build reads.
pub fn check_schema<R: StreamRecord>(schema: &Schema, file: &str) -> Result<u32, SchemaError> {
    let name = schema.metadata().get(SCHEMA_NAME_KEY).ok_or_else(|| SchemaError::BadMetadata {
        file: file.to_string(),
        detail: format!("no `{SCHEMA_NAME_KEY}` in the schema metadata; not a stretchcap file?"),
    })?;
    if name != R::STREAM {
        return Err(SchemaError::BadMetadata {
            file: file.to_string(),
            detail: format!("holds stream `{name}`, expected `{}`", R::STREAM),
        });
    }
    let found = schema_version_of(schema).ok_or_else(|| SchemaError::BadMetadata {
        file: file.to_string(),
        detail: format!("missing or unreadable `{SCHEMA_VERSION_KEY}`"),
    })?;
    if found > R::VERSION {
        return Err(SchemaError::NewerVersion {
            stream: R::STREAM.to_string(),
            file: file.to_string(),
            found,
            supported: R::VERSION,
        });
    }
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::streams::{BoardReading, MocapFrame};
    use arrow::datatypes::Schema;

    fn with_version(version: &str) -> Schema {
        let mut schema = (*schema_of::<BoardReading>()).clone();
        schema.metadata.insert(SCHEMA_VERSION_KEY.to_string(), version.to_string());
        schema
    }

    #[test]
    fn accepts_its_own_and_older_versions() {
        assert_eq!(check_schema::<BoardReading>(&schema_of::<BoardReading>(), "f").ok(), Some(1));
        assert_eq!(check_schema::<BoardReading>(&with_version("0"), "f").ok(), Some(0));
    }

    #[test]
    fn newer_version_names_stream_file_and_versions() {
        let err = match check_schema::<BoardReading>(&with_version("7"), "s/seg-000001.parquet") {
            Err(e) => e.to_string(),
            Ok(v) => panic!("accepted version {v}"),
        };
        assert!(err.contains("board_readings"), "{err}");
        assert!(err.contains("s/seg-000001.parquet"), "{err}");
        assert!(err.contains("version 7"), "{err}");
        assert!(err.contains("up to 1"), "{err}");
    }

    #[test]
    fn other_stream_is_refused() {
        let err = check_schema::<MocapFrame>(&schema_of::<BoardReading>(), "x.parquet");
        assert!(matches!(err, Err(SchemaError::BadMetadata { .. })));
    }

    #[test]
    fn from_batch_rejects_wrong_columns() {
        let batch = match to_batch(&[BoardReading {
            board_epoch: 0,
            round_seq: 0,
            combination: 0,
            device_time_us: crate::DeviceTimeUs(0),
            host_time_ns: crate::HostTimeNs(0),
            raw_count: 0,
            frequency_hz: 0.0,
            capacitance_pf: 0.0,
        }]) {
            Ok(b) => b,
            Err(e) => panic!("{e}"),
        };
        assert!(matches!(from_batch::<MocapFrame>(&batch), Err(SchemaError::Mismatch { .. })));
    }
}
