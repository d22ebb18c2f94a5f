//! `pipeline_events`: what happened to the pipeline itself (starts, restarts, drops, gaps).

use arrow::datatypes::{DataType, FieldRef};
use serde::{Deserialize, Serialize};

use crate::{HostTimeNs, StreamRecord, field};

/// The kind of a pipeline event.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// A stage started for the first time (epoch 0).
    Start,
    /// A stage restarted under supervision (epoch ≥ 1).
    Restart,
    /// A stage stopped for good; `detail` says why.
    Stop,
    /// Messages were dropped; `count` says how many since the last such event.
    Drop,
    /// A bounded queue was full and the sender had to wait; `count` times.
    Backpressure,
    /// A gap in a source's data (sequence jump, unplugged device); `count` items missing.
    Gap,
    /// An error that the stage survived; `detail` says what.
    Error,
    /// Data was recovered (e.g. a write-ahead log after a crash); `count` rows.
    Recovered,
    /// A request from outside the graph (a re-zero asked through `serve` or the viewer);
    /// `detail` says what was asked and how it ended.
    Request,
}

impl EventKind {
    /// The kind's name as recorded (`drop`, `gap`, …).
    pub fn as_str(self) -> &'static str {
        match self {
            EventKind::Start => "start",
            EventKind::Restart => "restart",
            EventKind::Stop => "stop",
            EventKind::Drop => "drop",
            EventKind::Backpressure => "backpressure",
            EventKind::Gap => "gap",
            EventKind::Error => "error",
            EventKind::Recovered => "recovered",
            EventKind::Request => "request",
        }
    }
}

/// One pipeline event.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PipelineEvent {
    /// When it happened, on the host's monotonic clock.
    pub host_time_ns: HostTimeNs,
    /// The stage it concerns (`supervisor` for the session itself).
    pub stage: String,
    /// What happened.
    pub kind: EventKind,
    /// The stage's epoch at the time (0 for the first start, +1 per restart).
    pub epoch: u32,
    /// A count whose meaning depends on the kind (dropped messages, missing items, rows).
    pub count: u64,
    /// A human-readable detail.
    pub detail: String,
}

impl StreamRecord for PipelineEvent {
    const STREAM: &'static str = "pipeline_events";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("host_time_ns", DataType::UInt64, false, "ns"),
            field("stage", DataType::Utf8, false, ""),
            field("kind", DataType::Utf8, false, ""),
            field("epoch", DataType::UInt32, false, ""),
            field("count", DataType::UInt64, false, "count"),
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
        let kinds = [
            EventKind::Start,
            EventKind::Restart,
            EventKind::Stop,
            EventKind::Drop,
            EventKind::Backpressure,
            EventKind::Gap,
            EventKind::Error,
            EventKind::Recovered,
            EventKind::Request,
        ];
        let rows = kinds
            .iter()
            .enumerate()
            .map(|(i, &kind)| PipelineEvent {
                host_time_ns: HostTimeNs(i as u64),
                stage: "board".into(),
                kind,
                epoch: i as u32,
                count: 2 * i as u64,
                detail: format!("event {i}"),
            })
            .collect();
        assert_roundtrip(rows);
    }
}
