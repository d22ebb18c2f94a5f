//! `board_readings`: one row per measured combination of the time-multiplexed scan.

use arrow::array::ArrayRef;
use arrow::datatypes::{DataType, FieldRef, Float64Type, UInt16Type, UInt32Type, UInt64Type};
use serde::{Deserialize, Serialize};

use crate::columns::primitive;
use crate::{DeviceTimeUs, HostTimeNs, SchemaError, StreamRecord, field};

/// One combination's reading as the board reported it, with its solved capacitance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoardReading {
    /// The board's epoch: starts at 0 and increases at every board reset.
    pub board_epoch: u32,
    /// The scan round this reading belongs to (the board's round counter).
    pub round_seq: u64,
    /// The combination's index in the layout's switching schedule.
    pub combination: u16,
    /// When the board finished the measurement, on the board's µs clock.
    pub device_time_us: DeviceTimeUs,
    /// When the host received the frame, on the host's monotonic clock.
    pub host_time_ns: HostTimeNs,
    /// The raw timer count of NE555 periods in the gate.
    pub raw_count: u32,
    /// The NE555 frequency derived from the count.
    pub frequency_hz: f64,
    /// The capacitance from the frequency, parasitic capacitance subtracted.
    pub capacitance_pf: f64,
}

impl StreamRecord for BoardReading {
    const STREAM: &'static str = "board_readings";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("board_epoch", DataType::UInt32, false, ""),
            field("round_seq", DataType::UInt64, false, ""),
            field("combination", DataType::UInt16, false, ""),
            field("device_time_us", DataType::UInt64, false, "us"),
            field("host_time_ns", DataType::UInt64, false, "ns"),
            field("raw_count", DataType::UInt32, false, "count"),
            field("frequency_hz", DataType::Float64, false, "Hz"),
            field("capacitance_pf", DataType::Float64, false, "pF"),
        ]
    }

    fn host_time_ns(&self) -> u64 {
        self.host_time_ns.0
    }

    fn columns(rows: &[Self], _: &[FieldRef]) -> Option<Result<Vec<ArrayRef>, SchemaError>> {
        Some(Ok(vec![
            primitive::<UInt32Type, _>(rows, |r| r.board_epoch),
            primitive::<UInt64Type, _>(rows, |r| r.round_seq),
            primitive::<UInt16Type, _>(rows, |r| r.combination),
            primitive::<UInt64Type, _>(rows, |r| r.device_time_us.0),
            primitive::<UInt64Type, _>(rows, |r| r.host_time_ns.0),
            primitive::<UInt32Type, _>(rows, |r| r.raw_count),
            primitive::<Float64Type, _>(rows, |r| r.frequency_hz),
            primitive::<Float64Type, _>(rows, |r| r.capacitance_pf),
        ]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::streams::roundtrip::assert_roundtrip;

    #[test]
    fn roundtrip() {
        assert!(BoardReading::columns(&[], &BoardReading::fields()).is_some(), "built directly");
        assert_roundtrip(vec![
            BoardReading {
                board_epoch: 0,
                round_seq: 7,
                combination: 3,
                device_time_us: DeviceTimeUs(123_456),
                host_time_ns: HostTimeNs(9_000_000_001),
                raw_count: 812,
                frequency_hz: 8120.5,
                capacitance_pf: 152.25,
            },
            BoardReading {
                board_epoch: 1,
                round_seq: 0,
                combination: 0,
                device_time_us: DeviceTimeUs(0),
                host_time_ns: HostTimeNs(9_000_100_000),
                raw_count: 0,
                frequency_hz: 0.0,
                capacitance_pf: -0.5,
            },
        ]);
    }
}
