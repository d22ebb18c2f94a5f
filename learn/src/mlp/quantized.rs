//! The evaluation-mode network with fewer bytes per weight, for the live path.
//!
//! Batch-1 prediction reads every weight once per frame, so its time is the weights' bytes
//! over the read bandwidth. [`Precision::Q8`] stores each weight as one signed byte with
//! one f32 scale per output unit (symmetric, per channel, as PyTorch's dynamic int8
//! quantization does), a quarter of f32's bytes. Before quantizing, each BatchNorm
//! (evaluation mode, an affine map per unit) is folded into the next linear layer, which is
//! exact algebra: `W (s ⊙ z + t) + b = (W diag s) z + (W t + b)`.
//!
//! Each layer's input is quantized per row to 16-bit integers with the largest range for
//! which no sum of a row can overflow i32 (`127 · k · range < 2³¹`, 8,256 levels a side at
//! `k` = 2048), so the activations carry far more precision than the weights; the products
//! are summed exactly in i32 and scaled back once per output. The multiply is our own
//! loop: candle's `Q8_0` kernels (the earlier q8) convert two f16 scales per 32 weights and
//! on AVX2 machines have no repacked path for `Q8_0`, which made them 2.5× slower than this
//! (`docs/benchmarks.md`). The loop is plain safe Rust that the compiler vectorizes; `pulp`
//! (faer's SIMD dispatch) compiles it for the best instruction set the CPU has at run time.
//! Integer sums make the result independent of how the rows are split between threads.

use pulp::{Arch, Simd, WithSimd};
use rayon::prelude::*;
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
    /// BatchNorm folded in, weights as signed bytes with a scale per output unit,
    /// each layer's input as 16-bit integers; exact sums in i32, then f32.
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

/// One folded, quantized layer: `y_r = scale_r · a · Σ_c w_rc x_c + bias_r` for an input
/// `x` quantized with step `a`.
#[derive(Debug)]
struct Layer {
    /// Row-major `n_out × n_in` signed bytes.
    weights: Vec<i8>,
    /// Per output unit, the step of its bytes.
    scales: Vec<f32>,
    bias: Vec<f32>,
    n_in: usize,
    n_out: usize,
}

/// Output rows one thread takes at a time.
const ROWS_PER_TASK: usize = 128;

/// Layers of fewer multiplies than this run on the calling thread, where the pool's
/// wake-up would cost more than splitting saves.
const PARALLEL_MACS: usize = 1 << 18;

/// The MLP folded and quantized for batch-1 prediction on standardized inputs.
#[derive(Debug)]
pub struct QuantizedMlp {
    n_inputs: usize,
    layers: Vec<Layer>,
}

/// The MLP with each BatchNorm folded into the next layer, in f32: the fold alone, which
/// must predict what the network does up to rounding (its test).
#[derive(Debug)]
pub struct FoldedMlp {
    n_inputs: usize,
    layers: Vec<Affine>,
}

/// `net`'s linear layers with block `i`'s BatchNorm folded into layer `i + 1`.
fn fold(net: &Mlp) -> Result<Vec<Affine>> {
    let mut affines: Vec<Affine> = net.affine_layers()?;
    let norms = net.norm_affines()?;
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
    Ok(affines)
}

impl FoldedMlp {
    /// Folds `net`'s BatchNorms into the following layers.
    pub fn new(net: &Mlp) -> Result<FoldedMlp> {
        Ok(FoldedMlp { n_inputs: net.n_inputs(), layers: fold(net)? })
    }

    /// Evaluation-mode outputs for row-major standardized inputs.
    pub fn predict_standardized(&self, inputs: &[f32]) -> Result<Vec<f32>> {
        let rows = super::whole_rows(inputs.len(), self.n_inputs)?;
        let mut out = Vec::new();
        for r in 0..rows {
            let mut h = inputs[r * self.n_inputs..(r + 1) * self.n_inputs].to_vec();
            for (i, l) in self.layers.iter().enumerate() {
                let relu = i + 1 < self.layers.len();
                h = (0..l.n_out)
                    .map(|o| {
                        let w = &l.weight[o * l.n_in..(o + 1) * l.n_in];
                        let y = l.bias[o] + w.iter().zip(&h).map(|(a, b)| a * b).sum::<f32>();
                        if relu { y.max(0.0) } else { y }
                    })
                    .collect();
            }
            out.extend(h);
        }
        Ok(out)
    }
}

