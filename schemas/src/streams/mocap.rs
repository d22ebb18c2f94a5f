//! `mocap_frames`: one row per frame of the optical motion-capture system.

use arrow::array::ArrayRef;
use arrow::datatypes::{DataType, FieldRef, Float32Type, Float64Type, Int32Type, UInt64Type};
use serde::{Deserialize, Serialize};

use crate::columns::{booleans, list_of_structs, primitive};
use crate::{FrameIndex, HostTimeNs, SchemaError, StreamRecord, field, struct_of};

/// One marker as the mocap system reported it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MocapMarker {
    /// The system's track id; a marker that reappears after occlusion gets a new one.
    pub track_id: i32,
    /// Position in the mocap room frame.
    pub x_mm: f32,
    /// Position in the mocap room frame.
    pub y_mm: f32,
    /// Position in the mocap room frame.
    pub z_mm: f32,
    /// The system's reconstruction residual.
    pub residual_mm: f32,
    /// Whether the system reported it as labeled (false: unlabeled, ghost candidates).
    pub labeled: bool,
}

/// One mocap frame: all markers seen at one exposure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MocapFrame {
    /// The system's frame number.
    pub frame: FrameIndex,
    /// Mid-exposure time on the mocap system's clock, in seconds.
    pub mocap_time_s: f64,
    /// When the server transmitted the frame, on the mocap system's clock, in seconds (the
    /// clock fit uses it: the delay from transmit to arrival is only the network's).
    pub transmit_time_s: f64,
    /// When the host received the frame, on the host's monotonic clock.
    pub host_time_ns: HostTimeNs,
    /// The markers of this frame.
    pub markers: Vec<MocapMarker>,
}

/// The Arrow fields of [`MocapMarker`].
pub(crate) fn marker_fields() -> Vec<FieldRef> {
    vec![
        field("track_id", DataType::Int32, false, ""),
        field("x_mm", DataType::Float32, false, "mm"),
        field("y_mm", DataType::Float32, false, "mm"),
        field("z_mm", DataType::Float32, false, "mm"),
        field("residual_mm", DataType::Float32, false, "mm"),
        field("labeled", DataType::Boolean, false, ""),
    ]
}

impl StreamRecord for MocapFrame {
    const STREAM: &'static str = "mocap_frames";
    const VERSION: u32 = 2;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("frame", DataType::UInt64, false, ""),
            field("mocap_time_s", DataType::Float64, false, "s"),
            field("transmit_time_s", DataType::Float64, false, "s"),
            field("host_time_ns", DataType::UInt64, false, "ns"),
            struct_of("markers", marker_fields()),
        ]
    }

    fn host_time_ns(&self) -> u64 {
        self.host_time_ns.0
    }

    fn columns(rows: &[Self], fields: &[FieldRef]) -> Option<Result<Vec<ArrayRef>, SchemaError>> {
        let markers: Vec<&MocapMarker> = rows.iter().flat_map(|r| &r.markers).collect();
        let children = vec![
            primitive::<Int32Type, _>(&markers, |m| m.track_id),
            primitive::<Float32Type, _>(&markers, |m| m.x_mm),
            primitive::<Float32Type, _>(&markers, |m| m.y_mm),
            primitive::<Float32Type, _>(&markers, |m| m.z_mm),
            primitive::<Float32Type, _>(&markers, |m| m.residual_mm),
            booleans(&markers, |m| m.labeled),
        ];
        let Some(markers_field) = fields.iter().find(|f| f.name() == "markers") else {
            return Some(Err(SchemaError::Mismatch { stream: Self::STREAM, detail: "no `markers` field".into() }));
        };
        let markers = list_of_structs(Self::STREAM, markers_field, rows.iter().map(|r| r.markers.len()), children);
        Some(markers.map(|markers| {
            vec![
                primitive::<UInt64Type, _>(rows, |r| r.frame.0),
                primitive::<Float64Type, _>(rows, |r| r.mocap_time_s),
                primitive::<Float64Type, _>(rows, |r| r.transmit_time_s),
                primitive::<UInt64Type, _>(rows, |r| r.host_time_ns.0),
                markers,
            ]
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::streams::roundtrip::assert_roundtrip;

    fn marker(track_id: i32, x: f32) -> MocapMarker {
        MocapMarker { track_id, x_mm: x, y_mm: -x, z_mm: 2.0 * x, residual_mm: 0.2, labeled: true }
    }

    #[test]
    fn roundtrip() {
        assert!(MocapFrame::columns(&[], &MocapFrame::fields()).is_some(), "built directly");
        assert_roundtrip(vec![
            MocapFrame {
                frame: FrameIndex(10),
                mocap_time_s: 0.041_666,
                transmit_time_s: 0.044_666,
                host_time_ns: HostTimeNs(41_666_000),
                markers: vec![marker(1, 10.5), marker(2, -3.25)],
            },
            MocapFrame {
                frame: FrameIndex(11),
                mocap_time_s: 0.045_833,
                transmit_time_s: 0.048_833,
                host_time_ns: HostTimeNs(45_833_000),
                markers: vec![],
            },
        ]);
    }
}
