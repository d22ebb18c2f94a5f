//! `clock_estimates`: each source's clock mapped onto the host clock, as the synchronizer
//! re-estimates it.

use arrow::datatypes::{DataType, FieldRef};
use serde::{Deserialize, Serialize};

use crate::{HostTimeNs, StreamRecord, field};

/// One estimate of a device clock against the host.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClockEstimate {
    /// When the estimate was made.
    pub host_time_ns: HostTimeNs,
    /// `board` or `mocap`.
    pub source: String,
    /// The source's epoch (a board reset restarts its clock).
    pub epoch: u32,
    /// The device clock's reading at `host_time_ns`, µs.
    pub device_time_us: f64,
    /// Host minus device time at that instant, ns.
    pub offset_ns: f64,
    /// Host ns per device µs less 1000, in ppm (negative: the device clock runs fast).
    pub drift_ppm: f64,
    /// Windows of samples the fit used.
    pub windows: u32,
}

impl StreamRecord for ClockEstimate {
    const STREAM: &'static str = "clock_estimates";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("host_time_ns", DataType::UInt64, false, "ns"),
            field("source", DataType::Utf8, false, ""),
            field("epoch", DataType::UInt32, false, ""),
            field("device_time_us", DataType::Float64, false, "us"),
            field("offset_ns", DataType::Float64, false, "ns"),
            field("drift_ppm", DataType::Float64, false, "ppm"),
            field("windows", DataType::UInt32, false, ""),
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
        assert_roundtrip(vec![ClockEstimate {
            host_time_ns: HostTimeNs(1),
            source: "board".into(),
            epoch: 0,
            device_time_us: 3.6e9,
            offset_ns: -3.6e12,
            drift_ppm: -20.0,
            windows: 30,
        }]);
    }
}