/// The largest magnitude a layer's quantized input may take so that a row's sum of
/// `n_in` products with bytes (at most 127 each) stays within i32.
fn input_range(n_in: usize) -> i32 {
    let bound = i64::from(i32::MAX) / (127 * n_in.max(1) as i64);
    bound.clamp(1, i64::from(i16::MAX)) as i32
}

/// `x` quantized to 16-bit steps of `a` within `±range`; returns `a` (1 for an all-zero
/// row, whose quantized values are all 0).
fn quantize_input(x: &[f32], range: i32, out: &mut Vec<i16>) -> f32 {
    let peak = x.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let step = if peak > 0.0 { peak / range as f32 } else { 1.0 };
    out.clear();
    out.extend(x.iter().map(|v| (v / step).round().clamp(-(range as f32), range as f32) as i16));
    step
}

/// `out[r] = Σ_c weights[r·k + c] · x[c]` for every row of a block, in the CPU's widest
/// integer lanes (see the module's note).
struct RowSums<'a> {
    weights: &'a [i8],
    x: &'a [i16],
    out: &'a mut [i32],
}

impl WithSimd for RowSums<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: Simd>(self, _simd: S) {
        let k = self.x.len();
        for (row, o) in self.weights.chunks_exact(k).zip(self.out.iter_mut()) {
            *o = row.iter().zip(self.x).map(|(&w, &x)| i32::from(w) * i32::from(x)).sum();
        }
    }
}

impl Layer {
    fn new(a: &Affine) -> Layer {
        let mut weights = vec![0i8; a.n_out * a.n_in];
        let mut scales = vec![1.0f32; a.n_out];
        for (r, (row, scale)) in a.weight.chunks_exact(a.n_in.max(1)).zip(&mut scales).enumerate() {
            let peak = row.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            if peak > 0.0 {
                *scale = peak / 127.0;
            }
            for (q, w) in weights[r * a.n_in..(r + 1) * a.n_in].iter_mut().zip(row) {
                *q = (w / *scale).round().clamp(-127.0, 127.0) as i8;
            }
        }
        Layer { weights, scales, bias: a.bias.clone(), n_in: a.n_in, n_out: a.n_out }
    }

    /// `y = W x + b` for one input row (`relu` applied if asked), through `scratch`.
    fn forward(&self, arch: Arch, x: &[f32], relu: bool, scratch: &mut Vec<i16>) -> Vec<f32> {
        let step = quantize_input(x, input_range(self.n_in), scratch);
        let mut sums = vec![0i32; self.n_out];
        let xq = scratch.as_slice();
        let block = |(i, out): (usize, &mut [i32])| {
            let rows = &self.weights[i * ROWS_PER_TASK * self.n_in..][..out.len() * self.n_in];
            arch.dispatch(RowSums { weights: rows, x: xq, out });
        };
        if self.n_in * self.n_out >= PARALLEL_MACS {
            sums.par_chunks_mut(ROWS_PER_TASK).enumerate().for_each(block);
        } else {
            sums.chunks_mut(ROWS_PER_TASK).enumerate().for_each(block);
        }
        sums.iter()
            .zip(&self.scales)
            .zip(&self.bias)
            .map(|((&s, &scale), &b)| {
                let y = s as f32 * scale * step + b;
                if relu { y.max(0.0) } else { y }
            })
            .collect()
    }
}

impl QuantizedMlp {
    /// Folds `net`'s BatchNorms into the following layers and quantizes every weight to a
    /// signed byte with a scale per output unit.
    pub fn new(net: &Mlp) -> Result<QuantizedMlp> {
        let layers = fold(net)?.iter().map(Layer::new).collect();
        Ok(QuantizedMlp { n_inputs: net.n_inputs(), layers })
    }

    /// The weights' bytes as stored plus the f32 scales and biases.
    pub fn weight_bytes(&self) -> usize {
        self.layers.iter().map(|l| l.weights.len() + 4 * (l.scales.len() + l.bias.len())).sum()
    }

