//! Adapting a trained model to a new donning of its sheet: a per-cell affine correction of
//! the model's standardized inputs, `z' = gain ⊙ z + offset`, folded into the model's input
//! standardization. A calibrated model predicts through the same path as before (live,
//! replay, eval), and its weights are not touched.
//!
//! Two ways to find the correction:
//! * from a rest take without mocap ([`rest_factors`], [`scaled_by`]): the baseline `C0`
//!   (eq. 7) re-estimated, the readings scaled by trained / new baseline, the sheet's
//!   common ratio (the default) or each cell's own;
//! * from a short labeled take ([`fit_input_affine`]): gain and offset per cell fitted to
//!   the take's markers through the frozen model (closed form for linear regression,
//!   gradient descent through the network for the MLP), pulled toward no correction by a
//!   ridge penalty and stopped on the take's last quarter.

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::optim::{AdamW, Optimizer, ParamsAdamW};
use faer::Mat;
use faer::linalg::solvers::SolveLstsq;
use serde::{Deserialize, Serialize};

use crate::dataset::Dataset;
use crate::error::{LearnError, Result};
use crate::standardize::Standardizer;
use crate::trained::Regressor;

/// A per-cell affine map of standardized inputs: `z' = gain ⊙ z + offset`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InputAffine {
    /// Per-cell gain.
    pub gain: Vec<f64>,
    /// Per-cell offset, in standard deviations of the training inputs.
    pub offset: Vec<f64>,
}

impl InputAffine {
    /// No correction for `d` cells.
    pub fn identity(d: usize) -> InputAffine {
        InputAffine { gain: vec![1.0; d], offset: vec![0.0; d] }
    }

    /// The standardization that applies `s` and then this correction:
    /// `(x − mean') / scale' = gain ⊙ (x − mean) / scale + offset`.
    pub fn fold(&self, s: &Standardizer) -> Result<Standardizer> {
        let d = s.dim();
        if self.gain.len() != d || self.offset.len() != d {
            return Err(LearnError::Data(format!(
                "a correction of {} cells for a model of {d} inputs",
                self.gain.len().max(self.offset.len())
            )));
        }
        let mut out = s.clone();
        for j in 0..d {
            let (g, b) = (self.gain[j], self.offset[j]);
            if !(g.is_finite() && g > 1e-6 && b.is_finite()) {
                return Err(LearnError::Data(format!("cell {j}: gain {g} and offset {b} are not a usable correction")));
            }
            let (m, sc) = (f64::from(s.mean[j]), f64::from(s.scale[j]));
            out.mean[j] = (m - b * sc / g) as f32;
            out.scale[j] = (sc / g) as f32;
        }
        Ok(out)
    }
}

/// How a rest calibration scales the readings.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RestScaling {
    /// Every cell by the median over the cells of `trained / new`: the sheet's common
    /// change (its pre-stretch), which a held rest measures; one cell's own ratio also
    /// holds the tissue's motion under it, which does not repeat from one rest to the next.
    Common,
    /// Each cell by its own `trained / new`.
    PerCell,
}

/// The per-cell factors `new / trained` a rest calibration applies to the standardization
/// (the readings are scaled by their inverse), refusing unusable rest readings.
pub fn rest_factors(trained_rest_pf: &[f64], new_rest_pf: &[f64], how: RestScaling) -> Result<Vec<f64>> {
    if trained_rest_pf.len() != new_rest_pf.len() {
        return Err(LearnError::Data(format!(
            "rest readings of {} and {} cells",
            trained_rest_pf.len(),
            new_rest_pf.len()
        )));
    }
    let mut k = Vec::with_capacity(new_rest_pf.len());
    for (j, (&t, &n)) in trained_rest_pf.iter().zip(new_rest_pf).enumerate() {
        if !(t.is_finite() && n.is_finite() && t > 0.0 && n > 0.0) {
            return Err(LearnError::Data(format!("cell {j}: rest capacitance {n} pF against {t} pF trained")));
        }
        k.push(n / t);
    }
    if how == RestScaling::Common {
        let common = median(&mut k.clone());
        k.iter_mut().for_each(|v| *v = common);
    }
    Ok(k)
}

