//! The paper's regressor (Section 5.2): `s` cells → Linear → ReLU → BatchNorm, for each
//! hidden width (3 × 2048 then 1024) → a linear output of `3 · |M|` local marker
//! coordinates. The paper puts ReLU before BatchNorm ("followed by a ReLu activation function
//! and a BatchNorm layer"); so do we.

mod adam;
mod gradients;
mod network;
mod quantized;
mod relu_norm;
mod train;

pub use adam::{Adam, AdamParams};
pub use network::Mlp;
pub use quantized::{FoldedMlp, Precision, QuantizedMlp};
pub use train::{EpochReport, MlpTrainer, TrainerState};

use serde::{Deserialize, Serialize};

/// How many rows of `n_inputs` values `len` values make, refusing a partial row.
fn whole_rows(len: usize, n_inputs: usize) -> crate::error::Result<usize> {
    let rows = len / n_inputs.max(1);
    if rows * n_inputs != len {
        return Err(crate::error::LearnError::Data(format!(
            "{len} input values is not a whole number of {n_inputs}-cell rows"
        )));
    }
    Ok(rows)
}

/// The network's shape and its training settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MlpConfig {
    /// Hidden layer widths, in order.
    pub hidden: Vec<usize>,
    /// BatchNorm's ε.
    pub batch_norm_eps: f64,
    /// BatchNorm's running-statistics momentum (PyTorch's 0.1).
    pub batch_norm_momentum: f64,
    /// The optimizer.
    pub adam: AdamParams,
    /// Rows per mini-batch.
    pub batch_size: usize,
    /// Upper bound on epochs.
    pub max_epochs: usize,
    /// Stop when the validation mean marker error has not improved for this many epochs.
    pub patience: usize,
    /// Seed of the weight initialization and the batch order.
    pub seed: u64,
}

impl Default for MlpConfig {
    fn default() -> Self {
        MlpConfig {
            hidden: vec![2048, 2048, 2048, 1024],
            batch_norm_eps: 1e-5,
            batch_norm_momentum: 0.1,
            adam: AdamParams::default(),
            batch_size: 256,
            max_epochs: 300,
            patience: 30,
            seed: 0,
        }
    }
}

impl MlpConfig {
    /// The number of trainable parameters for `n_inputs` cells and `n_outputs` outputs.
    pub fn parameters(&self, n_inputs: usize, n_outputs: usize) -> usize {
        let mut prev = n_inputs;
        let mut total = 0;
        for &h in &self.hidden {
            total += prev * h + h + 2 * h;
            prev = h;
        }
        total + prev * n_outputs + n_outputs
    }
}
