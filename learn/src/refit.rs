//! Adapting an MLP to a new donning by changing its weights, from a short labeled take.
//! Where [`crate::calibrate::fit_input_affine`] can only rescale each cell, these can also
//! change what a pattern of cells means, which is what a sheet that now sits a few degrees
//! round and a few mm along the limb needs:
//! * [`refit_output_layer`]: the output layer refitted in closed form on the last hidden
//!   block's features, with a ridge toward the trained layer chosen on the held-out rows;
//! * [`fine_tune`]: every weight trained further on the take (Adam, full batch, BatchNorm's
//!   statistics frozen), pulled toward the trained weights and stopped at the best held-out
//!   error.
//!
//! Each chooses its setting (the ridge, the number of steps) on the held-out rows, then fits
//! again with it on the whole take; both keep the trained network when nothing they try
//! does better on the held-out rows.

use candle_core::{Device, Tensor};
use candle_nn::optim::{AdamW, Optimizer, ParamsAdamW};
use faer::Mat;
use faer::linalg::solvers::SolveLstsq;

use crate::dataset::Dataset;
use crate::error::{LearnError, Result};
use crate::trained::TrainedMlp;

/// A network refitted on a calibration take.
#[derive(Debug)]
pub struct WeightRefit {
    /// The refitted model (the trained one's copy when nothing did better).
    pub model: TrainedMlp,
    /// Marker-coordinate RMS error on the held-out rows, mm: of the trained model, and of
    /// the refit the setting was chosen by (the returned model has seen those rows too).
    pub held_out_rms_mm: [f64; 2],
    /// The ridge chosen (output layer) or the pull used (fine-tuning).
    pub ridge: f64,
    /// Gradient steps of the returned model (0 for the closed form).
    pub steps: usize,
}

/// Ridge penalties tried for the output layer, relative to the mean diagonal of `HᵀH`.
const OUTPUT_RIDGES: [f64; 6] = [1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0];

/// The normal equations of the output layer's correction on `set`: `[H 1]ᵀ[H 1]` and
/// `[H 1]ᵀ E`, with `H` the last hidden block's features and `E` the standardized residuals
/// (zero for a filled marker's coordinates: the labeler's guess is not a measurement).
fn output_normal_equations(m: &TrainedMlp, set: &Dataset) -> Result<(Mat<f64>, Mat<f64>)> {
    let (n, d, o) = (set.len(), set.n_inputs, set.n_outputs());
    let z = Tensor::from_vec(m.inputs.applied(&set.inputs), (n, d), &Device::Cpu)?;
    let h = m.net.features(&z)?;
    let w = h.dims2()?.1;
    let hv = h.flatten_all()?.to_vec1::<f32>()?;
    let y0 = m.net.forward(&z, false)?.flatten_all()?.to_vec1::<f32>()?;
    let t = m.targets.applied(&set.targets);
    let ha = Mat::<f64>::from_fn(n, w + 1, |r, j| if j < w { f64::from(hv[r * w + j]) } else { 1.0 });
    let e = Mat::<f64>::from_fn(n, o, |r, k| {
        if set.observed[r * set.n_markers + k / 3] { f64::from(t[r * o + k]) - f64::from(y0[r * o + k]) } else { 0.0 }
    });
    let ht = ha.transpose().to_owned();
    Ok((&ht * &ha, &ht * &e))
}

/// The output layer `W + ΔW`, `b + Δb` solving the normal equations under ridge `λ`
/// (relative to their mean diagonal); `None` if it is not finite.
fn corrected_output(m: &TrainedMlp, gram: &Mat<f64>, rhs: &Mat<f64>, ridge: f64) -> Result<Option<TrainedMlp>> {
    let (w, o) = (gram.nrows() - 1, rhs.ncols());
    let mean_diag = (0..=w).map(|i| gram[(i, i)]).sum::<f64>() / (w + 1) as f64;
    let mut a = gram.clone();
    for i in 0..=w {
        a[(i, i)] += ridge * mean_diag.max(1e-12);
    }
    let delta = a.col_piv_qr().solve_lstsq(rhs);
    let layers = m.net.affine_layers()?;
    let out = layers.last().ok_or_else(|| LearnError::Data("the network has no output layer".into()))?;
    let weight: Vec<f32> = (0..o * w).map(|i| (f64::from(out.weight[i]) + delta[(i % w, i / w)]) as f32).collect();
    let bias: Vec<f32> = (0..o).map(|k| (f64::from(out.bias[k]) + delta[(w, k)]) as f32).collect();
    if weight.iter().chain(&bias).any(|v| !v.is_finite()) {
        return Ok(None);
    }
    Ok(Some(with_net(m, m.net.with_output_layer(weight, bias)?)))
}