/// The input standardization that first divides each cell's reading by `factors[j]` (from
/// [`rest_factors`]), then applies `s`: eq. 7's `C = C0 (A/A0)²` with `C0` re-estimated
/// for the new donning.
pub fn scaled_by(s: &Standardizer, factors: &[f64]) -> Result<Standardizer> {
    if factors.len() != s.dim() {
        return Err(LearnError::Data(format!("{} rest factors for a model of {} inputs", factors.len(), s.dim())));
    }
    let mut out = s.clone();
    for (j, &k) in factors.iter().enumerate() {
        out.mean[j] = (f64::from(s.mean[j]) * k) as f32;
        out.scale[j] = (f64::from(s.scale[j]) * k) as f32;
    }
    Ok(out)
}

/// Each cell's reading at the rest pose of `rows`: the per-cell median over the rows whose
/// markers (local positions, mm) lie nearest `rest_markers` on average, the nearest 2 %
/// and at least 5. `None` without rows.
pub fn rest_baseline(rows: &Dataset, rest_markers: &[[f64; 3]]) -> Option<Vec<f64>> {
    let (n, d, m) = (rows.len(), rows.n_inputs, rows.n_markers);
    if n == 0 || rest_markers.len() != m {
        return None;
    }
    let mut off: Vec<(f64, usize)> = (0..n)
        .map(|r| {
            let t = rows.target(r);
            let sum: f64 = (0..m)
                .map(|k| {
                    let p = &t[3 * k..3 * k + 3];
                    let q = rest_markers[k];
                    ((f64::from(p[0]) - q[0]).powi(2)
                        + (f64::from(p[1]) - q[1]).powi(2)
                        + (f64::from(p[2]) - q[2]).powi(2))
                    .sqrt()
                })
                .sum();
            (sum / m as f64, r)
        })
        .collect();
    off.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let keep = (n / 50).max(5).min(n);
    let chosen: Vec<usize> = off[..keep].iter().map(|x| x.1).collect();
    Some(
        (0..d)
            .map(|j| {
                let mut v: Vec<f64> = chosen.iter().map(|&r| f64::from(rows.input(r)[j])).collect();
                median(&mut v)
            })
            .collect(),
    )
}

/// The median of `v` (reordered); NaN when empty.
pub fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let k = v.len() / 2;
    if v.len() % 2 == 1 { v[k] } else { 0.5 * (v[k - 1] + v[k]) }
}

/// How a fitted correction did on the held-out rows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AffineFit {
    /// The correction.
    pub affine: InputAffine,
    /// Mean marker-coordinate RMS error on the held-out rows before and after, mm.
    pub held_out_rms_mm: [f64; 2],
    /// The ridge penalty chosen (linear) or used (MLP).
    pub ridge: f64,
    /// Gradient steps taken (0 for the closed form).
    pub steps: usize,
}

/// Fits a per-cell gain and offset of `model`'s standardized inputs to `fit`'s markers,
/// choosing or stopping on `held_out` (no correction when none does better there). Linear regression: the least-squares correction in
/// closed form, its ridge penalty chosen on `held_out`. MLP: Adam on gain and offset through
/// the frozen network (BatchNorm in inference mode), stopped at the best `held_out` error.
/// SVR is refused.
pub fn fit_input_affine(model: &Regressor, fit: &Dataset, held_out: &Dataset) -> Result<AffineFit> {
    let d = model.n_inputs();
    check_rows(d, model.n_outputs(), fit, held_out)?;
    match model {
        Regressor::Linear(m) => {
            let before = rms_mm(model, held_out)?;
            let scaling = m.inputs.clone();
            // No correction is a candidate too: a calibration never makes the held-out
            // rows worse than they were.
            let (mut after, mut affine, mut ridge) = (before, InputAffine::identity(d), 0.0);
            for penalty in [1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0] {
                let candidate = linear_affine(&m.weights, &m.intercept, &scaling, fit, penalty)?;
                // A penalty too weak for the take can turn a cell's gain over: not a reading
                // any sensor gives, so not a candidate.
                let Ok(folded) = candidate.fold(&scaling) else { continue };
                let mut trial = Regressor::Linear(m.clone());
                trial.set_input_scaling(folded)?;
                let e = rms_mm(&trial, held_out)?;
                if e < after {
                    (after, affine, ridge) = (e, candidate, penalty);
                }
            }
            Ok(AffineFit { affine, held_out_rms_mm: [before, after], ridge, steps: 0 })
        }
        Regressor::Mlp(m) => {
            let (affine, steps, [before, after]) = mlp_affine(m, fit, held_out)?;
            Ok(AffineFit { affine, held_out_rms_mm: [before, after], ridge: MLP_RIDGE, steps })
        }
        Regressor::Svr(_) => Err(LearnError::Setting(
            "calibration from a labeled take is for linear and MLP models; an SVR's kernel is not refitted".into(),
        )),
    }
}

