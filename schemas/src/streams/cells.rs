//! `cell_frames`: one row per completed scan round, the solved cell capacitances.

use arrow::datatypes::{DataType, FieldRef};
use serde::{Deserialize, Serialize};

use crate::{DeviceTimeUs, HostTimeNs, StreamRecord, field, list_of};

/// The cell capacitances of one round, solved by least squares from its readings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CellFrame {
    /// The board's epoch (increases at every board reset).
    pub board_epoch: u32,
    /// The scan round.
    pub round_seq: u64,
    /// The round's reference instant on the board's clock (see the synchronizer's docs).
    pub device_time_us: DeviceTimeUs,
    /// The host time of the round's last reading.
    pub host_time_ns: HostTimeNs,
    /// Whether every combination of the schedule was present.
    pub complete: bool,
    /// How many combinations of the schedule were missing.
    pub missing_rows: u16,
    /// Cell capacitances in the layout's cell order.
    pub cells_pf: Vec<f64>,
    /// Per-cell area ratio `A/A0 = sqrt(C/C0)`.
    pub area_ratio: Vec<f64>,
}

impl StreamRecord for CellFrame {
    const STREAM: &'static str = "cell_frames";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("board_epoch", DataType::UInt32, false, ""),
            field("round_seq", DataType::UInt64, false, ""),
            field("device_time_us", DataType::UInt64, false, "us"),
            field("host_time_ns", DataType::UInt64, false, "ns"),
            field("complete", DataType::Boolean, false, ""),
            field("missing_rows", DataType::UInt16, false, "count"),
            list_of("cells_pf", DataType::Float64, "pF"),
            list_of("area_ratio", DataType::Float64, "1"),
        ]
    }

    fn host_time_ns(&self) -> u64 {
        self.host_time_ns.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::streams::roundtrip::assert_roundtrip;

    #[test]
    fn roundtrip() {
        assert_roundtrip(vec![
            CellFrame {
                board_epoch: 0,
                round_seq: 1,
                device_time_us: DeviceTimeUs(125_000),
                host_time_ns: HostTimeNs(1),
                complete: true,
                missing_rows: 0,
                cells_pf: vec![10.0, 11.5, 12.25],
                area_ratio: vec![1.0, 1.07, 1.1],
            },
            CellFrame {
                board_epoch: 0,
                round_seq: 2,
                device_time_us: DeviceTimeUs(250_000),
                host_time_ns: HostTimeNs(2),
                complete: false,
                missing_rows: 2,
                cells_pf: vec![],
                area_ratio: vec![],
            },
        ]);
    }
}
