//! `raw_serial` and `raw_natnet`: bytes exactly as they reached the host, so that a replay
//! can decode them again with the same codecs.

use arrow::array::ArrayRef;
use arrow::datatypes::{DataType, FieldRef, UInt64Type};
use serde::{Deserialize, Serialize};

use crate::columns::{binaries, primitive, strings};
use crate::{HostTimeNs, SchemaError, StreamRecord, field};

/// A chunk of bytes read from the board's serial port.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RawSerialChunk {
    /// When the chunk was read.
    pub host_time_ns: HostTimeNs,
    /// Chunk number since the recording began.
    pub seq: u64,
    /// The bytes (serialized as one byte string, not a sequence of numbers: serde_arrow
    /// then appends them to the Binary column in one copy instead of one call a byte).
    #[serde(with = "serde_bytes")]
    pub bytes: Vec<u8>,
}

impl StreamRecord for RawSerialChunk {
    const STREAM: &'static str = "raw_serial";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("host_time_ns", DataType::UInt64, false, "ns"),
            field("seq", DataType::UInt64, false, ""),
            field("bytes", DataType::Binary, false, ""),
        ]
    }

    fn host_time_ns(&self) -> u64 {
        self.host_time_ns.0
    }

    fn columns(rows: &[Self], _: &[FieldRef]) -> Option<Result<Vec<ArrayRef>, SchemaError>> {
        Some(Ok(vec![
            primitive::<UInt64Type, _>(rows, |r| r.host_time_ns.0),
            primitive::<UInt64Type, _>(rows, |r| r.seq),
            binaries(rows, |r| &r.bytes),
        ]))
    }
}

/// One UDP datagram received from the mocap server.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RawDatagram {
    /// When it was received.
    pub host_time_ns: HostTimeNs,
    /// Datagram number since the recording began.
    pub seq: u64,
    /// The sender, `ip:port`.
    pub source: String,
    /// The datagram (one byte string, as [`RawSerialChunk::bytes`]).
    #[serde(with = "serde_bytes")]
    pub bytes: Vec<u8>,
}

impl StreamRecord for RawDatagram {
    const STREAM: &'static str = "raw_natnet";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("host_time_ns", DataType::UInt64, false, "ns"),
            field("seq", DataType::UInt64, false, ""),
            field("source", DataType::Utf8, false, ""),
            field("bytes", DataType::Binary, false, ""),
        ]
    }

    fn host_time_ns(&self) -> u64 {
        self.host_time_ns.0
    }

    fn columns(rows: &[Self], _: &[FieldRef]) -> Option<Result<Vec<ArrayRef>, SchemaError>> {
        Some(Ok(vec![
            primitive::<UInt64Type, _>(rows, |r| r.host_time_ns.0),
            primitive::<UInt64Type, _>(rows, |r| r.seq),
            strings(rows, |r| &r.source),
            binaries(rows, |r| &r.bytes),
        ]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::streams::roundtrip::assert_roundtrip;

    #[test]
    fn roundtrip() {
        assert!(RawSerialChunk::columns(&[], &RawSerialChunk::fields()).is_some(), "built directly");
        assert!(RawDatagram::columns(&[], &RawDatagram::fields()).is_some(), "built directly");
        assert_roundtrip(vec![
            RawSerialChunk { host_time_ns: HostTimeNs(5), seq: 0, bytes: vec![0, 1, 255] },
            RawSerialChunk { host_time_ns: HostTimeNs(6), seq: 1, bytes: vec![] },
        ]);
        assert_roundtrip(vec![
            RawDatagram {
                host_time_ns: HostTimeNs(7),
                seq: 0,
                source: "127.0.0.1:1511".into(),
                bytes: vec![7, 0, 4, 0],
            },
            RawDatagram { host_time_ns: HostTimeNs(8), seq: 1, source: String::new(), bytes: vec![] },
        ]);
    }
}
