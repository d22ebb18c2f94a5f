//! The network itself: weights as candle variables, forward passes in training and
//! evaluation mode, named tensors for checkpoints.

use std::collections::HashMap;

use candle_core::{DType, Device, Module, ModuleT, Tensor, Var};
use candle_nn::{BatchNorm, Linear};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::MlpConfig;
use crate::error::{LearnError, Result};

/// One hidden block: Linear → ReLU → BatchNorm.
#[derive(Debug)]
pub(super) struct Block {
    pub(super) linear: Linear,
    pub(super) norm: BatchNorm,
}

/// A linear layer's weights as plain values: `[n_out, n_in]` row-major, and its bias.
#[derive(Debug)]
pub(crate) struct Affine {
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
    pub n_out: usize,
    pub n_in: usize,
}

/// The MLP on standardized inputs, producing standardized outputs.
#[derive(Debug)]
pub struct Mlp {
    config: MlpConfig,
    n_inputs: usize,
    n_outputs: usize,
    pub(super) blocks: Vec<Block>,
    pub(super) out: Linear,
    trainable: Vec<(String, Var)>,
}

fn uniform(rng: &mut ChaCha8Rng, n: usize, bound: f32) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(-bound..bound)).collect()
}

impl Mlp {
    /// A freshly initialized network: PyTorch's default `Linear` initialization,
    /// `U(−1/√fan_in, 1/√fan_in)` for weights and biases, drawn from the seed; BatchNorm
    /// scale 1, shift 0, running mean 0 and variance 1.
    pub fn new(config: &MlpConfig, n_inputs: usize, n_outputs: usize) -> Result<Mlp> {
        if config.hidden.contains(&0) || n_inputs == 0 || n_outputs == 0 {
            return Err(LearnError::Setting(format!(
                "an MLP needs non-zero sizes: {n_inputs} inputs, hidden {:?}, {n_outputs} outputs",
                config.hidden
            )));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let dev = Device::Cpu;
        let mut tensors = HashMap::new();
        let mut prev = n_inputs;
        let mut linear = |name: &str, fan_in: usize, fan_out: usize, rng: &mut ChaCha8Rng| -> Result<()> {
            let b = 1.0 / (fan_in as f32).sqrt();
            tensors.insert(
                format!("{name}.weight"),
                Tensor::from_vec(uniform(rng, fan_in * fan_out, b), (fan_out, fan_in), &dev)?,
            );
            tensors.insert(format!("{name}.bias"), Tensor::from_vec(uniform(rng, fan_out, b), fan_out, &dev)?);
            Ok(())
        };
        for (i, &h) in config.hidden.iter().enumerate() {
            linear(&format!("hidden.{i}"), prev, h, &mut rng)?;
            prev = h;
        }
        linear("out", prev, n_outputs, &mut rng)?;
        for (i, &h) in config.hidden.iter().enumerate() {
            tensors.insert(format!("norm.{i}.weight"), Tensor::ones(h, DType::F32, &dev)?);
            tensors.insert(format!("norm.{i}.bias"), Tensor::zeros(h, DType::F32, &dev)?);
            tensors.insert(format!("norm.{i}.running_mean"), Tensor::zeros(h, DType::F32, &dev)?);
            tensors.insert(format!("norm.{i}.running_var"), Tensor::ones(h, DType::F32, &dev)?);
        }
        Mlp::from_tensors(config, n_inputs, n_outputs, &tensors)
    }

    /// Rebuilds a network from named tensors (as written by [`Mlp::tensors`]).
    pub fn from_tensors(
        config: &MlpConfig,
        n_inputs: usize,
        n_outputs: usize,
        tensors: &HashMap<String, Tensor>,
    ) -> Result<Mlp> {
        let get = |name: String, shape: &[usize]| -> Result<Tensor> {
            let t = tensors.get(&name).ok_or_else(|| LearnError::Data(format!("the weights lack {name}")))?;
            if t.dims() != shape {
                return Err(LearnError::Data(format!(
                    "{name} has shape {:?}, the architecture needs {shape:?}",
                    t.dims()
                )));
            }
            Ok(t.to_dtype(DType::F32)?)
        };
        let mut trainable = Vec::new();
        let mut var = |name: String, shape: &[usize]| -> Result<Tensor> {
            let v = Var::from_tensor(&get(name.clone(), shape)?)?;
            let t = v.as_tensor().clone();
            trainable.push((name, v));
            Ok(t)
        };
        let mut blocks = Vec::new();
        let mut prev = n_inputs;
        for (i, &h) in config.hidden.iter().enumerate() {
            let linear = Linear::new(
                var(format!("hidden.{i}.weight"), &[h, prev])?,
                Some(var(format!("hidden.{i}.bias"), &[h])?),
            );
            let weight = var(format!("norm.{i}.weight"), &[h])?;
            let bias = var(format!("norm.{i}.bias"), &[h])?;
            let norm = BatchNorm::new_with_momentum(
                h,
                get(format!("norm.{i}.running_mean"), &[h])?,
                get(format!("norm.{i}.running_var"), &[h])?,
                weight,
                bias,
                config.batch_norm_eps,
                config.batch_norm_momentum,
            )?;
            blocks.push(Block { linear, norm });
            prev = h;
        }
        let out =
            Linear::new(var("out.weight".into(), &[n_outputs, prev])?, Some(var("out.bias".into(), &[n_outputs])?));
        Ok(Mlp { config: config.clone(), n_inputs, n_outputs, blocks, out, trainable })
    }

    /// The architecture and training settings.
    pub fn config(&self) -> &MlpConfig {
        &self.config
    }

    /// Number of inputs.
    pub fn n_inputs(&self) -> usize {
        self.n_inputs
    }

    /// Number of outputs.
    pub fn n_outputs(&self) -> usize {
        self.n_outputs
    }

    /// The trainable variables (linear weights and biases, BatchNorm scales and shifts).
    pub fn trainable(&self) -> Vec<Var> {
        self.trainable.iter().map(|(_, v)| v.clone()).collect()
    }

    /// Forward pass on a `[rows, n_inputs]` tensor; `train` uses batch statistics and
    /// updates the running ones. Differentiable by candle's autograd in both modes (the
    /// trainer takes its gradients from [`Mlp::loss_and_gradients`] instead).
    pub fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let mut h = x.clone();
        for b in &self.blocks {
            h = b.norm.forward_t(&b.linear.forward(&h)?.relu()?, train)?;
        }
        Ok(self.out.forward(&h)?)
    }

