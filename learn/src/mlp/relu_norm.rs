//! A hidden block's bias, ReLU and training-mode BatchNorm, forward and backward, as two
//! fused passes each. candle-nn's `BatchNorm::forward_train` transposes the batch, builds
//! about a dozen temporary tensors and runs each element-wise map on one thread; with the
//! bias add and the ReLU before it, and their gradients, `perf` put that at a fifth of the
//! paper-size training step. Here the forward pass is one pass for the batch statistics and
//! one for the output, the backward pass one for the sums and one for the gradients, each
//! split over rayon's threads, with results bit for bit the same for any thread count.
//! [`super::gradients`] chains them with the linear layers.
//!
//! The arithmetic is PyTorch's `BatchNorm1d` (biased variance in the normalization, unbiased
//! in the running estimate), on `a = max(z + b, 0)`.

use std::sync::Mutex;

use candle_core::{CpuStorage, CustomOp2, CustomOp3, InplaceOp1, Layout, Shape, Tensor, bail};
use candle_nn::BatchNorm;
use rayon::prelude::*;

/// Columns per task in the column-sum passes: a task's rows stay in L2.
const COLUMNS: usize = 128;
/// Rows per task in the row-wise passes.
const ROWS: usize = 16;

/// One batch's per-unit statistics, kept from the forward pass for the backward one.
#[derive(Clone, Debug, Default)]
pub(crate) struct BatchStats {
    mean: Vec<f32>,
    /// Biased variance (the one the normalization uses).
    var: Vec<f32>,
    inv_std: Vec<f32>,
}

/// The forward op: `(z, b, [γ; β]) → γ ⊙ (a − μ) / σ + β`, `a = max(z + b, 0)`.
struct ReluNorm {
    eps: f64,
    stats: Mutex<BatchStats>,
}

/// The backward op: `(dy, z) → [dz; db; dγ; dβ]`, packed as `n + 3` rows.
struct ReluNormGrad {
    bias: Vec<f32>,
    gamma: Vec<f32>,
    stats: BatchStats,
}

/// `running ← (1 − m) running + m · batch`, in place.
struct RunningUpdate {
    batch: Vec<f32>,
    momentum: f32,
}

fn f32_slice<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> candle_core::Result<&'a [f32]> {
    let CpuStorage::F32(v) = s else { bail!("relu-batch-norm: {what} must be f32") };
    let Some((a, b)) = l.contiguous_offsets() else { bail!("relu-batch-norm: {what} must be contiguous") };
    Ok(&v[a..b])
}

fn rows_cols(l: &Layout, what: &str) -> candle_core::Result<(usize, usize)> {
    match l.dims() {
        &[n, h] => Ok((n, h)),
        d => bail!("relu-batch-norm: {what} must be [rows, units], got {d:?}"),
    }
}

/// Per-column sums of `f(row, column range)` over all rows, computed column block by column
/// block in parallel; each block sums its rows in order.
fn column_sums<const K: usize>(n: usize, h: usize, f: impl Fn(usize, usize, &mut [[f64; K]]) + Sync) -> Vec<[f64; K]> {
    let blocks: Vec<Vec<[f64; K]>> = (0..h.div_ceil(COLUMNS))
        .into_par_iter()
        .map(|blk| {
            let c0 = blk * COLUMNS;
            let mut acc = vec![[0.0; K]; COLUMNS.min(h - c0)];
            for r in 0..n {
                f(r, c0, &mut acc);
            }
            acc
        })
        .collect();
    blocks.concat()
}