    /// Evaluation-mode outputs for row-major standardized inputs.
    pub fn predict_standardized(&self, inputs: &[f32]) -> Result<Vec<f32>> {
        let rows = super::whole_rows(inputs.len(), self.n_inputs)?;
        let arch = Arch::new();
        // With a layer to split, the whole prediction runs on one of the pool's threads:
        // called from outside the pool, each parallel layer would otherwise put the caller
        // to sleep and wake it again, a wake-up per layer instead of one per call. A network
        // of small layers runs where it is called.
        let run = || {
            let mut scratch = Vec::new();
            let mut out = Vec::with_capacity(rows * self.layers.last().map_or(0, |l| l.n_out));
            for r in 0..rows {
                let mut h = inputs[r * self.n_inputs..(r + 1) * self.n_inputs].to_vec();
                // The fold keeps every layer's width the next one's input (`fold`).
                for (i, l) in self.layers.iter().enumerate() {
                    h = l.forward(arch, &h, i + 1 < self.layers.len(), &mut scratch);
                }
                out.extend(h);
            }
            out
        };
        Ok(if self.layers.iter().any(|l| l.n_in * l.n_out >= PARALLEL_MACS) { rayon::scope(|_| run()) } else { run() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn input_range_keeps_every_row_sum_within_i32() {
        for k in [1, 92, 96, 1024, 2048, 4096, 1 << 20] {
            let r = i64::from(input_range(k));
            assert!(127 * k as i64 * r <= i64::from(i32::MAX), "k {k} range {r}");
            assert!(r >= 1 && r <= i64::from(i16::MAX));
        }
        assert_eq!(input_range(2048), 8256);
        assert_eq!(input_range(92), i32::from(i16::MAX));
    }

    #[test]
    fn a_layer_of_exact_bytes_multiplies_exactly() {
        // Each row's weights are whole multiples of 1/64 peaking at 127/64, so its step is
        // 1/64 and every byte exact; the inputs are whole numbers peaking at 32,767, so
        // their step is 1. The sums are then exact integers; only the final f32 scaling
        // rounds.
        let (n_out, n_in) = (300, 70);
        let weight: Vec<f32> = (0..n_out * n_in)
            .map(|i| if i % n_in == 0 { 127.0 } else { (i * 37 % 255) as f32 - 127.0 } / 64.0)
            .collect();
        let bias: Vec<f32> = (0..n_out).map(|r| r as f32 * 0.5).collect();
        let layer = Layer::new(&Affine { weight: weight.clone(), bias: bias.clone(), n_out, n_in });
        let x: Vec<f32> =
            (0..n_in).map(|c| if c == 0 { -32767.0 } else { (c as f32 * 911.0) % 30000.0 - 15000.0 }).collect();
        let got = layer.forward(Arch::new(), &x, false, &mut Vec::new());
        for r in 0..n_out {
            let want: f64 = f64::from(bias[r])
                + weight[r * n_in..(r + 1) * n_in]
                    .iter()
                    .zip(&x)
                    .map(|(w, v)| f64::from(*w) * f64::from(*v))
                    .sum::<f64>();
            assert!(
                (f64::from(got[r]) - want).abs() <= 1e-6 * want.abs().max(1.0),
                "row {r}: {} against {want}",
                got[r]
            );
        }
    }

    #[test]
    fn the_parallel_and_the_serial_sums_agree_bit_for_bit() {
        let (n_out, n_in) = (1000, 300);
        let weight: Vec<f32> = (0..n_out * n_in).map(|i| ((i * 7919 % 1000) as f32 / 500.0 - 1.0) * 0.1).collect();
        let layer = Layer::new(&Affine { weight, bias: vec![0.1; n_out], n_out, n_in });
        assert!(n_out * n_in >= PARALLEL_MACS);
        let x: Vec<f32> = (0..n_in).map(|c| (c as f32 * 0.37).sin()).collect();
        let a = layer.forward(Arch::new(), &x, true, &mut Vec::new());
        let b = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .map(|p| p.install(|| layer.forward(Arch::new(), &x, true, &mut Vec::new())))
            .unwrap_or_else(|_| a.clone());
        assert_eq!(a, b);
        assert!(a.iter().all(|&y| y >= 0.0));
    }

    #[test]
    fn an_all_zero_input_gives_the_bias() {
        let layer = Layer::new(&Affine { weight: vec![0.5; 6], bias: vec![1.0, -2.0], n_out: 2, n_in: 3 });
        assert_eq!(layer.forward(Arch::new(), &[0.0; 3], false, &mut Vec::new()), vec![1.0, -2.0]);
        assert_eq!(layer.forward(Arch::new(), &[0.0; 3], true, &mut Vec::new()), vec![1.0, 0.0]);
    }
}