/// Refits the output layer `y = W h + b` of `m`: the least squares over `(ΔW, Δb)` of the
/// standardized residuals with ridge `λ` toward the trained layer. `λ` is chosen on
/// `held_out` from a grid (no change is a candidate too), and the layer is then solved
/// again with it on `fit` and `held_out` together, so the whole take informs it.
/// `held_out_rms_mm[1]` is the chosen fit's held-out error, before that last solve.
pub fn refit_output_layer(m: &TrainedMlp, fit: &Dataset, held_out: &Dataset) -> Result<WeightRefit> {
    check(m, fit, held_out)?;
    let (gram, rhs) = output_normal_equations(m, fit)?;
    let before = rms_mm(m, held_out)?;
    let mut best: Option<(f64, f64)> = None;
    for ridge in OUTPUT_RIDGES {
        let Some(trial) = corrected_output(m, &gram, &rhs, ridge)? else { continue };
        let err = rms_mm(&trial, held_out)?;
        if err < best.map_or(before, |b| b.0) {
            best = Some((err, ridge));
        }
    }
    let Some((err, ridge)) = best else {
        return Ok(WeightRefit {
            model: with_net(m, m.net.deep_copy()?),
            held_out_rms_mm: [before, before],
            ridge: 0.0,
            steps: 0,
        });
    };
    let (gram_h, rhs_h) = output_normal_equations(m, held_out)?;
    let all = corrected_output(m, &(&gram + &gram_h), &(&rhs + &rhs_h), ridge)?;
    let model = match all {
        Some(model) => model,
        None => corrected_output(m, &gram, &rhs, ridge)?
            .ok_or_else(|| LearnError::Linalg("the output layer's refit is not finite".into()))?,
    };
    Ok(WeightRefit { model, held_out_rms_mm: [before, err], ridge, steps: 0 })
}

/// The output layer of `m` refitted on all of `set` at a given `ridge` (relative to the
/// normal equations' mean diagonal), with nothing held out: what [`refit_output_layer`]
/// does once it has chosen the ridge. `None` if the solve is not finite.
pub fn output_layer_at(m: &TrainedMlp, set: &Dataset, ridge: f64) -> Result<Option<TrainedMlp>> {
    let (gram, rhs) = output_normal_equations(m, set)?;
    corrected_output(m, &gram, &rhs, ridge)
}

/// Fine-tuning's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FineTune {
    /// Adam's step size.
    pub lr: f64,
    /// The pull toward the trained weights: this times the mean squared change of every
    /// parameter is added to the loss (L2-SP).
    pub pull: f64,
    /// Most gradient steps.
    pub max_steps: usize,
    /// Steps between held-out checks.
    pub check_every: usize,
    /// Held-out checks without improvement before stopping.
    pub patience: usize,
}

impl Default for FineTune {
    /// The paper's step size (1e-4) and a pull that a change of 0.03 per weight costs as
    /// much as 0.1 % of the targets' variance: the held-out stop is the main brake.
    fn default() -> Self {
        FineTune { lr: 1e-4, pull: 1.0, max_steps: 1500, check_every: 10, patience: 15 }
    }
}

/// Full-batch Adam on a copy of a network, pulled toward the weights it started from.
struct Tuning {
    net: crate::mlp::Mlp,
    vars: Vec<candle_core::Var>,
    start: Vec<Tensor>,
    n_params: usize,
    opt: AdamW,
    z: Tensor,
    t: Tensor,
    mask: Tensor,
    weight_sum: f64,
    pull: f64,
}