impl CustomOp3 for ReluNorm {
    fn name(&self) -> &'static str {
        "relu-batch-norm"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (n, h) = rows_cols(l1, "the pre-activation")?;
        let (z, b, gb) = (f32_slice(s1, l1, "z")?, f32_slice(s2, l2, "the bias")?, f32_slice(s3, l3, "[γ; β]")?);
        if b.len() != h || gb.len() != 2 * h || n < 2 {
            bail!("relu-batch-norm: {n} rows of {h} units, {} biases, {} scale and shift values", b.len(), gb.len());
        }
        let sums = column_sums::<2>(n, h, |r, c0, acc| {
            let row = &z[r * h + c0..r * h + c0 + acc.len()];
            for ((s, &v), &bj) in acc.iter_mut().zip(row).zip(&b[c0..]) {
                let a = f64::from((v + bj).max(0.0));
                s[0] += a;
                s[1] += a * a;
            }
        });
        let nf = n as f64;
        let mut stats = BatchStats::default();
        for [s, q] in sums {
            let mean = s / nf;
            let var = (q / nf - mean * mean).max(0.0);
            stats.mean.push(mean as f32);
            stats.var.push(var as f32);
            stats.inv_std.push((1.0 / (var + self.eps).sqrt()) as f32);
        }
        let (gamma, beta) = gb.split_at(h);
        let scale: Vec<f32> = gamma.iter().zip(&stats.inv_std).map(|(g, s)| g * s).collect();
        let mut y = vec![0f32; n * h];
        y.par_chunks_mut(ROWS * h).zip(z.par_chunks(ROWS * h)).for_each(|(y, z)| {
            for (y, z) in y.chunks_exact_mut(h).zip(z.chunks_exact(h)) {
                for j in 0..h {
                    y[j] = ((z[j] + b[j]).max(0.0) - stats.mean[j]) * scale[j] + beta[j];
                }
            }
        });
        *self.stats.lock().map_err(poisoned)? = stats;
        Ok((CpuStorage::F32(y), Shape::from((n, h))))
    }
}

impl CustomOp2 for ReluNormGrad {
    fn name(&self) -> &'static str {
        "relu-batch-norm-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (n, h) = rows_cols(l1, "the output gradient")?;
        let (dy, z) = (f32_slice(s1, l1, "dy")?, f32_slice(s2, l2, "z")?);
        let BatchStats { mean, inv_std, .. } = &self.stats;
        let (b, gamma) = (&self.bias, &self.gamma);
        if z.len() != n * h || b.len() != h || gamma.len() != h || mean.len() != h {
            bail!("relu-batch-norm-grad: the gradient, pre-activation and statistics disagree in size");
        }
        // Σ dy and Σ dy · x̂ per unit: dβ and dγ.
        let sums = column_sums::<2>(n, h, |r, c0, acc| {
            let k = acc.len();
            let (dy, z) = (&dy[r * h + c0..r * h + c0 + k], &z[r * h + c0..r * h + c0 + k]);
            for j in 0..k {
                let c = c0 + j;
                let xhat = ((z[j] + b[c]).max(0.0) - mean[c]) * inv_std[c];
                acc[j][0] += f64::from(dy[j]);
                acc[j][1] += f64::from(dy[j] * xhat);
            }
        });
        let dbeta: Vec<f32> = sums.iter().map(|s| s[0] as f32).collect();
        let dgamma: Vec<f32> = sums.iter().map(|s| s[1] as f32).collect();
        let nf = n as f32;
        let k: Vec<f32> = gamma.iter().zip(inv_std).map(|(g, s)| g * s / nf).collect();
        let mut out = vec![0f32; (n + 3) * h];
        let (dz, tail) = out.split_at_mut(n * h);
        // dz = γ σ⁻¹ / n · (n dy − dβ − x̂ dγ), where a > 0; and the bias's share, per row block.
        let partial: Vec<Vec<f64>> = dz
            .par_chunks_mut(ROWS * h)
            .zip(dy.par_chunks(ROWS * h))
            .zip(z.par_chunks(ROWS * h))
            .map(|((dz, dy), z)| {
                let mut db = vec![0f64; h];
                for ((dz, dy), z) in dz.chunks_exact_mut(h).zip(dy.chunks_exact(h)).zip(z.chunks_exact(h)) {
                    for j in 0..h {
                        let pre = z[j] + b[j];
                        let xhat = (pre.max(0.0) - mean[j]) * inv_std[j];
                        let g = k[j] * (nf * dy[j] - dbeta[j] - xhat * dgamma[j]);
                        dz[j] = if pre > 0.0 { g } else { 0.0 };
                    }
                    for (s, &d) in db.iter_mut().zip(dz.iter()) {
                        *s += f64::from(d);
                    }
                }
                db
            })
            .collect();
        let (db, rest) = tail.split_at_mut(h);
        // The row blocks' sums are added in order, in f64, and rounded once.
        let mut exact = vec![0f64; h];
        for p in &partial {
            for (s, v) in exact.iter_mut().zip(p) {
                *s += v;
            }
        }
        for (d, e) in db.iter_mut().zip(&exact) {
            *d = *e as f32;
        }
        rest[..h].copy_from_slice(&dgamma);
        rest[h..].copy_from_slice(&dbeta);
        Ok((CpuStorage::F32(out), Shape::from((n + 3, h))))
    }
}

