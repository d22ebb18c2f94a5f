//! The evaluation-mode network with fewer bytes per weight, for the live path.
//!
//! Batch-1 prediction reads every weight once per frame, so its time is the weights' bytes
//! over the read bandwidth. [`Precision::Q8`] stores them as candle's `Q8_0` (blocks of 32
//! signed bytes sharing an f16 scale: 8.5 bits a weight, a quarter of f32) and multiplies
//! through candle's quantized kernels. Before quantizing, each BatchNorm (evaluation mode,
//! an affine map per unit) is folded into the next linear layer, which is exact algebra:
//! `W (s ⊙ z + t) + b = (W diag s) z + (W t + b)`.

use candle_core::quantized::{GgmlDType, QMatMul, QTensor};
use candle_core::{DType, Device, Module, Tensor};
use serde::{Deserialize, Serialize};

use super::Mlp;
use super::network::Affine;
use crate::error::{LearnError, Result};

/// The numbers a model's weights are multiplied in at prediction time.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// The trained f32 weights as they are (the default).
    #[default]
    F32,
    /// BatchNorm folded in, weights in blocks of 32 bytes with an f16 scale (`Q8_0`),
    /// activations quantized the same way per layer; accumulation in i32 then f32.
    Q8,
}

impl Precision {
    /// The name on the command line and in files.
    pub fn as_str(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::Q8 => "q8",
        }
    }
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Precision {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "f32" => Ok(Precision::F32),
            "q8" => Ok(Precision::Q8),
            _ => Err(format!("unknown precision {s:?}; expected f32 or q8")),
        }
    }
}

/// `Q8_0`'s block: a layer's input width is padded with zeros to a multiple of it.
const BLOCK: usize = 32;

/// One folded layer: `y = W x + b` with `x` zero-padded to `padded_in` values.
#[derive(Debug)]
struct Layer {
    weight: QMatMul,
    bias: Tensor,
    padded_in: usize,
}

/// The MLP folded and quantized for batch-1 prediction on standardized inputs.
#[derive(Debug)]
pub struct QuantizedMlp {
    n_inputs: usize,
    layers: Vec<Layer>,
}

fn padded(n: usize) -> usize {
    n.div_ceil(BLOCK) * BLOCK
}

impl QuantizedMlp {
    /// Folds `net`'s BatchNorms into the following layers and quantizes every weight to
    /// `Q8_0`.
    pub fn new(net: &Mlp) -> Result<QuantizedMlp> {
        QuantizedMlp::folded(net, GgmlDType::Q8_0)
    }

    /// The folded network with f32 weights: the fold alone, which must predict what `net`
    /// does up to rounding (its test).
    pub fn folded_f32(net: &Mlp) -> Result<QuantizedMlp> {
        QuantizedMlp::folded(net, GgmlDType::F32)
    }

    fn folded(net: &Mlp, dtype: GgmlDType) -> Result<QuantizedMlp> {
        let mut affines: Vec<Affine> = net.affine_layers()?;
        let norms = net.norm_affines()?;
        // Block i's norm (s, t) acts on block i's output, the input of layer i + 1.
        for (i, (s, t)) in norms.iter().enumerate() {
            let Affine { weight, bias, n_out, n_in } = &mut affines[i + 1];
            if s.len() != *n_in {
                return Err(LearnError::Data(format!("norm {i} has {} units, the next layer reads {n_in}", s.len())));
            }
            for (r, b) in bias.iter_mut().enumerate().take(*n_out) {
                let row = &mut weight[r * *n_in..(r + 1) * *n_in];
                let mut shift = 0.0f64;
                for ((w, sc), tc) in row.iter_mut().zip(s).zip(t) {
                    shift += f64::from(*w) * f64::from(*tc);
                    *w *= sc;
                }
                *b += shift as f32;
            }
        }
        let dev = Device::Cpu;
        let mut layers = Vec::with_capacity(affines.len());
        for Affine { weight: w, bias: b, n_out, n_in } in affines {
            let p = padded(n_in);
            let mut wp = vec![0.0f32; n_out * p];
            for r in 0..n_out {
                wp[r * p..r * p + n_in].copy_from_slice(&w[r * n_in..(r + 1) * n_in]);
            }
            let wt = Tensor::from_vec(wp, (n_out, p), &dev)?;
            let weight = QMatMul::from_qtensor(QTensor::quantize(&wt, dtype)?)?;
            layers.push(Layer { weight, bias: Tensor::from_vec(b, (1, n_out), &dev)?, padded_in: p });
        }
        Ok(QuantizedMlp { n_inputs: net.n_inputs(), layers })
    }

    /// The weights' bytes as stored (blocks and scales) plus the f32 biases.
    pub fn weight_bytes(&self) -> usize {
        self.layers
            .iter()
            .map(|l| match &l.weight {
                QMatMul::QTensor(q) => q.storage_size_in_bytes(),
                QMatMul::Tensor(t) | QMatMul::TensorF16(t) => t.elem_count() * t.dtype().size_in_bytes(),
            })
            .sum::<usize>()
            + self.layers.iter().map(|l| l.bias.elem_count() * 4).sum::<usize>()
    }

    /// Evaluation-mode outputs for row-major standardized inputs.
    pub fn predict_standardized(&self, inputs: &[f32]) -> Result<Vec<f32>> {
        let rows = super::whole_rows(inputs.len(), self.n_inputs)?;
        if rows == 0 {
            return Ok(Vec::new());
        }
        let Some(first) = self.layers.first() else {
            return Ok(Vec::new());
        };
        let mut x = vec![0.0f32; rows * first.padded_in];
        for r in 0..rows {
            x[r * first.padded_in..r * first.padded_in + self.n_inputs]
                .copy_from_slice(&inputs[r * self.n_inputs..(r + 1) * self.n_inputs]);
        }
        let mut h = Tensor::from_vec(x, (rows, first.padded_in), &Device::Cpu)?;
        let last = self.layers.len() - 1;
        for (i, l) in self.layers.iter().enumerate() {
            h = l.weight.forward(&h)?.broadcast_add(&l.bias)?;
            if i < last {
                h = h.relu()?;
                // Hidden widths that are not a multiple of 32 are padded for the next layer.
                let want = self.layers[i + 1].padded_in;
                let have = h.dim(1)?;
                if want > have {
                    h = h.pad_with_zeros(1, 0, want - have)?;
                }
            }
        }
        Ok(h.to_dtype(DType::F32)?.flatten_all()?.to_vec1::<f32>()?)
    }
}
