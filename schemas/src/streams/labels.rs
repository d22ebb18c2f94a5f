//! `label_assignments`: the labeler's verdict on each piece of mocap track;
//! `labeled_frames`: per synchronized round, every marker in the sensor's local frame.

use arrow::datatypes::{DataType, FieldRef};
use serde::{Deserialize, Serialize};

use crate::{FrameIndex, HostTimeNs, StreamRecord, field, list_of, vec3_field};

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
    /// Never in a frame with enough labeled markers to be judged.
    Unresolved,
    /// Two marker vertices about as near: not decided, dropped.
    Ambiguous,
}

/// The assignment of one piece of mocap track to a marker vertex of the sensor mesh. A
/// track is cut into pieces where it vanishes, jumps (a swap) or a correction splits it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LabelAssignment {
    /// The piece's index (pieces are numbered in order of first appearance).
    pub piece: u32,
    /// The mocap track id.
    pub track_id: i32,
    /// Why the piece starts where it does: `start`, `gap`, `jump` or `correction`.
    pub cut: String,
    /// The layout marker it was assigned to, if any.
    pub marker: Option<u32>,
    /// That marker's mesh vertex.
    pub vertex: Option<u32>,
    /// The labeler's verdict.
    pub status: LabelStatus,
    /// Mean distance between the piece and the proxy's vertex over the frames used, mm
    /// (infinite if no frame could be used).
    pub mean_distance_mm: f64,
    /// Frames the mean was taken over.
    pub frames_used: u32,
    /// Frames in which the piece is visible.
    pub frames: u32,
    /// The first frame in which the piece is visible (mocap frame number).
    pub first_frame: FrameIndex,
    /// The last one.
    pub last_frame: FrameIndex,
    /// Host time of the first frame.
    pub host_time_ns: HostTimeNs,
}

impl StreamRecord for LabelAssignment {
    const STREAM: &'static str = "label_assignments";
    const VERSION: u32 = 2;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("piece", DataType::UInt32, false, ""),
            field("track_id", DataType::Int32, false, ""),
            field("cut", DataType::Utf8, false, ""),
            field("marker", DataType::UInt32, true, ""),
            field("vertex", DataType::UInt32, true, ""),
            field("status", DataType::Utf8, false, ""),
            field("mean_distance_mm", DataType::Float64, false, "mm"),
            field("frames_used", DataType::UInt32, false, "count"),
            field("frames", DataType::UInt32, false, "count"),
            field("first_frame", DataType::UInt64, false, ""),
            field("last_frame", DataType::UInt64, false, ""),
            field("host_time_ns", DataType::UInt64, false, "ns"),
        ]
    }

    fn host_time_ns(&self) -> u64 {
        self.host_time_ns.0
    }
}

/// One synchronized round's markers, labeled, in the sensor's local frame: the training
/// target of the regressor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LabeledFrame {
    /// The round (`synced_frames.round_seq`), or the mocap frame number for a mocap-only
    /// session.
    pub frame: FrameIndex,
    /// The round's instant.
    pub host_time_ns: HostTimeNs,
    /// Every marker present (seen or filled) and the local frame known.
    pub kept: bool,
    /// Markers filled from the proxy.
    pub filled_markers: u32,
    /// Local (rest) frame → room, row-major 3×4 `[R | t]` in mm; empty without all three
    /// frame markers.
    pub local_to_room: Vec<f64>,
    /// Each layout marker's position in the local frame, mm; NaN where neither seen nor
    /// filled.
    pub local_mm: Vec<[f32; 3]>,
    /// Which markers were filled.
    pub filled: Vec<bool>,
}

impl StreamRecord for LabeledFrame {
    const STREAM: &'static str = "labeled_frames";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("frame", DataType::UInt64, false, ""),
            field("host_time_ns", DataType::UInt64, false, "ns"),
            field("kept", DataType::Boolean, false, ""),
            field("filled_markers", DataType::UInt32, false, "count"),
            list_of("local_to_room", DataType::Float64, "mm"),
            vec3_field("local_mm", "mm"),
            list_of("filled", DataType::Boolean, ""),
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
                piece: 0,
                track_id: 17,
                cut: "start".into(),
                marker: Some(3),
                vertex: Some(42),
                status: LabelStatus::Assigned,
                mean_distance_mm: 3.5,
                frames_used: 8,
                frames: 120,
                first_frame: FrameIndex(5),
                last_frame: FrameIndex(124),
                host_time_ns: HostTimeNs(77),
            },
            LabelAssignment {
                piece: 1,
                track_id: 18,
                cut: "jump".into(),
                marker: None,
                vertex: None,
                status: LabelStatus::Outlier,
                mean_distance_mm: 48.0,
                frames_used: 3,
                frames: 3,
                first_frame: FrameIndex(9),
                last_frame: FrameIndex(11),
                host_time_ns: HostTimeNs(99),
            },
        ]);
        assert_roundtrip(vec![LabeledFrame {
            frame: FrameIndex(4),
            host_time_ns: HostTimeNs(500),
            kept: true,
            filled_markers: 1,
            local_to_room: vec![1.0, 0.0, 0.0, 5.0, 0.0, 1.0, 0.0, 6.0, 0.0, 0.0, 1.0, 7.0],
            local_mm: vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]],
            filled: vec![false, true],
        }]);
    }
}
