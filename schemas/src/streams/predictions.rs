//! `model_predictions`: marker positions predicted from cell capacitances.

use arrow::datatypes::{DataType, FieldRef};
use serde::{Deserialize, Serialize};

use crate::{HostTimeNs, StreamRecord, field, vec3_field};

/// The regressor's output for one round: local marker positions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelPrediction {
    /// The scan round the prediction was made from.
    pub round_seq: u64,
    /// Host time of the round.
    pub host_time_ns: HostTimeNs,
    /// Marker positions in the sensor's local frame, in the layout's marker order.
    pub markers_mm: Vec<[f32; 3]>,
}

impl StreamRecord for ModelPrediction {
    const STREAM: &'static str = "model_predictions";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("round_seq", DataType::UInt64, false, ""),
            field("host_time_ns", DataType::UInt64, false, "ns"),
            vec3_field("markers_mm", "mm"),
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
            ModelPrediction {
                round_seq: 1,
                host_time_ns: HostTimeNs(10),
                markers_mm: vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.5]],
            },
            ModelPrediction { round_seq: 2, host_time_ns: HostTimeNs(20), markers_mm: vec![] },
        ]);
    }
}
