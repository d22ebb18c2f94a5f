//! `truth_*`: what the simulator knows and a real capture never does, recorded next to the
//! raw streams so that every later stage can be checked against it.

use arrow::datatypes::{DataType, FieldRef};
use serde::{Deserialize, Serialize};

use crate::{FrameIndex, HostTimeNs, StreamRecord, field, list_of, vec3_field};

/// One board round: the true cell capacitances and mesh at the round's middle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthRound {
    /// Board boot epoch (0 at start, +1 per reset).
    pub board_epoch: u32,
    /// The board's round counter.
    pub round: u32,
    /// Host time of the round's first reading.
    pub start_host_ns: HostTimeNs,
    /// Host time of the round's last frame.
    pub end_host_ns: HostTimeNs,
    /// Host time of the truth below: the round's middle.
    pub host_time_ns: HostTimeNs,
    /// Eq.-7 capacitance of each cell.
    pub model_pf: Vec<f64>,
    /// What the electrodes presented (resistance bias and body contact included).
    pub seen_pf: Vec<f64>,
    /// The deformation's driving values (names in the session's scenario).
    pub drive: Vec<f64>,
    /// Every mesh vertex, limb frame.
    pub vertices_mm: Vec<[f32; 3]>,
}

impl StreamRecord for TruthRound {
    const STREAM: &'static str = "truth_rounds";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("board_epoch", DataType::UInt32, false, ""),
            field("round", DataType::UInt32, false, ""),
            field("start_host_ns", DataType::UInt64, false, "ns"),
            field("end_host_ns", DataType::UInt64, false, "ns"),
            field("host_time_ns", DataType::UInt64, false, "ns"),
            list_of("model_pf", DataType::Float64, "pF"),
            list_of("seen_pf", DataType::Float64, "pF"),
            list_of("drive", DataType::Float64, ""),
            vec3_field("vertices_mm", "mm"),
        ]
    }

    fn host_time_ns(&self) -> u64 {
        self.host_time_ns.0
    }
}

/// One mocap frame's truth: the limb's pose and every marker's true local position.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthMocapFrame {
    /// The mocap frame number.
    pub frame: FrameIndex,
    /// Host time of the mid-exposure.
    pub host_time_ns: HostTimeNs,
    /// Limb frame → room frame, row-major 3×4 `[R | t]`, t in mm.
    pub limb_to_room: Vec<f64>,
    /// Each layout marker's true position in the limb frame.
    pub markers_mm: Vec<[f32; 3]>,
    /// Each layout marker's track id in this frame, −1 where it was not seen.
    pub marker_tracks: Vec<i32>,
    /// The deformation's driving values.
    pub drive: Vec<f64>,
}

impl StreamRecord for TruthMocapFrame {
    const STREAM: &'static str = "truth_mocap";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("frame", DataType::UInt64, false, ""),
            field("host_time_ns", DataType::UInt64, false, "ns"),
            list_of("limb_to_room", DataType::Float64, "mm"),
            vec3_field("markers_mm", "mm"),
            list_of("marker_tracks", DataType::Int32, ""),
            list_of("drive", DataType::Float64, ""),
        ]
    }

    fn host_time_ns(&self) -> u64 {
        self.host_time_ns.0
    }
}

/// A stretch of frames in which one mocap track id followed one marker (or a ghost).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthTrack {
    /// The track id.
    pub track_id: i32,
    /// The layout marker it followed, `None` for a ghost.
    pub marker: Option<u32>,
    /// That marker's mesh vertex.
    pub vertex: Option<u32>,
    /// First frame.
    pub first_frame: FrameIndex,
    /// Last frame (inclusive).
    pub last_frame: FrameIndex,
    /// Host time of the first frame's exposure.
    pub host_time_ns: HostTimeNs,
}

impl StreamRecord for TruthTrack {
    const STREAM: &'static str = "truth_tracks";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("track_id", DataType::Int32, false, ""),
            field("marker", DataType::UInt32, true, ""),
            field("vertex", DataType::UInt32, true, ""),
            field("first_frame", DataType::UInt64, false, ""),
            field("last_frame", DataType::UInt64, false, ""),
            field("host_time_ns", DataType::UInt64, false, "ns"),
        ]
    }

    fn host_time_ns(&self) -> u64 {
        self.host_time_ns.0
    }
}

/// A device clock against the host, sampled.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthClock {
    /// The host time.
    pub host_time_ns: HostTimeNs,
    /// `board` or `mocap`.
    pub source: String,
    /// The device clock at that host time, unwrapped, µs.
    pub device_time_us: f64,
    /// The device clock's offset (its reading at host time 0), µs.
    pub offset_us: f64,
    /// How much faster the device clock runs, ppm.
    pub drift_ppm: f64,
}

impl StreamRecord for TruthClock {
    const STREAM: &'static str = "truth_clocks";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("host_time_ns", DataType::UInt64, false, "ns"),
            field("source", DataType::Utf8, false, ""),
            field("device_time_us", DataType::Float64, false, "us"),
            field("offset_us", DataType::Float64, false, "us"),
            field("drift_ppm", DataType::Float64, false, "ppm"),
        ]
    }

    fn host_time_ns(&self) -> u64 {
        self.host_time_ns.0
    }
}

/// A fault the simulator injected.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthFault {
    /// When.
    pub host_time_ns: HostTimeNs,
    /// What (`board_reset`, `link_down`, `link_up`, `udp_lost`, `udp_duplicated`, `udp_reordered`).
    pub kind: String,
    /// Details (a frame number, a count).
    pub detail: String,
}

impl StreamRecord for TruthFault {
    const STREAM: &'static str = "truth_faults";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("host_time_ns", DataType::UInt64, false, "ns"),
            field("kind", DataType::Utf8, false, ""),
            field("detail", DataType::Utf8, false, ""),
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
        assert_roundtrip(vec![TruthRound {
            board_epoch: 0,
            round: 3,
            start_host_ns: HostTimeNs(1),
            end_host_ns: HostTimeNs(3),
            host_time_ns: HostTimeNs(2),
            model_pf: vec![10.0, 11.0],
            seen_pf: vec![9.5, 11.0],
            drive: vec![30.0],
            vertices_mm: vec![[1.0, 2.0, 3.0]],
        }]);
        assert_roundtrip(vec![TruthMocapFrame {
            frame: FrameIndex(4),
            host_time_ns: HostTimeNs(9),
            limb_to_room: vec![1.0, 0.0, 0.0, 5.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
            markers_mm: vec![[0.5, 0.5, 0.5]],
            marker_tracks: vec![-1],
            drive: vec![],
        }]);
        assert_roundtrip(vec![
            TruthTrack {
                track_id: 1,
                marker: Some(0),
                vertex: Some(12),
                first_frame: FrameIndex(0),
                last_frame: FrameIndex(10),
                host_time_ns: HostTimeNs(0),
            },
            TruthTrack {
                track_id: 2,
                marker: None,
                vertex: None,
                first_frame: FrameIndex(3),
                last_frame: FrameIndex(4),
                host_time_ns: HostTimeNs(12),
            },
        ]);
        assert_roundtrip(vec![TruthClock {
            host_time_ns: HostTimeNs(1),
            source: "board".into(),
            device_time_us: 3.6e9,
            offset_us: 3.6e9,
            drift_ppm: 20.0,
        }]);
        assert_roundtrip(vec![TruthFault {
            host_time_ns: HostTimeNs(1),
            kind: "board_reset".into(),
            detail: String::new(),
        }]);
    }
}