    /// Evaluation-mode outputs of the last hidden block (the output layer's inputs) for a
    /// `[rows, n_inputs]` tensor.
    pub fn features(&self, x: &Tensor) -> Result<Tensor> {
        let mut h = x.clone();
        for b in &self.blocks {
            h = b.norm.forward_t(&b.linear.forward(&h)?.relu()?, false)?;
        }
        Ok(h)
    }

    /// A copy of this network with its output layer replaced: `weight` is `[n_outputs,
    /// last hidden width]` row-major.
    pub fn with_output_layer(&self, weight: Vec<f32>, bias: Vec<f32>) -> Result<Mlp> {
        let width = self.config.hidden.last().copied().unwrap_or(self.n_inputs);
        let mut tensors = self.snapshot()?;
        let dev = Device::Cpu;
        if weight.len() != self.n_outputs * width || bias.len() != self.n_outputs {
            return Err(LearnError::Data(format!(
                "an output layer of {} weights and {} biases for {} outputs of {width} features",
                weight.len(),
                bias.len(),
                self.n_outputs
            )));
        }
        tensors.insert("out.weight".into(), Tensor::from_vec(weight, (self.n_outputs, width), &dev)?);
        tensors.insert("out.bias".into(), Tensor::from_vec(bias, self.n_outputs, &dev)?);
        Mlp::from_tensors(&self.config, self.n_inputs, self.n_outputs, &tensors)
    }

