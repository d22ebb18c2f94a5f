//! Training progress: one row per epoch (MLP) or per candidate fit (SVR tuning, linear).

use arrow::datatypes::{DataType, FieldRef};
use serde::{Deserialize, Serialize};

use crate::{HostTimeNs, StreamRecord, field};

/// One step of a fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainingEpoch {
    /// `mlp`, `linear` or `svr`.
    pub model: String,
    /// Epoch (MLP) or candidate (SVR) number, from 1.
    pub epoch: u32,
    /// Of how many at most.
    pub of: u32,
    /// Optimizer steps so far (MLP).
    pub steps: u64,
    /// Mean training loss (MSE on scaled targets; NaN where not defined).
    pub train_loss: f64,
    /// Validation loss, same units.
    pub validation_loss: f64,
    /// Validation mean marker error.
    pub validation_mean_mm: f64,
    /// The epoch or candidate kept so far.
    pub best_epoch: u32,
    /// Wall seconds since the fit started (for speed, not for ordering).
    pub elapsed_s: f64,
    /// Host time of the report (the injectable clock).
    pub host_time_ns: HostTimeNs,
}

impl StreamRecord for TrainingEpoch {
    const STREAM: &'static str = "training_epochs";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("model", DataType::Utf8, false, ""),
            field("epoch", DataType::UInt32, false, ""),
            field("of", DataType::UInt32, false, "count"),
            field("steps", DataType::UInt64, false, "count"),
            field("train_loss", DataType::Float64, false, "1"),
            field("validation_loss", DataType::Float64, false, "1"),
            field("validation_mean_mm", DataType::Float64, false, "mm"),
            field("best_epoch", DataType::UInt32, false, ""),
            field("elapsed_s", DataType::Float64, false, "s"),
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
        assert_roundtrip(vec![TrainingEpoch {
            model: "mlp".into(),
            epoch: 3,
            of: 300,
            steps: 24,
            train_loss: 0.5,
            validation_loss: 0.75,
            validation_mean_mm: 4.25,
            best_epoch: 2,
            elapsed_s: 12.5,
            host_time_ns: HostTimeNs(9),
        }]);
    }
}
