//! `baseline_corrections`: each change of the live reconstructor's per-cell baseline
//! correction (a re-zero, or drift followed through a rest moment).

use arrow::datatypes::{DataType, FieldRef};
use serde::{Deserialize, Serialize};

use crate::{HostTimeNs, StreamRecord, field, list_of};

/// The gains the reconstructor multiplies each cell's reading by from this round on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BaselineCorrection {
    /// The round after which the gains apply.
    pub round_seq: u64,
    /// Host time of that round.
    pub host_time_ns: HostTimeNs,
    /// What made the change: `rezero` (on request), `reference` (the session's first rest
    /// moment, taken as the baseline to keep) or `rest` (drift followed).
    pub trigger: String,
    /// Host time of the first round of the window the rest reading came from.
    pub window_start_ns: u64,
    /// Host time of its last round.
    pub window_end_ns: u64,
    /// Rounds in the window.
    pub rounds: u32,
    /// The gain of every cell, in the layout's cell order (1: no correction).
    pub gains: Vec<f64>,
    /// The smallest and largest gains.
    pub gain_min: f64,
    /// The largest gain.
    pub gain_max: f64,
}

impl StreamRecord for BaselineCorrection {
    const STREAM: &'static str = "baseline_corrections";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("round_seq", DataType::UInt64, false, ""),
            field("host_time_ns", DataType::UInt64, false, "ns"),
            field("trigger", DataType::Utf8, false, ""),
            field("window_start_ns", DataType::UInt64, false, "ns"),
            field("window_end_ns", DataType::UInt64, false, "ns"),
            field("rounds", DataType::UInt32, false, "count"),
            list_of("gains", DataType::Float64, "1"),
            field("gain_min", DataType::Float64, false, "1"),
            field("gain_max", DataType::Float64, false, "1"),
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
        assert_roundtrip(vec![BaselineCorrection {
            round_seq: 40,
            host_time_ns: HostTimeNs(4_000),
            trigger: "rezero".into(),
            window_start_ns: 2_000,
            window_end_ns: 3_900,
            rounds: 21,
            gains: vec![0.98, 1.01, 1.0],
            gain_min: 0.98,
            gain_max: 1.01,
        }]);
    }
}
