//! The training loss of a batch and its gradient in every trainable variable, by the chain
//! rule written out layer by layer. candle's autograd adds every gradient into a fresh zero
//! tensor of its variable's size, and reaches a linear layer's weight through a transposed
//! view, so each 2048 × 2048 weight cost an allocation, a zero fill and a strided
//! single-threaded add per step. Here a weight's gradient is one matrix product written in
//! the weight's own layout, and each block's bias, ReLU and BatchNorm are the fused passes of
//! [`super::relu_norm`].

use candle_core::backprop::GradStore;
use candle_core::{Module, Tensor};

use super::Mlp;
use super::relu_norm;
use crate::error::{LearnError, Result};

impl Mlp {
    /// The trainer's loss on a batch, `Σ w ⊙ (f(x) − y)² / max(Σ w, 1)` with `f` in training
    /// mode (batch statistics; the running ones are updated, as [`Mlp::forward`] does), and
    /// its gradient in every trainable variable. `x` is `[rows, n_inputs]`; `y` and `w` are
    /// row-major `[rows, n_outputs]`.
    pub fn loss_and_gradients(&self, x: &Tensor, y: &[f32], w: &[f32]) -> Result<(f32, GradStore)> {
        let rows = x.dim(0)?;
        let no = self.n_outputs();
        if y.len() != rows * no || w.len() != rows * no {
            return Err(LearnError::Data(format!(
                "{rows} rows need {} targets and weights, got {} and {}",
                rows * no,
                y.len(),
                w.len()
            )));
        }
        let bias_of = |l: &candle_nn::Linear| {
            l.bias().cloned().ok_or_else(|| LearnError::Data("a linear layer lacks its bias".into()))
        };
        // Forward, keeping each block's input, pre-activation and batch statistics.
        let mut kept = Vec::with_capacity(self.blocks.len());
        let mut h = x.clone();
        for b in &self.blocks {
            let z = h.matmul(&b.linear.weight().t()?)?;
            let (next, stats) = relu_norm::forward(&z, &bias_of(&b.linear)?, &b.norm)?;
            kept.push((std::mem::replace(&mut h, next), z, stats));
        }
        let out = self.out.forward(&h)?.flatten_all()?.to_vec1::<f32>()?;

        let weight = w.iter().sum::<f32>().max(1.0);
        let mut loss = 0.0f64;
        let mut d_out = Vec::with_capacity(out.len());
        for ((o, t), m) in out.iter().zip(y).zip(w) {
            let e = o - t;
            loss += f64::from(m * e * e);
            d_out.push(2.0 * m * e / weight);
        }
        let loss = (loss / f64::from(weight)) as f32;

        // Backward, from the output layer down.
        let mut grads = GradStore::default();
        let d_out = Tensor::from_vec(d_out, (rows, no), x.device())?;
        grads.insert(self.out.weight(), d_out.t()?.matmul(&h)?);
        grads.insert(&bias_of(&self.out)?, d_out.sum(0)?);
        let mut dh = d_out.matmul(self.out.weight())?;
        for (i, (b, (input, z, stats))) in self.blocks.iter().zip(&kept).enumerate().rev() {
            let bias = bias_of(&b.linear)?;
            let g = relu_norm::backward(&dh, z, &bias, &b.norm, stats)?;
            grads.insert(b.linear.weight(), g.dz.t()?.matmul(input)?);
            if i > 0 {
                dh = g.dz.matmul(b.linear.weight())?;
            }
            grads.insert(&bias, g.bias);
            if let Some((gamma, beta)) = b.norm.weight_and_bias() {
                grads.insert(gamma, g.gamma);
                grads.insert(beta, g.beta);
            }
        }
        Ok((loss, grads))
    }
}

#[cfg(test)]
mod tests {
    use candle_core::Device;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::mlp::MlpConfig;

    /// Known answer: the loss and gradients candle's autograd takes of the unfused training
    /// forward pass (candle-nn's `BatchNorm`), with some outputs masked out; and the same
    /// running statistics afterwards.
    #[test]
    fn gradients_match_candle_autograd() {
        let config = MlpConfig { hidden: vec![40, 33, 20], seed: 4, ..MlpConfig::default() };
        let (rows, ni, no) = (19, 6, 9);
        let net = Mlp::new(&config, ni, no).unwrap();
        let reference = net.deep_copy().unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let mut draw = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-1.5f32..1.5)).collect() };
        let (x, y) = (draw(rows * ni), draw(rows * no));
        let w: Vec<f32> = (0..rows * no).map(|i| if i % 7 == 3 { 0.0 } else { 1.0 }).collect();
        let dev = Device::Cpu;
        let xt = Tensor::from_slice(&x, (rows, ni), &dev).unwrap();

        let (loss, grads) = net.loss_and_gradients(&xt, &y, &w).unwrap();

        let weight = w.iter().sum::<f32>().max(1.0);
        let (yt, wt) =
            (Tensor::from_slice(&y, (rows, no), &dev).unwrap(), Tensor::from_slice(&w, (rows, no), &dev).unwrap());
        let ref_loss = ((reference.forward(&xt, true).unwrap() - yt).unwrap().sqr().unwrap() * wt)
            .unwrap()
            .sum_all()
            .unwrap()
            .affine(1.0 / f64::from(weight), 0.0)
            .unwrap();
        let ref_grads = ref_loss.backward().unwrap();
        let ref_loss = ref_loss.to_scalar::<f32>().unwrap();
        assert!((loss - ref_loss).abs() <= 1e-5 * ref_loss.abs(), "loss {loss} against {ref_loss}");

        let flat = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let (vars, ref_vars) = (net.trainable(), reference.trainable());
        assert_eq!(vars.len(), 4 * config.hidden.len() + 2);
        for (i, (v, r)) in vars.iter().zip(&ref_vars).enumerate() {
            let got = flat(grads.get(v.as_tensor()).unwrap_or_else(|| panic!("no gradient for variable {i}")));
            let want = flat(ref_grads.get(r.as_tensor()).unwrap());
            let scale = want.iter().fold(0f32, |m, v| m.max(v.abs())).max(1e-6);
            for (a, b) in got.iter().zip(&want) {
                assert!((a - b).abs() <= 2e-4 * scale, "variable {i}: {a} against {b} (scale {scale})");
            }
        }
        for ((name, a), (_, b)) in net.tensors().into_iter().zip(reference.tensors()) {
            if name.contains("running") {
                for (a, b) in flat(&a).iter().zip(flat(&b)) {
                    assert!((a - b).abs() <= 1e-5 * b.abs().max(1.0), "{name}: {a} against {b}");
                }
            }
        }
    }
}
