//! The paper's RBF support vector baseline: one ε-SVR per output coordinate (linfa-svm's SMO
//! solver), on standardized inputs and per-output standardized targets, its `C`, `γ` chosen
//! on the validation rows. All outputs share the training rows, so the fitted model keeps
//! them once with a coefficient column per output and evaluates one kernel row per frame.

use linfa::prelude::*;
use linfa_svm::Svm;
use ndarray::{Array1, Array2};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::dataset::Dataset;
use crate::error::{LearnError, Result};
use crate::metrics::ErrorStats;
use crate::standardize::Standardizer;

/// One setting of the SVR's hyperparameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SvrParams {
    /// Box constraint `C` (standardized target units).
    pub c: f64,
    /// Width of the ε-insensitive tube (standardized target units).
    pub epsilon: f64,
    /// RBF `γ` in `exp(−γ ‖z − z'‖²)` on standardized inputs.
    pub gamma: f64,
}

/// The candidates tried when none are given: `γ` ∈ {¼, 1, 4}/s around scikit-learn's
/// `gamma="scale"`, `1/s` on standardized inputs (two rows lie about `2s` apart in squared
/// distance), and `C` of 1 and 10; ε = 0.1 as scikit-learn's default. `C` = 100 was left
/// out: on 2,342 elbow rows one fit took 345 s against 56 s at `C` = 10, and on 785 rows it
/// won at none of the three γ.
pub fn default_grid(n_inputs: usize) -> Vec<SvrParams> {
    let base = 1.0 / n_inputs.max(1) as f64;
    let mut grid = Vec::new();
    for g in [0.25, 1.0, 4.0] {
        for c in [1.0, 10.0] {
            grid.push(SvrParams { c, epsilon: 0.1, gamma: g * base });
        }
    }
    grid
}

/// At most `rows` of `d`'s rows, every k-th, so that all of its time is covered.
fn every_kth(d: &Dataset, rows: usize) -> Dataset {
    let step = d.len().div_ceil(rows.max(2));
    d.subset(&(0..d.len()).step_by(step).collect::<Vec<_>>())
}

/// Training rows the SVR candidates are fitted on when tuning.
pub const TUNE_ROWS: usize = 1000;

/// Training rows the chosen SVR is refitted on (a 300 s biceps session has 9,458 rounds;
/// one dense kernel of that size is 0.7 GB per output, and the fit would take hours).
pub const FIT_ROWS: usize = 3000;

/// A fitted multi-output RBF SVR.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SupportVectorRegression {
    /// The input standardization.
    pub inputs: Standardizer,
    /// The per-output target standardization.
    pub targets: Standardizer,
    /// The hyperparameters used.
    pub params: SvrParams,
    /// Standardized training rows with a non-zero coefficient for some output, row-major.
    pub support: Vec<f32>,
    /// Coefficients, row-major `support rows × outputs`.
    pub coef: Vec<f64>,
    /// Offsets, one per output (`f(z) = Σ coef·k − rho`).
    pub rho: Vec<f64>,
}