    /// An independent copy (its own variables).
    pub fn deep_copy(&self) -> Result<Mlp> {
        Mlp::from_tensors(&self.config, self.n_inputs, self.n_outputs, &self.snapshot()?)
    }

    /// Evaluation-mode outputs for row-major standardized inputs.
    pub fn predict_standardized(&self, inputs: &[f32]) -> Result<Vec<f32>> {
        let rows = super::whole_rows(inputs.len(), self.n_inputs)?;
        if rows == 0 {
            return Ok(Vec::new());
        }
        let x = Tensor::from_slice(inputs, (rows, self.n_inputs), &Device::Cpu)?;
        Ok(self.forward(&x, false)?.flatten_all()?.to_vec1::<f32>()?)
    }

    /// Each linear layer (hidden ones, then the output) as row-major `[out, in]` weights,
    /// biases, `out` and `in`.
    pub(crate) fn affine_layers(&self) -> Result<Vec<Affine>> {
        let linears = self.blocks.iter().map(|b| &b.linear).chain(std::iter::once(&self.out));
        let mut out = Vec::with_capacity(self.blocks.len() + 1);
        for l in linears {
            let (n_out, n_in) = l.weight().dims2()?;
            let w = l.weight().flatten_all()?.to_vec1::<f32>()?;
            let b = match l.bias() {
                Some(b) => b.to_vec1::<f32>()?,
                None => vec![0.0; n_out],
            };
            out.push(Affine { weight: w, bias: b, n_out, n_in });
        }
        Ok(out)
    }

    /// Each BatchNorm in evaluation mode as a per-unit scale and shift:
    /// `y = s ⊙ x + t` with `s = γ / √(var + ε)` and `t = β − s ⊙ mean`.
    pub(crate) fn norm_affines(&self) -> Result<Vec<(Vec<f32>, Vec<f32>)>> {
        let eps = self.config.batch_norm_eps;
        let mut out = Vec::with_capacity(self.blocks.len());
        for b in &self.blocks {
            let mean = b.norm.running_mean().to_vec1::<f32>()?;
            let var = b.norm.running_var().to_vec1::<f32>()?;
            let (gamma, beta) = match b.norm.weight_and_bias() {
                Some((g, b)) => (g.to_vec1::<f32>()?, b.to_vec1::<f32>()?),
                None => (vec![1.0; mean.len()], vec![0.0; mean.len()]),
            };
            let s: Vec<f32> =
                gamma.iter().zip(&var).map(|(g, v)| (f64::from(*g) / (f64::from(*v) + eps).sqrt()) as f32).collect();
            let t = beta.iter().zip(&s).zip(&mean).map(|((be, s), m)| be - s * m).collect();
            out.push((s, t));
        }
        Ok(out)
    }

    /// Every tensor by name: the trainable ones and BatchNorm's running statistics.
    pub fn tensors(&self) -> Vec<(String, Tensor)> {
        let mut out: Vec<(String, Tensor)> =
            self.trainable.iter().map(|(n, v)| (n.clone(), v.as_tensor().detach())).collect();
        for (i, b) in self.blocks.iter().enumerate() {
            out.push((format!("norm.{i}.running_mean"), b.norm.running_mean().detach()));
            out.push((format!("norm.{i}.running_var"), b.norm.running_var().detach()));
        }
        out.sort_by(|a, b| a.0.cmp(&b.0));
        out
    }

    /// A deep copy of every tensor (for keeping the best epoch's weights).
    pub fn snapshot(&self) -> Result<HashMap<String, Tensor>> {
        self.tensors().into_iter().map(|(n, t)| Ok((n, t.copy()?))).collect()
    }
}
