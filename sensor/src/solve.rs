//! Least-squares recovery of cell capacitances from a round of measurements.

use std::collections::HashMap;

use faer::Mat;

use crate::readout::Readout;

/// Factorizations kept for sets of missing rows (rounds with dropped combinations).
const MISSING_CACHE: usize = 64;

/// Why cells cannot be solved.
#[derive(Clone, Debug, thiserror::Error, PartialEq)]
pub enum SolveError {
    /// `M` (or `M` without the missing rows) does not determine every cell.
    #[error("the readout matrix has rank {rank} for {cells} cells: not every cell can be recovered")]
    RankDeficient {
        /// The rank.
        rank: usize,
        /// The number of cells.
        cells: usize,
    },
    /// The measurement vector has the wrong length.
    #[error("{got} measurements for a readout of {expected} rows")]
    Length {
        /// Received.
        got: usize,
        /// Expected.
        expected: usize,
    },
    /// The SVD did not converge.
    #[error("singular value decomposition did not converge")]
    Svd,
}

/// A pseudo-inverse `M⁺` (row-major, cells × rows) and what the SVD said of `M`.
#[derive(Clone, Debug)]
struct Pinv {
    data: Vec<f64>,
    rows: usize,
    rank: usize,
    condition: f64,
}

fn pinv_of(rows: &[Vec<f64>], cells: usize) -> Result<Pinv, SolveError> {
    let m = Mat::<f64>::from_fn(rows.len(), cells, |i, j| rows[i][j]);
    let svd = m.thin_svd().map_err(|_| SolveError::Svd)?;
    let s: Vec<f64> = svd.S().column_vector().iter().copied().collect();
    let smax = s.first().copied().unwrap_or(0.0);
    let tol = smax * 1e-12 * rows.len().max(cells) as f64;
    let rank = s.iter().filter(|&&x| x > tol).count();
    if rank < cells {
        return Err(SolveError::RankDeficient { rank, cells });
    }
    let condition = smax / s.last().copied().unwrap_or(f64::MIN_POSITIVE);
    let p = svd.pseudoinverse();
    let data = (0..cells).flat_map(|i| (0..rows.len()).map(move |j| (i, j))).map(|(i, j)| p[(i, j)]).collect();
    Ok(Pinv { data, rows: rows.len(), rank, condition })
}

fn apply(p: &Pinv, measured: &[f64], cells: usize) -> Vec<f64> {
    (0..cells).map(|i| p.data[i * p.rows..(i + 1) * p.rows].iter().zip(measured).map(|(a, b)| a * b).sum()).collect()
}

/// Solves `M · C_cells = C_measured` in the least-squares sense: `C_cells = M⁺ C_measured`.
///
/// `M⁺` is computed once (SVD) so a frame costs one rows × cells product. A round with
/// missing rows uses the pseudo-inverse of `M` without them, computed on first use and
/// cached for the next rounds with the same rows missing.
#[derive(Clone, Debug)]
pub struct CellSolver {
    matrix: Vec<Vec<f64>>,
    cells: usize,
    full: Pinv,
    missing: HashMap<Vec<usize>, Result<Pinv, SolveError>>,
}

impl CellSolver {
    /// A solver for `readout`; fails if `M` does not determine every cell.
    pub fn new(readout: &Readout) -> Result<CellSolver, SolveError> {
        let matrix = readout.matrix();
        let full = pinv_of(&matrix, readout.cells)?;
        Ok(CellSolver { matrix, cells: readout.cells, full, missing: HashMap::new() })
    }

    /// The rank of `M`.
    pub fn rank(&self) -> usize {
        self.full.rank
    }

    /// The 2-norm condition number of `M` (largest / smallest singular value).
    pub fn condition(&self) -> f64 {
        self.full.condition
    }

    /// Cell capacitances from a complete round of measurements.
    pub fn solve(&self, measured: &[f64]) -> Result<Vec<f64>, SolveError> {
        if measured.len() != self.full.rows {
            return Err(SolveError::Length { got: measured.len(), expected: self.full.rows });
        }
        Ok(apply(&self.full, measured, self.cells))
    }

    /// Cell capacitances from a round in which the rows `missing` were not measured
    /// (`measured` still has one entry per row; entries of missing rows are ignored).
    pub fn solve_with_missing(&mut self, measured: &[f64], missing: &[usize]) -> Result<Vec<f64>, SolveError> {
        if missing.is_empty() {
            return self.solve(measured);
        }
        if measured.len() != self.full.rows {
            return Err(SolveError::Length { got: measured.len(), expected: self.full.rows });
        }
        let mut key = missing.to_vec();
        key.sort_unstable();
        key.dedup();
        if self.missing.len() >= MISSING_CACHE && !self.missing.contains_key(&key) {
            self.missing.clear();
        }
        let present: Vec<f64> =
            (0..measured.len()).filter(|i| key.binary_search(i).is_err()).map(|i| measured[i]).collect();
        let (matrix, cells) = (&self.matrix, self.cells);
        let pinv = self.missing.entry(key).or_insert_with_key(|key| {
            let kept: Vec<Vec<f64>> =
                (0..matrix.len()).filter(|i| key.binary_search(i).is_err()).map(|i| matrix[i].clone()).collect();
            pinv_of(&kept, cells)
        });
        match pinv {
            Ok(p) => Ok(apply(p, &present, cells)),
            Err(e) => Err(e.clone()),
        }
    }
}