impl SupportVectorRegression {
    /// Fits every output with `params`.
    pub fn fit(train: &Dataset, params: SvrParams) -> Result<SupportVectorRegression> {
        let (n, d, o) = (train.len(), train.n_inputs, train.n_outputs());
        if n < 2 {
            return Err(LearnError::Data(format!("SVR needs at least two rows, got {n}")));
        }
        if !(params.c > 0.0 && params.epsilon >= 0.0 && params.gamma > 0.0) {
            return Err(LearnError::Setting(format!("SVR needs C > 0, ε ≥ 0, γ > 0, got {params:?}")));
        }
        let inputs = Standardizer::fit(&train.inputs, d);
        let targets = Standardizer::fit(&train.targets, o);
        let z = inputs.applied(&train.inputs);
        let y = targets.applied(&train.targets);
        let records = Array2::from_shape_fn((n, d), |(i, j)| f64::from(z[i * d + j]));
        let fits: Vec<(Vec<f64>, f64)> = (0..o)
            .into_par_iter()
            .map(|j| {
                let target = Array1::from_shape_fn(n, |i| f64::from(y[i * o + j]));
                let set = linfa::Dataset::new(records.clone(), target);
                let model = Svm::<f64, f64>::params()
                    .eps(1e-3)
                    .c_svr(params.c, Some(params.epsilon))
                    .gaussian_kernel(1.0 / params.gamma)
                    .fit(&set)
                    .map_err(|e| LearnError::Svr(format!("output {j}: {e}")))?;
                Ok((model.alpha, model.rho))
            })
            .collect::<Result<_>>()?;
        // Same threshold linfa uses to decide which rows are support vectors.
        let tiny = 100.0 * f64::EPSILON;
        let rows: Vec<usize> = (0..n).filter(|&i| fits.iter().any(|(a, _)| a[i].abs() > tiny)).collect();
        let mut support = Vec::with_capacity(rows.len() * d);
        let mut coef = Vec::with_capacity(rows.len() * o);
        for &i in &rows {
            support.extend_from_slice(&z[i * d..(i + 1) * d]);
            coef.extend(fits.iter().map(|(a, _)| if a[i].abs() > tiny { a[i] } else { 0.0 }));
        }
        Ok(SupportVectorRegression { inputs, targets, params, support, coef, rho: fits.iter().map(|f| f.1).collect() })
    }

    /// Fits each candidate and keeps the one with the lowest mean marker error on
    /// `validation`, then refits it on at most `fit_rows` rows of `train`; returns it with
    /// every candidate's validation error. Candidates are fitted on at most `tune_rows`
    /// training rows. Subsets take every k-th row, so all of the session's time is covered:
    /// linfa's SMO builds a dense kernel anew for every output, and its time grows faster
    /// than the square of the rows. `on_candidate` hears of each candidate as it is done (its
    /// index, setting and error).
    pub fn fit_tuned(
        train: &Dataset,
        validation: &Dataset,
        grid: &[SvrParams],
        tune_rows: usize,
        fit_rows: usize,
        mut on_candidate: impl FnMut(usize, SvrParams, f64),
    ) -> Result<(SupportVectorRegression, Vec<(SvrParams, f64)>)> {
        if validation.is_empty() {
            return Err(LearnError::Data("SVR tuning needs validation rows".into()));
        }
        let sub = (train.len() > tune_rows.max(2)).then(|| every_kth(train, tune_rows));
        let tune_on = sub.as_ref().unwrap_or(train);
        let mut best: Option<(SupportVectorRegression, f64)> = None;
        let mut tried = Vec::new();
        for (i, &p) in grid.iter().enumerate() {
            let m = SupportVectorRegression::fit(tune_on, p)?;
            let e = ErrorStats::compute(
                &m.predict(&validation.inputs),
                &validation.targets,
                &validation.observed,
                validation.n_markers,
            )?
            .mean_mm;
            tried.push((p, e));
            on_candidate(i, p, e);
            if best.as_ref().is_none_or(|(_, b)| e < *b) {
                best = Some((m, e));
            }
        }
        let (model, _) = best.ok_or_else(|| LearnError::Setting("SVR tuning needs at least one candidate".into()))?;
        let model = if sub.is_none() {
            model
        } else if train.len() > fit_rows {
            SupportVectorRegression::fit(&every_kth(train, fit_rows), model.params)?
        } else {
            SupportVectorRegression::fit(train, model.params)?
        };
        Ok((model, tried))
    }

    /// Number of support rows.
    pub fn n_support(&self) -> usize {
        self.support.len() / self.inputs.dim().max(1)
    }

