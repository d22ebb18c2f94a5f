//! `reconstruction_latency`: how long the live reconstructor took per round.

use arrow::datatypes::{DataType, FieldRef};
use serde::{Deserialize, Serialize};

use crate::{HostTimeNs, StreamRecord, field};

/// The live path's timing of one round (cells in → mesh out), on the injectable clock.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReconstructionLatency {
    /// The scan round.
    pub round_seq: u64,
    /// Host time of the round (its last reading's arrival).
    pub host_time_ns: HostTimeNs,
    /// From the round's arrival to the reconstructor taking it up (0 in a replay, whose
    /// rounds did not arrive now).
    pub queued_ns: u64,
    /// The regressor's share.
    pub predict_ns: u64,
    /// The deformation's share.
    pub deform_ns: u64,
    /// From the round's arrival (live) or from taking it up (replay) to the mesh being ready.
    pub latency_ns: u64,
}

impl StreamRecord for ReconstructionLatency {
    const STREAM: &'static str = "reconstruction_latency";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("round_seq", DataType::UInt64, false, ""),
            field("host_time_ns", DataType::UInt64, false, "ns"),
            field("queued_ns", DataType::UInt64, false, "ns"),
            field("predict_ns", DataType::UInt64, false, "ns"),
            field("deform_ns", DataType::UInt64, false, "ns"),
            field("latency_ns", DataType::UInt64, false, "ns"),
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
        assert_roundtrip(vec![ReconstructionLatency {
            round_seq: 4,
            host_time_ns: HostTimeNs(40),
            queued_ns: 10,
            predict_ns: 3_000_000,
            deform_ns: 2_000_000,
            latency_ns: 5_000_010,
        }]);
    }
}
