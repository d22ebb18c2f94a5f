//! `synced_frames`: sensor rounds aligned with mocap markers on the host timeline.

use arrow::datatypes::{DataType, FieldRef};
use serde::{Deserialize, Serialize};

use crate::{HostTimeNs, StreamRecord, field, list_of, struct_of};

/// How trustworthy a synchronized frame is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SyncQuality {
    /// Every marker track seen on both sides of the round's instant.
    Good,
    /// Some tracks could not be interpolated at the round's instant.
    Partial,
    /// The clock mapping is not yet converged (too few samples).
    Unconverged,
    /// The round itself was incomplete.
    IncompleteRound,
}

/// A marker position interpolated at a round's instant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SyncedMarker {
    /// The mocap track id.
    pub track_id: i32,
    /// Interpolated position in the room frame.
    pub x_mm: f32,
    /// Interpolated position in the room frame.
    pub y_mm: f32,
    /// Interpolated position in the room frame.
    pub z_mm: f32,
}

/// One sensor round with the marker positions at its instant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SyncedFrame {
    /// The scan round.
    pub round_seq: u64,
    /// The round's instant mapped to the host's monotonic clock.
    pub host_time_ns: HostTimeNs,
    /// The quality flag.
    pub quality: SyncQuality,
    /// Cell capacitances of the round.
    pub cells_pf: Vec<f64>,
    /// Marker positions interpolated at the round's instant.
    pub markers: Vec<SyncedMarker>,
}

impl StreamRecord for SyncedFrame {
    const STREAM: &'static str = "synced_frames";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("round_seq", DataType::UInt64, false, ""),
            field("host_time_ns", DataType::UInt64, false, "ns"),
            field("quality", DataType::Utf8, false, ""),
            list_of("cells_pf", DataType::Float64, "pF"),
            struct_of(
                "markers",
                vec![
                    field("track_id", DataType::Int32, false, ""),
                    field("x_mm", DataType::Float32, false, "mm"),
                    field("y_mm", DataType::Float32, false, "mm"),
                    field("z_mm", DataType::Float32, false, "mm"),
                ],
            ),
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
            SyncedFrame {
                round_seq: 4,
                host_time_ns: HostTimeNs(500),
                quality: SyncQuality::Good,
                cells_pf: vec![1.0, 2.0],
                markers: vec![SyncedMarker { track_id: 3, x_mm: 1.0, y_mm: 2.0, z_mm: 3.0 }],
            },
            SyncedFrame {
                round_seq: 5,
                host_time_ns: HostTimeNs(625),
                quality: SyncQuality::IncompleteRound,
                cells_pf: vec![],
                markers: vec![],
            },
        ]);
    }
}
