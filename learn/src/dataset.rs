//! Training and test data: one row per synchronized round, cell capacitances in, local
//! marker positions out, kept in time order so validation can be split by time.

use crate::error::{LearnError, Result};

/// Rows of (cells → markers), in time order within each source session.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Dataset {
    /// Number of inputs per row (sensor cells, `s`).
    pub n_inputs: usize,
    /// Number of markers per row (`|M|`); targets have `3 · n_markers` values.
    pub n_markers: usize,
    /// Inputs, row-major, `len · n_inputs` (pF).
    pub inputs: Vec<f32>,
    /// Targets, row-major, `len · 3 · n_markers` (mm, local frame).
    pub targets: Vec<f32>,
    /// Whether each marker of each row was measured (`false`: filled by the labeler). Only
    /// measured markers count in error statistics.
    pub observed: Vec<bool>,
    /// Which source session each row came from (index into the caller's list).
    pub session: Vec<u32>,
    /// The row's round sequence number in its session.
    pub round_seq: Vec<u64>,
}

impl Dataset {
    /// An empty set for `n_inputs` cells and `n_markers` markers.
    pub fn new(n_inputs: usize, n_markers: usize) -> Dataset {
        Dataset { n_inputs, n_markers, ..Dataset::default() }
    }

    /// Number of outputs per row.
    pub fn n_outputs(&self) -> usize {
        3 * self.n_markers
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.session.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.session.is_empty()
    }

    /// Appends a row; refuses wrong sizes and non-finite values.
    pub fn push(
        &mut self,
        session: u32,
        round_seq: u64,
        inputs: &[f32],
        targets: &[[f32; 3]],
        observed: &[bool],
    ) -> Result<()> {
        if inputs.len() != self.n_inputs {
            return Err(LearnError::Data(format!(
                "session {session} round {round_seq}: {} cell values, the set has {} cells",
                inputs.len(),
                self.n_inputs
            )));
        }
        if targets.len() != self.n_markers || observed.len() != self.n_markers {
            return Err(LearnError::Data(format!(
                "session {session} round {round_seq}: {} marker positions and {} flags, the set has {} markers",
                targets.len(),
                observed.len(),
                self.n_markers
            )));
        }
        if let Some(i) = inputs.iter().position(|v| !v.is_finite()) {
            return Err(LearnError::Data(format!("session {session} round {round_seq}: cell {i} is not finite")));
        }
        if let Some(m) = targets.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(LearnError::Data(format!("session {session} round {round_seq}: marker {m} is not finite")));
        }
        self.inputs.extend_from_slice(inputs);
        self.targets.extend(targets.iter().flatten());
        self.observed.extend_from_slice(observed);
        self.session.push(session);
        self.round_seq.push(round_seq);
        Ok(())
    }

    /// Row `i`'s inputs.
    pub fn input(&self, i: usize) -> &[f32] {
        &self.inputs[i * self.n_inputs..(i + 1) * self.n_inputs]
    }

    /// Row `i`'s targets.
    pub fn target(&self, i: usize) -> &[f32] {
        let o = self.n_outputs();
        &self.targets[i * o..(i + 1) * o]
    }

    /// Row `i`'s observed flags.
    pub fn observed_at(&self, i: usize) -> &[bool] {
        &self.observed[i * self.n_markers..(i + 1) * self.n_markers]
    }

    /// The rows `rows`, in the order given.
    pub fn subset(&self, rows: &[usize]) -> Dataset {
        let mut out = Dataset::new(self.n_inputs, self.n_markers);
        for &i in rows {
            out.inputs.extend_from_slice(self.input(i));
            out.targets.extend_from_slice(self.target(i));
            out.observed.extend_from_slice(self.observed_at(i));
            out.session.push(self.session[i]);
            out.round_seq.push(self.round_seq[i]);
        }
        out
    }

    /// These rows followed by `other`'s (of the same cells and markers).
    pub fn joined(&self, other: &Dataset) -> Result<Dataset> {
        if (self.n_inputs, self.n_markers) != (other.n_inputs, other.n_markers) {
            return Err(LearnError::Data(format!(
                "joining rows of {} cells and {} markers with rows of {} and {}",
                self.n_inputs, self.n_markers, other.n_inputs, other.n_markers
            )));
        }
        let mut out = self.clone();
        out.inputs.extend_from_slice(&other.inputs);
        out.targets.extend_from_slice(&other.targets);
        out.observed.extend_from_slice(&other.observed);
        out.session.extend_from_slice(&other.session);
        out.round_seq.extend_from_slice(&other.round_seq);
        Ok(out)
    }

    /// Splits off the last `fraction` of each session's rows (by time) as validation; the
    /// rest is training. Random splits would put near-duplicate neighbouring rounds on both
    /// sides and make validation error meaninglessly low.
    pub fn split_by_time(&self, fraction: f64) -> Result<(Dataset, Dataset)> {
        if !(0.0..1.0).contains(&fraction) {
            return Err(LearnError::Setting(format!("validation fraction must be in [0, 1), got {fraction}")));
        }
        let mut sessions: Vec<u32> = self.session.clone();
        sessions.sort_unstable();
        sessions.dedup();
        let (mut train, mut val) = (Vec::new(), Vec::new());
        for s in sessions {
            let mut rows: Vec<usize> = (0..self.len()).filter(|&i| self.session[i] == s).collect();
            rows.sort_by_key(|&i| self.round_seq[i]);
            let keep = rows.len() - ((rows.len() as f64 * fraction).round() as usize).min(rows.len());
            val.extend_from_slice(&rows[keep..]);
            rows.truncate(keep);
            train.extend(rows);
        }
        Ok((self.subset(&train), self.subset(&val)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(rows: &[(u32, u64)]) -> Dataset {
        let mut d = Dataset::new(2, 1);
        for &(s, r) in rows {
            let v = r as f32;
            d.push(s, r, &[v, -v], &[[v, 0.0, 1.0]], &[true]).unwrap();
        }
        d
    }

    #[test]
    fn validation_is_the_end_of_each_session() {
        let d = set(&[(0, 1), (0, 2), (0, 3), (0, 4), (1, 10), (1, 11), (1, 12), (1, 13)]);
        let (t, v) = d.split_by_time(0.25).unwrap();
        assert_eq!(t.round_seq, vec![1, 2, 3, 10, 11, 12]);
        assert_eq!(v.round_seq, vec![4, 13]);
        assert_eq!(v.input(1), &[13.0, -13.0]);
        assert_eq!(v.target(0), &[4.0, 0.0, 1.0]);
    }

    #[test]
    fn wrong_sizes_and_nans_are_refused() {
        let mut d = Dataset::new(2, 1);
        assert!(d.push(0, 0, &[1.0], &[[0.0; 3]], &[true]).is_err());
        assert!(d.push(0, 0, &[1.0, f32::NAN], &[[0.0; 3]], &[true]).is_err());
        assert!(d.push(0, 0, &[1.0, 2.0], &[[0.0, f32::INFINITY, 0.0]], &[true]).is_err());
        assert!(d.is_empty());
    }
}
