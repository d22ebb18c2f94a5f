//! Zero-mean, unit-variance scaling of inputs (the paper's "all inputs are normalized") and
//! the centring and scaling of targets the optimizers need.

use serde::{Deserialize, Serialize};

/// Per-column mean and scale: `z = (x − mean) / scale`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Standardizer {
    /// Column means.
    pub mean: Vec<f32>,
    /// Column scales (standard deviations; 1 where a column is constant).
    pub scale: Vec<f32>,
}

impl Standardizer {
    /// Fits each of `dim` columns of the row-major `rows`.
    pub fn fit(rows: &[f32], dim: usize) -> Standardizer {
        let n = rows.len().checked_div(dim).unwrap_or(0);
        let mut mean = vec![0f64; dim];
        let mut sq = vec![0f64; dim];
        for r in rows.chunks_exact(dim.max(1)) {
            for (j, &v) in r.iter().enumerate() {
                mean[j] += f64::from(v);
            }
        }
        mean.iter_mut().for_each(|m| *m /= n.max(1) as f64);
        for r in rows.chunks_exact(dim.max(1)) {
            for (j, &v) in r.iter().enumerate() {
                sq[j] += (f64::from(v) - mean[j]).powi(2);
            }
        }
        let scale = sq
            .iter()
            .map(|s| {
                let sd = (s / n.max(1) as f64).sqrt();
                if sd > 1e-9 { sd as f32 } else { 1.0 }
            })
            .collect();
        Standardizer { mean: mean.iter().map(|&m| m as f32).collect(), scale }
    }

    /// Fits the column means and one common scale (the root mean square of all centred
    /// values), so that a near-constant column (a frame marker's coordinate in its own frame)
    /// is not blown up and every column's error keeps its weight in mm.
    pub fn fit_common_scale(rows: &[f32], dim: usize) -> Standardizer {
        let per_column = Standardizer::fit(rows, dim);
        let n = rows.len().checked_div(dim).unwrap_or(0);
        let mut sq = 0f64;
        for r in rows.chunks_exact(dim.max(1)) {
            for (j, &v) in r.iter().enumerate() {
                sq += (f64::from(v) - f64::from(per_column.mean[j])).powi(2);
            }
        }
        let rms = (sq / (n * dim).max(1) as f64).sqrt();
        let s = if rms > 1e-9 { rms as f32 } else { 1.0 };
        Standardizer { mean: per_column.mean, scale: vec![s; dim] }
    }

    /// Number of columns.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Scales rows in place.
    pub fn apply(&self, rows: &mut [f32]) {
        let d = self.dim().max(1);
        for r in rows.chunks_exact_mut(d) {
            for ((v, m), s) in r.iter_mut().zip(&self.mean).zip(&self.scale) {
                *v = (*v - m) / s;
            }
        }
    }

    /// Scaled copy of rows.
    pub fn applied(&self, rows: &[f32]) -> Vec<f32> {
        let mut out = rows.to_vec();
        self.apply(&mut out);
        out
    }

    /// Undoes the scaling in place.
    pub fn invert(&self, rows: &mut [f32]) {
        let d = self.dim().max(1);
        for r in rows.chunks_exact_mut(d) {
            for ((v, m), s) in r.iter_mut().zip(&self.mean).zip(&self.scale) {
                *v = *v * s + m;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standardized_columns_have_zero_mean_and_unit_variance() {
        let rows = [1.0, 10.0, 3.0, 10.0, 5.0, 10.0];
        let s = Standardizer::fit(&rows, 2);
        assert_eq!(s.mean, vec![3.0, 10.0]);
        assert!((s.scale[0] - (8.0f32 / 3.0).sqrt()).abs() < 1e-6);
        assert_eq!(s.scale[1], 1.0, "a constant column keeps scale 1");
        let mut z = rows.to_vec();
        s.apply(&mut z);
        assert!((z[0] + z[2] + z[4]).abs() < 1e-6);
        s.invert(&mut z);
        for (a, b) in z.iter().zip(rows) {
            assert!((a - b).abs() < 1e-5);
        }
    }

    #[test]
    fn a_common_scale_is_the_rms_of_all_centred_values() {
        let rows = [0.0, 5.0, 2.0, 5.0];
        let s = Standardizer::fit_common_scale(&rows, 2);
        assert_eq!(s.mean, vec![1.0, 5.0]);
        assert!((s.scale[0] - (0.5f32).sqrt()).abs() < 1e-6);
        assert_eq!(s.scale[0], s.scale[1]);
    }
}