impl InplaceOp1 for RunningUpdate {
    fn name(&self) -> &'static str {
        "batch-norm-running-update"
    }

    fn cpu_fwd(&self, s: &mut CpuStorage, l: &Layout) -> candle_core::Result<()> {
        let CpuStorage::F32(v) = s else { bail!("batch-norm-running-update: f32 only") };
        let Some((a, b)) = l.contiguous_offsets() else { bail!("batch-norm-running-update: not contiguous") };
        let v = &mut v[a..b];
        if v.len() != self.batch.len() {
            bail!("batch-norm-running-update: {} running values, {} batch values", v.len(), self.batch.len());
        }
        let m = self.momentum;
        for (r, x) in v.iter_mut().zip(&self.batch) {
            *r = *r * (1.0 - m) + x * m;
        }
        Ok(())
    }
}

/// The gradients of one block: of its pre-activation, bias, scale γ and shift β.
pub(crate) struct BlockGradients {
    pub dz: Tensor,
    pub bias: Tensor,
    pub gamma: Tensor,
    pub beta: Tensor,
}

fn poisoned<T>(_: T) -> candle_core::Error {
    candle_core::Error::Msg("relu-batch-norm: a thread panicked holding the statistics".into())
}

/// `norm(max(z + bias, 0))` with batch statistics (`z` is `[rows, units]`), and the
/// statistics the backward pass needs; updates the norm's running mean and (unbiased)
/// variance as candle-nn's and PyTorch's training mode do.
pub(crate) fn forward(z: &Tensor, bias: &Tensor, norm: &BatchNorm) -> candle_core::Result<(Tensor, BatchStats)> {
    let Some((gamma, beta)) = norm.weight_and_bias() else { bail!("relu-batch-norm: the norm has no scale and shift") };
    let gb = Tensor::stack(&[gamma, beta], 0)?;
    let op = ReluNorm { eps: norm.eps(), stats: Mutex::new(BatchStats::default()) };
    let y = z.apply_op3_no_bwd(bias, &gb, &op)?;
    let stats = op.stats.into_inner().map_err(poisoned)?;
    let n = z.dim(0)? as f32;
    let m = norm.momentum() as f32;
    let unbiased = stats.var.iter().map(|v| v * n / (n - 1.0)).collect();
    norm.running_mean().inplace_op1(&RunningUpdate { batch: stats.mean.clone(), momentum: m })?;
    norm.running_var().inplace_op1(&RunningUpdate { batch: unbiased, momentum: m })?;
    Ok((y, stats))
}