    /// Predicts row-major outputs for row-major raw inputs.
    pub fn predict(&self, inputs: &[f32]) -> Vec<f32> {
        let (d, o) = (self.inputs.dim().max(1), self.rho.len());
        let z = self.inputs.applied(inputs);
        let mut out: Vec<f32> = z
            .par_chunks_exact(d)
            .flat_map_iter(|row| {
                let mut y: Vec<f64> = self.rho.iter().map(|r| -r).collect();
                for (sv, c) in self.support.chunks_exact(d).zip(self.coef.chunks_exact(o)) {
                    let dist: f32 = sv.iter().zip(row).map(|(a, b)| (a - b) * (a - b)).sum();
                    let k = (-self.params.gamma * f64::from(dist)).exp();
                    for (yj, cj) in y.iter_mut().zip(c) {
                        *yj += k * cj;
                    }
                }
                y.into_iter().map(|v| v as f32)
            })
            .collect();
        self.targets.invert(&mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wave(n: u64) -> Dataset {
        let mut d = Dataset::new(2, 1);
        for i in 0..n {
            // Two low-discrepancy sequences fill the square, so the last rows in time lie
            // among earlier ones.
            let x = [2.0 * (i as f32 * 0.618_034).fract() - 1.0, 2.0 * (i as f32 * 0.414_214).fract() - 1.0];
            d.push(0, i, &x, &[[10.0 * x[0] * x[1], x[0] * x[0], 3.0]], &[true]).unwrap();
        }
        d
    }

    #[test]
    fn the_shared_kernel_predictor_matches_linfa_per_output() {
        let d = wave(120);
        let p = SvrParams { c: 10.0, epsilon: 0.01, gamma: 0.5 };
        let m = SupportVectorRegression::fit(&d, p).unwrap();
        let z = m.inputs.applied(&d.inputs);
        let y = m.targets.applied(&d.targets);
        let records = Array2::from_shape_fn((d.len(), 2), |(i, j)| f64::from(z[i * 2 + j]));
        let target = Array1::from_shape_fn(d.len(), |i| f64::from(y[i * 3]));
        let one = Svm::<f64, f64>::params()
            .eps(1e-3)
            .c_svr(p.c, Some(p.epsilon))
            .gaussian_kernel(1.0 / p.gamma)
            .fit(&linfa::Dataset::new(records.clone(), target))
            .unwrap();
        let ours = m.predict(&d.inputs);
        let theirs = one.predict(&records);
        for i in 0..d.len() {
            let back = theirs[i] as f32 * m.targets.scale[0] + m.targets.mean[0];
            assert!((ours[i * 3] - back).abs() < 1e-3, "row {i}: {} vs {back}", ours[i * 3]);
        }
    }

    #[test]
    fn a_smooth_nonlinear_target_is_fitted_and_tuning_picks_the_best() {
        let d = wave(300);
        let (train, val) = d.split_by_time(0.2).unwrap();
        // Tuned on all rows, the model kept is the best candidate itself.
        let (m, tried) =
            SupportVectorRegression::fit_tuned(&train, &val, &default_grid(2), 1000, 1000, |_, _, _| {}).unwrap();
        let best = tried.iter().map(|t| t.1).fold(f64::INFINITY, f64::min);
        let e = ErrorStats::compute(&m.predict(&val.inputs), &val.targets, &val.observed, 1).unwrap();
        assert!((e.mean_mm - best).abs() < 1e-9);
        // Tuned on a third of the rows, the winner is refitted on all of them.
        let (m, _) =
            SupportVectorRegression::fit_tuned(&train, &val, &default_grid(2), 80, 1000, |_, _, _| {}).unwrap();
        let refit = SupportVectorRegression::fit(&train, m.params).unwrap();
        assert_eq!(m.predict(&val.inputs), refit.predict(&val.inputs), "the winner is refitted on all rows");
        let e = ErrorStats::compute(&m.predict(&val.inputs), &val.targets, &val.observed, 1).unwrap();
        assert!(e.mean_mm < 0.5, "validation error {} mm on a target spanning ±5", e.mean_mm);
    }
}
