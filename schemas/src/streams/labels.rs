//! `label_assignments`: the labeler's verdict on each mocap track.

use arrow::datatypes::{DataType, FieldRef};
use serde::{Deserialize, Serialize};

use crate::{FrameIndex, HostTimeNs, StreamRecord, field};

/// What the labeler decided for a track.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LabelStatus {
    /// Assigned to a marker vertex within the distance threshold.
    Assigned,
    /// One of the three frame markers, matched at the start.
    FrameMarker,
    /// No vertex within the threshold: dropped as an outlier (ghost, reflection).
    Outlier,
    /// Assigned by a user correction.
    Pinned,
    /// Rejected by a user correction.
    Rejected,
}

/// The assignment of one mocap track to a marker vertex of the sensor mesh.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LabelAssignment {
    /// The mocap track id.
    pub track_id: i32,
    /// The mesh vertex it was assigned to, if any.
    pub vertex: Option<u32>,
    /// The labeler's verdict.
    pub status: LabelStatus,
    /// Mean distance between the track and the proxy's vertex over the frames used.
    pub mean_distance_mm: f64,
    /// Number of frames in which the track is visible.
    pub frames: u32,
    /// The first frame in which the track is visible.
    pub first_frame: FrameIndex,
    /// Host time of that first frame.
    pub host_time_ns: HostTimeNs,
}

impl StreamRecord for LabelAssignment {
    const STREAM: &'static str = "label_assignments";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("track_id", DataType::Int32, false, ""),
            field("vertex", DataType::UInt32, true, ""),
            field("status", DataType::Utf8, false, ""),
            field("mean_distance_mm", DataType::Float64, false, "mm"),
            field("frames", DataType::UInt32, false, "count"),
            field("first_frame", DataType::UInt64, false, ""),
            field("host_time_ns", DataType::UInt64, false, "ns"),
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
            LabelAssignment {
                track_id: 17,
                vertex: Some(42),
                status: LabelStatus::Assigned,
                mean_distance_mm: 3.5,
                frames: 120,
                first_frame: FrameIndex(5),
                host_time_ns: HostTimeNs(77),
            },
            LabelAssignment {
                track_id: 18,
                vertex: None,
                status: LabelStatus::Outlier,
                mean_distance_mm: 48.0,
                frames: 3,
                first_frame: FrameIndex(9),
                host_time_ns: HostTimeNs(99),
            },
        ]);
    }
}