/// Refuses calibration or held-out rows that are empty or not of a model of `d` inputs and
/// `o` outputs.
pub(crate) fn check_rows(d: usize, o: usize, fit: &Dataset, held_out: &Dataset) -> Result<()> {
    for (name, set) in [("calibration", fit), ("held-out", held_out)] {
        if set.n_inputs != d || set.n_outputs() != o {
            return Err(LearnError::Data(format!(
                "{name} rows have {} cells and {} outputs; the model has {d} and {o}",
                set.n_inputs,
                set.n_outputs()
            )));
        }
        if set.is_empty() {
            return Err(LearnError::Data(format!("no {name} rows")));
        }
    }
    Ok(())
}

/// Root mean square of every marker coordinate's error (all targets), mm.
fn rms_mm(model: &Regressor, set: &Dataset) -> Result<f64> {
    let p = model.predict(&set.inputs)?;
    let sq: f64 = p.iter().zip(&set.targets).map(|(a, b)| (f64::from(*a) - f64::from(*b)).powi(2)).sum();
    Ok((sq / p.len().max(1) as f64).sqrt())
}

/// Linear regression's correction: `ŷ = c + Wᵀ(g ⊙ z + β)` is linear in `(g, β)`, so the
/// least squares over `(δg = g − 1, β)` with ridge `λ` (relative to the mean diagonal) has
/// normal equations built from `G = W Wᵀ`: blocks `(ZᵀZ) ∘ G`, `(Zᵀ1) ∘ G` and `n G`.
fn linear_affine(w: &[f64], c: &[f64], s: &Standardizer, set: &Dataset, ridge: f64) -> Result<InputAffine> {
    let (n, d, o) = (set.len(), set.n_inputs, c.len());
    let z = s.applied(&set.inputs);
    let g = Mat::<f64>::from_fn(d, d, |i, j| (0..o).map(|k| w[i * o + k] * w[j * o + k]).sum());
    // E Wᵀ: each row's residual (uncorrected) projected on each cell's weights.
    let mut zz = Mat::<f64>::zeros(d, d);
    let mut zsum = vec![0.0; d];
    let mut rhs = Mat::<f64>::zeros(2 * d, 1);
    for r in 0..n {
        let zr: Vec<f64> = z[r * d..(r + 1) * d].iter().map(|&v| f64::from(v)).collect();
        let mut e = vec![0.0; o];
        for (k, ek) in e.iter_mut().enumerate() {
            let pred: f64 = c[k] + (0..d).map(|i| w[i * o + k] * zr[i]).sum::<f64>();
            *ek = f64::from(set.targets[r * o + k]) - pred;
        }
        for i in 0..d {
            let ew: f64 = (0..o).map(|k| e[k] * w[i * o + k]).sum();
            rhs[(i, 0)] += zr[i] * ew;
            rhs[(d + i, 0)] += ew;
            zsum[i] += zr[i];
            for j in 0..d {
                zz[(i, j)] += zr[i] * zr[j];
            }
        }
    }
    let mut a = Mat::<f64>::from_fn(2 * d, 2 * d, |i, j| {
        let (bi, bj, ii, jj) = (i / d, j / d, i % d, j % d);
        let gij = g[(ii, jj)];
        match (bi, bj) {
            (0, 0) => zz[(ii, jj)] * gij,
            (0, _) => zsum[ii] * gij,
            (_, 0) => zsum[jj] * gij,
            _ => n as f64 * gij,
        }
    });
    let mean_diag = (0..2 * d).map(|i| a[(i, i)]).sum::<f64>() / (2 * d).max(1) as f64;
    for i in 0..2 * d {
        a[(i, i)] += ridge * mean_diag.max(1e-12);
    }
    let x = a.col_piv_qr().solve_lstsq(&rhs);
    let gain: Vec<f64> = (0..d).map(|i| 1.0 + x[(i, 0)]).collect();
    let offset: Vec<f64> = (0..d).map(|i| x[(d + i, 0)]).collect();
    if gain.iter().chain(&offset).any(|v| !v.is_finite()) {
        return Err(LearnError::Linalg("the correction's least squares is not finite".into()));
    }
    Ok(InputAffine { gain, offset })
}