impl Tuning {
    fn new(m: &TrainedMlp, set: &Dataset, settings: FineTune) -> Result<Tuning> {
        let (n, d, o) = (set.len(), set.n_inputs, set.n_outputs());
        let dev = Device::Cpu;
        let z = Tensor::from_vec(m.inputs.applied(&set.inputs), (n, d), &dev)?;
        let t = Tensor::from_vec(m.targets.applied(&set.targets), (n, o), &dev)?;
        let mask: Vec<f32> = set.observed.iter().flat_map(|&v| [f32::from(u8::from(v)); 3]).collect();
        let weight_sum = mask.iter().map(|&v| f64::from(v)).sum::<f64>().max(1.0);
        let mask = Tensor::from_vec(mask, (n, o), &dev)?;
        let net = m.net.deep_copy()?;
        let vars = net.trainable();
        let start = vars.iter().map(|v| v.as_tensor().detach().copy()).collect::<candle_core::Result<Vec<_>>>()?;
        let n_params = vars.iter().map(|v| v.elem_count()).sum();
        let params = ParamsAdamW { lr: settings.lr, weight_decay: 0.0, ..ParamsAdamW::default() };
        let opt = AdamW::new(vars.clone(), params)?;
        Ok(Tuning { net, vars, start, n_params, opt, z, t, mask, weight_sum, pull: settings.pull })
    }

    fn step(&mut self) -> Result<()> {
        let y = self.net.forward(&self.z, false)?;
        let fit_loss = ((y - &self.t)?.sqr()? * &self.mask)?.sum_all()?.affine(1.0 / self.weight_sum, 0.0)?;
        let mut change = Tensor::zeros((), candle_core::DType::F32, &Device::Cpu)?;
        for (v, s) in self.vars.iter().zip(&self.start) {
            change = (change + (v.as_tensor() - s)?.sqr()?.sum_all()?)?;
        }
        let loss = (fit_loss + change.affine(self.pull / self.n_params.max(1) as f64, 0.0)?)?;
        self.opt.backward_step(&loss)?;
        Ok(())
    }
}

/// Trains every weight of a copy of `m` further (full batch, BatchNorm in inference mode so
/// its statistics stay the training sessions'), with `settings.pull` toward the trained
/// weights. The number of steps is chosen on `held_out`: the check with the lowest error,
/// stopping after `settings.patience` checks without one. The copy is then trained that
/// many steps anew on `fit` and `held_out` together. No steps (nothing did better on the
/// held-out rows) leaves the trained network. `held_out_rms_mm[1]` is the chosen check's.
pub fn fine_tune(m: &TrainedMlp, fit: &Dataset, held_out: &Dataset, settings: FineTune) -> Result<WeightRefit> {
    check(m, fit, held_out)?;
    if !(settings.lr > 0.0 && settings.pull >= 0.0 && settings.check_every > 0) {
        return Err(LearnError::Setting(format!("fine-tuning settings {settings:?} are not usable")));
    }
    let mut tuning = Tuning::new(m, fit, settings)?;
    let before = rms_mm(m, held_out)?;
    let (mut best, mut best_steps) = (before, 0);
    let (mut since, mut steps) = (0, 0);
    while steps < settings.max_steps && since < settings.patience {
        for _ in 0..settings.check_every {
            tuning.step()?;
            steps += 1;
        }
        let err = rms_with(&tuning.net, m, held_out)?;
        if err < best {
            (best, best_steps, since) = (err, steps, 0);
        } else {
            since += 1;
        }
    }
    if best_steps == 0 {
        return Ok(WeightRefit {
            model: with_net(m, m.net.deep_copy()?),
            held_out_rms_mm: [before, before],
            ridge: settings.pull,
            steps,
        });
    }
    let mut all = Tuning::new(m, &fit.joined(held_out)?, settings)?;
    for _ in 0..best_steps {
        all.step()?;
    }
    Ok(WeightRefit {
        model: with_net(m, all.net),
        held_out_rms_mm: [before, best],
        ridge: settings.pull,
        steps: best_steps,
    })
}

/// `m`'s scalings and epoch around another network, predicting in `m`'s precision.
fn with_net(m: &TrainedMlp, net: crate::mlp::Mlp) -> TrainedMlp {
    TrainedMlp::new(net, m.inputs.clone(), m.targets.clone(), m.best_epoch)
}

fn check(m: &TrainedMlp, fit: &Dataset, held_out: &Dataset) -> Result<()> {
    crate::calibrate::check_rows(m.net.n_inputs(), m.net.n_outputs(), fit, held_out)
}

/// Root mean square of every marker coordinate's error of `m`, mm (in f32).
fn rms_mm(m: &TrainedMlp, set: &Dataset) -> Result<f64> {
    rms_with(&m.net, m, set)
}

