//! Adam with L2 weight regularization, fused: one pass over each parameter reads its
//! gradient and moments and writes the parameter and moments in place. candle-nn's AdamW
//! builds about ten temporary tensors per parameter per step; at the paper's 10.8 M
//! parameters that was measured at about 40 % of a 500 ms training step on this machine.

use std::sync::Mutex;

use candle_core::{CpuStorage, InplaceOp2, Layout, Tensor, Var};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};

/// Adam's hyperparameters (PyTorch's defaults apart from the learning rate and decay).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdamParams {
    /// Step size α.
    pub learning_rate: f64,
    /// First-moment decay β₁.
    pub beta1: f64,
    /// Second-moment decay β₂.
    pub beta2: f64,
    /// ε added to the root of the second moment.
    pub eps: f64,
    /// L2 regularization λ: `λ · θ` is added to the gradient (PyTorch's `weight_decay`, the
    /// paper's `λ ‖θ‖²` up to the factor 2).
    pub weight_decay: f64,
}

impl Default for AdamParams {
    fn default() -> Self {
        AdamParams { learning_rate: 1e-4, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 1e-5 }
    }
}

/// One parameter's moments.
#[derive(Debug)]
struct Moments {
    m: Vec<f32>,
    v: Vec<f32>,
}

/// Adam over a fixed list of variables.
#[derive(Debug)]
pub struct Adam {
    params: AdamParams,
    vars: Vec<Var>,
    moments: Vec<Mutex<Moments>>,
    step: u64,
}

/// Elements per parallel chunk: large enough to amortize scheduling, small enough that
/// both cores share a layer.
const CHUNK: usize = 1 << 15;

struct FusedStep<'a> {
    moments: &'a Mutex<Moments>,
    lr_t: f32,
    beta1: f32,
    beta2: f32,
    eps_t: f32,
    decay: f32,
}

impl InplaceOp2 for FusedStep<'_> {
    fn name(&self) -> &'static str {
        "fused-adam"
    }

    fn cpu_fwd(&self, s1: &mut CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> candle_core::Result<()> {
        let (CpuStorage::F32(p), CpuStorage::F32(g)) = (s1, s2) else {
            candle_core::bail!("fused-adam: parameters and gradients must be f32");
        };
        let (Some((p0, p1)), Some((g0, g1))) = (l1.contiguous_offsets(), l2.contiguous_offsets()) else {
            candle_core::bail!("fused-adam: parameters and gradients must be contiguous");
        };
        let (p, g) = (&mut p[p0..p1], &g[g0..g1]);
        let mut guard = self.moments.lock().map_err(|_| candle_core::Error::Msg("fused-adam: poisoned".into()))?;
        let Moments { m, v } = &mut *guard;
        if m.len() != p.len() || g.len() != p.len() {
            candle_core::bail!("fused-adam: {} parameters, {} gradients, {} moments", p.len(), g.len(), m.len());
        }
        let (b1, b2, lr, eps, wd) = (self.beta1, self.beta2, self.lr_t, self.eps_t, self.decay);
        p.par_chunks_mut(CHUNK)
            .zip(g.par_chunks(CHUNK))
            .zip(m.par_chunks_mut(CHUNK))
            .zip(v.par_chunks_mut(CHUNK))
            .for_each(|(((p, g), m), v)| {
                for i in 0..p.len() {
                    let gi = g[i] + wd * p[i];
                    m[i] = b1 * m[i] + (1.0 - b1) * gi;
                    v[i] = b2 * v[i] + (1.0 - b2) * gi * gi;
                    p[i] -= lr * m[i] / (v[i].sqrt() + eps);
                }
            });
        Ok(())
    }
}

impl Adam {
    /// An optimizer for `vars` (all f32), with zero moments.
    pub fn new(vars: Vec<Var>, params: AdamParams) -> Result<Adam> {
        let moments = vars
            .iter()
            .map(|v| {
                let n = v.elem_count();
                Mutex::new(Moments { m: vec![0.0; n], v: vec![0.0; n] })
            })
            .collect();
        Ok(Adam { params, vars, moments, step: 0 })
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// One step from the gradients of the last backward pass.
    pub fn step(&mut self, grads: &candle_core::backprop::GradStore) -> Result<()> {
        self.step += 1;
        let t = self.step as f64;
        let p = self.params;
        let bias1 = 1.0 - p.beta1.powf(t);
        let bias2 = 1.0 - p.beta2.powf(t);
        // Bias corrections folded into the step size and ε (Kingma & Ba, section 2).
        let lr_t = (p.learning_rate * bias2.sqrt() / bias1) as f32;
        let eps_t = (p.eps * bias2.sqrt()) as f32;
        for (var, moments) in self.vars.iter().zip(&self.moments) {
            let Some(g) = grads.get(var.as_tensor()) else { continue };
            let g = g.contiguous()?;
            let op = FusedStep {
                moments,
                lr_t,
                beta1: p.beta1 as f32,
                beta2: p.beta2 as f32,
                eps_t,
                decay: p.weight_decay as f32,
            };
            var.as_tensor().inplace_op2(&g, &op)?;
        }
        Ok(())
    }

    /// The moments as tensors (`m.N`, `v.N` per variable) and the step count, to checkpoint.
    pub fn state(&self) -> Result<(Vec<(String, Tensor)>, u64)> {
        let mut out = Vec::new();
        for (i, (var, mo)) in self.vars.iter().zip(&self.moments).enumerate() {
            let g = mo.lock().map_err(|_| LearnError::Data("optimizer state poisoned".into()))?;
            out.push((format!("m.{i}"), Tensor::from_slice(&g.m, var.shape(), var.device())?));
            out.push((format!("v.{i}"), Tensor::from_slice(&g.v, var.shape(), var.device())?));
        }
        Ok((out, self.step))
    }

    /// Restores moments and step count saved by [`Adam::state`].
    pub fn restore(&mut self, tensors: &std::collections::HashMap<String, Tensor>, step: u64) -> Result<()> {
        for (i, (var, mo)) in self.vars.iter().zip(&self.moments).enumerate() {
            let read = |name: String| -> Result<Vec<f32>> {
                let t = tensors.get(&name).ok_or_else(|| LearnError::Data(format!("optimizer state lacks {name}")))?;
                if t.elem_count() != var.elem_count() {
                    return Err(LearnError::Data(format!("optimizer state {name} has the wrong size")));
                }
                Ok(t.flatten_all()?.to_vec1::<f32>()?)
            };
            let (m, v) = (read(format!("m.{i}"))?, read(format!("v.{i}"))?);
            let mut g = mo.lock().map_err(|_| LearnError::Data("optimizer state poisoned".into()))?;
            *g = Moments { m, v };
        }
        self.step = step;
        Ok(())
    }
}