/// The MLP's ridge on `(ln g, β)`, per cell, against the mean squared standardized error.
const MLP_RIDGE: f64 = 1e-3;
/// Adam's step size on gain and offset.
const MLP_LR: f64 = 0.01;
/// Most gradient steps, and the steps between held-out checks.
const MLP_STEPS: usize = 600;
const MLP_CHECK: usize = 10;
/// Held-out checks without improvement before stopping.
const MLP_PATIENCE: usize = 10;

/// The MLP's correction, the steps taken, and the held-out RMS before and after (both in
/// f32, whatever precision the model predicts in).
fn mlp_affine(
    m: &crate::trained::TrainedMlp,
    fit: &Dataset,
    held_out: &Dataset,
) -> Result<(InputAffine, usize, [f64; 2])> {
    let (n, d, o) = (fit.len(), fit.n_inputs, fit.n_outputs());
    let dev = Device::Cpu;
    let z = Tensor::from_vec(m.inputs.applied(&fit.inputs), (n, d), &dev)?;
    let t = Tensor::from_vec(m.targets.applied(&fit.targets), (n, o), &dev)?;
    let zh = Tensor::from_vec(m.inputs.applied(&held_out.inputs), (held_out.len(), d), &dev)?;
    // Gains are scale factors, positive: fitted as their logarithms.
    let log_gain = Var::zeros((1, d), DType::F32, &dev)?;
    let offset = Var::zeros((1, d), DType::F32, &dev)?;
    let mut opt = AdamW::new(
        vec![log_gain.clone(), offset.clone()],
        ParamsAdamW { lr: MLP_LR, weight_decay: 0.0, ..ParamsAdamW::default() },
    )?;
    let read = |v: &Tensor| -> Result<Vec<f64>> {
        Ok(v.flatten_all()?.to_vec1::<f32>()?.into_iter().map(f64::from).collect())
    };
    // The held-out rows' RMS coordinate error (mm) with the correction as it stands.
    let held_out_error = || -> Result<f64> {
        let zc = zh.broadcast_mul(&log_gain.as_tensor().exp()?)?.broadcast_add(offset.as_tensor())?;
        let mut y = m.net.forward(&zc, false)?.flatten_all()?.to_vec1::<f32>()?;
        m.targets.invert(&mut y);
        let sq: f64 = y.iter().zip(&held_out.targets).map(|(a, b)| (f64::from(*a) - f64::from(*b)).powi(2)).sum();
        Ok((sq / y.len().max(1) as f64).sqrt())
    };
    let before = held_out_error()?;
    let mut best = (before, InputAffine::identity(d));
    let (mut since, mut steps) = (0, 0);
    while steps < MLP_STEPS && since < MLP_PATIENCE {
        for _ in 0..MLP_CHECK {
            let zc = z.broadcast_mul(&log_gain.as_tensor().exp()?)?.broadcast_add(offset.as_tensor())?;
            let y = m.net.forward(&zc, false)?;
            let fit_loss = (y - &t)?.sqr()?.mean_all()?;
            let pull = (log_gain.as_tensor().sqr()?.sum_all()? + offset.as_tensor().sqr()?.sum_all()?)?;
            let loss = (fit_loss + (pull * (MLP_RIDGE / d as f64))?)?;
            opt.backward_step(&loss)?;
            steps += 1;
        }
        let e = held_out_error()?;
        if e < best.0 {
            best = (e, InputAffine { gain: read(&log_gain.as_tensor().exp()?)?, offset: read(offset.as_tensor())? });
            since = 0;
        } else {
            since += 1;
        }
    }
    Ok((best.1, steps, [before, best.0]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linear::LinearRegression;

    fn triples(v: &[f32]) -> Vec<[f32; 3]> {
        v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
    }

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    #[test]
    fn folding_a_correction_applies_it_after_the_standardization() {
        let s = Standardizer { mean: vec![10.0, -2.0], scale: vec![2.0, 0.5] };
        let a = InputAffine { gain: vec![1.1, 0.9], offset: vec![0.3, -0.2] };
        let folded = a.fold(&s).unwrap();
        let x = [13.0f32, -1.7];
        let z = s.applied(&x);
        let want: Vec<f64> = (0..2).map(|j| a.gain[j] * f64::from(z[j]) + a.offset[j]).collect();
        let got = folded.applied(&x);
        for j in 0..2 {
            assert!((f64::from(got[j]) - want[j]).abs() < 1e-5, "{j}: {} vs {}", got[j], want[j]);
        }
        assert!(InputAffine { gain: vec![0.0, 1.0], offset: vec![0.0; 2] }.fold(&s).is_err());
    }

    #[test]
    fn a_rest_scaling_undoes_a_per_cell_gain_on_the_baseline() {
        let s = Standardizer { mean: vec![5.0, 8.0, 12.0], scale: vec![1.0, 2.0, 3.0] };
        let trained = [5.0, 8.0, 12.0];
        let gain = [1.07, 0.96, 1.02];
        let new: Vec<f64> = trained.iter().zip(&gain).map(|(t, g)| t * g).collect();
        let rescaled = scaled_by(&s, &rest_factors(&trained, &new, RestScaling::PerCell).unwrap()).unwrap();
        // A reading of the new donning standardizes as the trained one did.
        let x_trained = [6.0f32, 7.0, 15.0];
        let x_new: Vec<f32> = x_trained.iter().zip(&gain).map(|(x, g)| (f64::from(*x) * g) as f32).collect();
        let (a, b) = (s.applied(&x_trained), rescaled.applied(&x_new));
        for j in 0..3 {
            assert!((a[j] - b[j]).abs() < 1e-5, "{j}: {} vs {}", a[j], b[j]);
        }
        assert!(rest_factors(&trained, &[5.0, 0.0, 12.0], RestScaling::PerCell).is_err());
        // The common scaling: every cell by the median ratio (1.02 here).
        let k = rest_factors(&trained, &new, RestScaling::Common).unwrap();
        assert!(k.iter().all(|v| (v - 1.02).abs() < 1e-12), "{k:?}");
    }

    /// A linear model whose inputs gain and shift per cell after training: the closed form
    /// recovers each cell's gain and offset within 1 %.
    #[test]
    fn a_linear_models_correction_recovers_a_synthetic_gain_and_offset_per_cell() {
        let (d, o, n) = (6, 9, 400);
        let mut seed = 7u64;
        let mut train = Dataset::new(d, o / 3);
        let w: Vec<f64> = (0..d * o).map(|_| lcg(&mut seed)).collect();
        let mut rows = Vec::new();
        for _ in 0..n {
            let x: Vec<f32> = (0..d).map(|j| (10.0 + j as f64 + 2.0 * lcg(&mut seed)) as f32).collect();
            rows.push(x);
        }
        let truth = |x: &[f32]| -> Vec<f32> {
            (0..o).map(|k| (0..d).map(|i| w[i * o + k] * f64::from(x[i])).sum::<f64>() as f32).collect()
        };
        for x in &rows {
            train.push(0, 0, x, &triples(&truth(x)), &vec![true; o / 3]).unwrap();
        }
        let model = LinearRegression::fit(&train, 0.0).unwrap();
        // The new donning: each cell reads gain · x + shift (pF), its markers unchanged.
        let gain: Vec<f64> = (0..d).map(|j| 1.0 + 0.05 * ((j as f64) - 2.5) / 2.5).collect();
        let shift: Vec<f64> = (0..d).map(|j| 0.4 * (j as f64 - 3.0) / 3.0).collect();
        let mut cal = Dataset::new(d, o / 3);
        for x in &rows[..200] {
            let seen: Vec<f32> =
                x.iter().enumerate().map(|(j, &v)| (f64::from(v) * gain[j] + shift[j]) as f32).collect();
            cal.push(0, 0, &seen, &triples(&truth(x)), &vec![true; o / 3]).unwrap();
        }
        let (fit, held) = cal.split_by_time(0.25).unwrap();
        let reg = Regressor::Linear(model.clone());
        let f = fit_input_affine(&reg, &fit, &held).unwrap();
        // In raw units the correction must map seen = g x + s back to x: z' = (x − m)/sc.
        let s = &model.inputs;
        for j in 0..d {
            let (m, sc) = (f64::from(s.mean[j]), f64::from(s.scale[j]));
            let want_gain = 1.0 / gain[j];
            let want_offset = (m * (1.0 / gain[j] - 1.0) - shift[j] / gain[j]) / sc;
            assert!(
                (f.affine.gain[j] - want_gain).abs() < 0.01 * want_gain,
                "cell {j} gain {} vs {want_gain}",
                f.affine.gain[j]
            );
            assert!(
                (f.affine.offset[j] - want_offset).abs() < 0.01 * want_offset.abs().max(1.0),
                "cell {j} offset {} vs {want_offset}",
                f.affine.offset[j]
            );
        }
        assert!(f.held_out_rms_mm[1] < 0.01 * f.held_out_rms_mm[0], "{:?}", f.held_out_rms_mm);
    }
}