/// The same for `net` with `m`'s scalings.
fn rms_with(net: &crate::mlp::Mlp, m: &TrainedMlp, set: &Dataset) -> Result<f64> {
    let mut p = net.predict_standardized(&m.inputs.applied(&set.inputs))?;
    m.targets.invert(&mut p);
    let sq: f64 = p.iter().zip(&set.targets).map(|(a, b)| (f64::from(*a) - f64::from(*b)).powi(2)).sum();
    Ok((sq / p.len().max(1) as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mlp::{MlpConfig, MlpTrainer};

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    /// Rows of a smooth map from 6 cells to 3 markers; `mix` turns how the cells combine
    /// (a donning that puts other cells over the bend).
    fn rows(n: usize, mix: f64, seed: &mut u64) -> Dataset {
        let mut set = Dataset::new(6, 3);
        for _ in 0..n {
            let x: Vec<f64> = (0..6).map(|_| lcg(seed)).collect();
            let a = (1.0 - mix) * x[0] + mix * x[1];
            let b = (1.0 - mix) * x[2] + mix * x[3];
            let targets = [
                [(10.0 * a) as f32, (5.0 * b) as f32, (3.0 * (a * b)) as f32],
                [(4.0 * x[4]) as f32, (8.0 * a.tanh()) as f32, (2.0 * b) as f32],
                [(6.0 * x[5]) as f32, (3.0 * a) as f32, (5.0 * (b * b)) as f32],
            ];
            let inputs: Vec<f32> = x.iter().map(|&v| (20.0 + 2.0 * v) as f32).collect();
            set.push(0, 0, &inputs, &targets, &[true; 3]).unwrap();
        }
        set
    }

    fn trained() -> TrainedMlp {
        let mut seed = 3u64;
        let (train, val) = (rows(1200, 0.0, &mut seed), rows(300, 0.0, &mut seed));
        let config =
            MlpConfig { hidden: vec![64, 64], max_epochs: 120, patience: 30, batch_size: 64, ..MlpConfig::default() };
        let mut trainer = MlpTrainer::new(&train, &val, config).unwrap();
        while !trainer.done() {
            trainer.run_epoch().unwrap();
        }
        trainer.finish().unwrap()
    }

    /// A network trained on one mixing, calibrated on 120 rows of another: both refits get
    /// back most of what the change cost on rows neither saw, and neither touches the
    /// trained network.
    #[test]
    fn refits_recover_most_of_a_changed_mapping() {
        let m = trained();
        let mut seed = 11u64;
        let (fit, held, test) = (rows(90, 0.25, &mut seed), rows(30, 0.25, &mut seed), rows(400, 0.25, &mut seed));
        let before = rms_mm(&m, &test).unwrap();
        let in_session = rms_mm(&m, &rows(400, 0.0, &mut seed)).unwrap();
        assert!(before > 2.0 * in_session, "the change must cost something: {before} vs {in_session}");
        let snapshot = m.net.snapshot().unwrap();
        for (name, r) in [
            ("output layer", refit_output_layer(&m, &fit, &held).unwrap()),
            ("fine-tune", fine_tune(&m, &fit, &held, FineTune { lr: 1e-3, ..FineTune::default() }).unwrap()),
        ] {
            let after = rms_mm(&r.model, &test).unwrap();
            assert!(r.held_out_rms_mm[1] < r.held_out_rms_mm[0], "{name}: {:?}", r.held_out_rms_mm);
            assert!(
                after - in_session < 0.6 * (before - in_session),
                "{name}: {after} against {before} ({in_session} in session)"
            );
        }
        let now = m.net.snapshot().unwrap();
        for (k, t) in &snapshot {
            let same = (t - &now[k]).unwrap().abs().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap();
            assert_eq!(same, 0.0, "{k} changed in the trained network");
        }
    }

    /// On rows of the training mapping there is nothing to gain: the refits keep a network
    /// no worse on the held-out rows.
    #[test]
    fn refits_never_make_the_held_out_rows_worse() {
        let m = trained();
        let mut seed = 21u64;
        let (fit, held) = (rows(60, 0.0, &mut seed), rows(20, 0.0, &mut seed));
        let a = refit_output_layer(&m, &fit, &held).unwrap();
        let b = fine_tune(&m, &fit, &held, FineTune::default()).unwrap();
        for r in [a, b] {
            assert!(r.held_out_rms_mm[1] <= r.held_out_rms_mm[0]);
        }
    }
}
