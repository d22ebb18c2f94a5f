//! Typed records and Arrow schemas for every stream a stretchcap session carries.
//!
//! Each stream is a Rust record type implementing [`StreamRecord`]: it names the stream,
//! versions its schema, and declares its Arrow fields with units. [`to_batch`] and
//! [`from_batch`] convert between rows and Arrow [`RecordBatch`]es; [`check_schema`]
//! refuses files written by a newer schema version than this build knows.
//!
//! Time is kept in separate typed columns ([`DeviceTimeUs`], [`HostTimeNs`],
//! [`FrameIndex`]) and read from an injectable [`Clock`].
//!
//! [`RecordBatch`]: arrow::record_batch::RecordBatch

mod clock;
mod columns;
mod fields;
mod instances;
mod record;
pub mod streams;
mod time;

pub use clock::{Clock, ManualClock, SharedClock, SystemClock};
pub use fields::{UNIT_KEY, field, list_of, struct_of, vec3_field};
pub use instances::{board_of, board_stream, is_stream_of};
/// serde_arrow's columns, the known answer for the streams that build their own (tests).
#[cfg(test)]
pub(crate) use record::serde_columns;
pub use record::{
    SCHEMA_NAME_KEY, SCHEMA_VERSION_KEY, SchemaError, StreamRecord, TIME_COLUMN_KEY, check_schema, from_batch,
    schema_of, schema_version_of, to_batch,
};
pub use time::{DeviceTimeUs, FrameIndex, HostTimeNs, WallTimeNs};
