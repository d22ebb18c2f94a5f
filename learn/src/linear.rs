//! The paper's linear-regression baseline: least squares from standardized cells to marker
//! coordinates, with an optional ridge penalty on the weights (never on the intercept).

use faer::Mat;
use faer::linalg::solvers::SolveLstsq;
use serde::{Deserialize, Serialize};

use crate::dataset::Dataset;
use crate::error::{LearnError, Result};
use crate::standardize::Standardizer;

/// A fitted linear map `y = Wᵀ z + b` on standardized inputs `z`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinearRegression {
    /// The input standardization fitted on the training rows.
    pub inputs: Standardizer,
    /// Weights, row-major `n_inputs × n_outputs`.
    pub weights: Vec<f64>,
    /// Intercepts, one per output.
    pub intercept: Vec<f64>,
    /// The ridge penalty λ it was fitted with.
    pub ridge: f64,
}

impl LinearRegression {
    /// Least squares on `train` (all rows, filled markers included as targets), minimizing
    /// `‖Z W + 1 bᵀ − Y‖² + λ ‖W‖²` by a column-pivoted QR of the stacked system.
    pub fn fit(train: &Dataset, ridge: f64) -> Result<LinearRegression> {
        if !(ridge.is_finite() && ridge >= 0.0) {
            return Err(LearnError::Setting(format!("ridge must be finite and ≥ 0, got {ridge}")));
        }
        let (n, d, o) = (train.len(), train.n_inputs, train.n_outputs());
        if n <= d {
            return Err(LearnError::Data(format!("linear regression needs more rows than cells: {n} rows, {d} cells")));
        }
        let inputs = Standardizer::fit(&train.inputs, d);
        let z = inputs.applied(&train.inputs);
        let extra = if ridge > 0.0 { d } else { 0 };
        let sqrt_l = ridge.sqrt();
        let a = Mat::<f64>::from_fn(n + extra, d + 1, |i, j| match (i < n, j < d) {
            (true, true) => f64::from(z[i * d + j]),
            (true, false) => 1.0,
            (false, true) if i - n == j => sqrt_l,
            _ => 0.0,
        });
        let b = Mat::<f64>::from_fn(n + extra, o, |i, j| if i < n { f64::from(train.targets[i * o + j]) } else { 0.0 });
        let x = a.col_piv_qr().solve_lstsq(&b);
        if (0..d + 1).any(|i| (0..o).any(|j| !x[(i, j)].is_finite())) {
            return Err(LearnError::Linalg("the least-squares solution is not finite".into()));
        }
        Ok(LinearRegression {
            inputs,
            weights: (0..d).flat_map(|i| (0..o).map(move |j| (i, j))).map(|(i, j)| x[(i, j)]).collect(),
            intercept: (0..o).map(|j| x[(d, j)]).collect(),
            ridge,
        })
    }

    /// Number of outputs.
    pub fn n_outputs(&self) -> usize {
        self.intercept.len()
    }

    /// Predicts row-major outputs for row-major raw inputs.
    pub fn predict(&self, inputs: &[f32]) -> Vec<f32> {
        let (d, o) = (self.inputs.dim(), self.n_outputs());
        let z = self.inputs.applied(inputs);
        let mut out = Vec::with_capacity(z.len() / d.max(1) * o);
        for row in z.chunks_exact(d.max(1)) {
            let mut y = self.intercept.clone();
            for (i, &zi) in row.iter().enumerate() {
                let w = &self.weights[i * o..(i + 1) * o];
                for (yj, wj) in y.iter_mut().zip(w) {
                    *yj += f64::from(zi) * wj;
                }
            }
            out.extend(y.iter().map(|&v| v as f32));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_affine_target_is_recovered_exactly() {
        let mut d = Dataset::new(3, 1);
        for i in 0..40 {
            let x = [i as f32, ((i * 7) % 11) as f32, ((i * 3) % 5) as f32 * 0.5];
            let y = [2.0 * x[0] - x[1] + 5.0, 0.5 * x[2], -3.0];
            d.push(0, i, &x, &[y], &[true]).unwrap();
        }
        let m = LinearRegression::fit(&d, 0.0).unwrap();
        let p = m.predict(&d.inputs);
        for (a, b) in p.iter().zip(&d.targets) {
            assert!((a - b).abs() < 1e-3, "{a} vs {b}");
        }
        let ridged = LinearRegression::fit(&d, 100.0).unwrap();
        let w = |m: &LinearRegression| m.weights.iter().map(|w| w * w).sum::<f64>();
        assert!(w(&ridged) < w(&m), "the ridge shrinks the weights");
    }
}