/// The gradients of a block from the gradient `dy` of its output, its pre-activation `z`
/// and the statistics [`forward`] returned.
pub(crate) fn backward(
    dy: &Tensor,
    z: &Tensor,
    bias: &Tensor,
    norm: &BatchNorm,
    stats: &BatchStats,
) -> candle_core::Result<BlockGradients> {
    let Some((gamma, _)) = norm.weight_and_bias() else { bail!("relu-batch-norm: the norm has no scale and shift") };
    let n = z.dim(0)?;
    let op = ReluNormGrad { bias: bias.to_vec1()?, gamma: gamma.to_vec1()?, stats: stats.clone() };
    let packed = dy.contiguous()?.apply_op2_no_bwd(&z.contiguous()?, &op)?;
    Ok(BlockGradients {
        dz: packed.narrow(0, 0, n)?,
        bias: packed.get(n)?,
        gamma: packed.get(n + 1)?,
        beta: packed.get(n + 2)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device, ModuleT, Var};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random(rng: &mut ChaCha8Rng, shape: (usize, usize), lo: f32, hi: f32) -> Tensor {
        let v = (0..shape.0 * shape.1).map(|_| rng.random_range(lo..hi)).collect();
        Tensor::from_vec(v, shape, &Device::Cpu).unwrap()
    }

    fn close(a: &Tensor, b: &Tensor, tol: f32) {
        let (a, b) =
            (a.flatten_all().unwrap().to_vec1::<f32>().unwrap(), b.flatten_all().unwrap().to_vec1::<f32>().unwrap());
        assert_eq!(a.len(), b.len());
        let scale = b.iter().fold(0f32, |m, v| m.max(v.abs())).max(1e-6);
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            assert!((x - y).abs() <= tol * scale, "element {i}: {x} against {y} (scale {scale})");
        }
    }

    /// The fused op gives candle-nn's outputs, gradients and running statistics: a known
    /// answer from the unfused ops (bias add, ReLU, `BatchNorm::forward_train`).
    #[test]
    fn matches_the_unfused_ops() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (n, h) = (37, 300); // not multiples of the block sizes
        let dev = Device::Cpu;
        let z = Var::from_tensor(&random(&mut rng, (n, h), -2.0, 3.0)).unwrap();
        let bias = Var::from_tensor(&random(&mut rng, (1, h), -0.5, 0.5).reshape(h).unwrap()).unwrap();
        let gamma = Var::from_tensor(&random(&mut rng, (1, h), 0.5, 1.5).reshape(h).unwrap()).unwrap();
        let beta = Var::from_tensor(&random(&mut rng, (1, h), -0.5, 0.5).reshape(h).unwrap()).unwrap();
        let weight = random(&mut rng, (n, h), -1.0, 1.0);
        let norm = |g: &Var, b: &Var| {
            BatchNorm::new_with_momentum(
                h,
                Tensor::zeros(h, DType::F32, &dev).unwrap(),
                Tensor::ones(h, DType::F32, &dev).unwrap(),
                g.as_tensor().clone(),
                b.as_tensor().clone(),
                1e-5,
                0.1,
            )
            .unwrap()
        };
        let (fused_norm, plain_norm) = (norm(&gamma, &beta), norm(&gamma, &beta));

        let (fused, stats) = forward(z.as_tensor(), bias.as_tensor(), &fused_norm).unwrap();
        let plain = plain_norm
            .forward_t(&z.as_tensor().broadcast_add(bias.as_tensor()).unwrap().relu().unwrap(), true)
            .unwrap();
        close(&fused, &plain, 1e-5);
        close(fused_norm.running_mean(), plain_norm.running_mean(), 1e-6);
        close(fused_norm.running_var(), plain_norm.running_var(), 1e-6);

        // The loss Σ y ⊙ weight: its gradient in y is the weight.
        let g = backward(&weight, z.as_tensor(), bias.as_tensor(), &fused_norm, &stats).unwrap();
        let gp = (&plain * &weight).unwrap().sum_all().unwrap().backward().unwrap();
        for (got, v) in [(&g.dz, &z), (&g.bias, &bias), (&g.gamma, &gamma), (&g.beta, &beta)] {
            close(got, gp.get(v.as_tensor()).unwrap(), 1e-4);
        }
    }

    /// Rayon's thread count changes how the work is split, never a bit of the result.
    #[test]
    fn the_same_bits_on_one_thread_or_many() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (n, h) = (64, 520);
        let z = random(&mut rng, (n, h), -1.0, 1.0);
        let bias = random(&mut rng, (1, h), -0.5, 0.5).reshape(h).unwrap();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let dev = Device::Cpu;
                let norm = BatchNorm::new_with_momentum(
                    h,
                    Tensor::zeros(h, DType::F32, &dev).unwrap(),
                    Tensor::ones(h, DType::F32, &dev).unwrap(),
                    Tensor::ones(h, DType::F32, &dev).unwrap(),
                    Tensor::zeros(h, DType::F32, &dev).unwrap(),
                    1e-5,
                    0.1,
                )
                .unwrap();
                let (y, stats) = forward(&z, &bias, &norm).unwrap();
                let g = backward(&(&y * 2.0).unwrap(), &z, &bias, &norm, &stats).unwrap();
                let flat = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
                (flat(&y), flat(&g.dz), flat(&g.bias), flat(&g.gamma), flat(norm.running_var()))
            })
        };
        assert_eq!(run(1), run(3));
    }
}
