//! Marker error statistics as the paper reports them: the Euclidean distance, in mm, between
//! each predicted and measured marker, over all frames and markers.

use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};

/// Mean, standard deviation and maximum marker error, overall, per marker and per frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Frames evaluated.
    pub frames: usize,
    /// Marker samples evaluated (measured markers only).
    pub samples: usize,
    /// Mean error, mm.
    pub mean_mm: f64,
    /// Standard deviation of the error, mm.
    pub std_mm: f64,
    /// Largest error, mm.
    pub max_mm: f64,
    /// Mean error of each marker, mm (`None` for a marker never measured).
    pub per_marker_mean_mm: Vec<Option<f64>>,
    /// Mean error of each frame over its measured markers, mm (`None` for a frame with no
    /// measured marker: no score, not a zero).
    pub per_frame_mean_mm: Vec<Option<f64>>,
}

impl ErrorStats {
    /// Compares row-major predictions with targets (`3 · n_markers` values a row), counting
    /// only markers flagged observed.
    pub fn compute(predicted: &[f32], targets: &[f32], observed: &[bool], n_markers: usize) -> Result<ErrorStats> {
        let o = 3 * n_markers;
        if predicted.len() != targets.len()
            || o == 0
            || !targets.len().is_multiple_of(o)
            || observed.len() * 3 != targets.len()
        {
            return Err(LearnError::Data(format!(
                "error statistics: {} predicted values, {} targets, {} flags for {n_markers} markers",
                predicted.len(),
                targets.len(),
                observed.len()
            )));
        }
        let frames = targets.len() / o;
        let (mut sum, mut sq, mut max, mut samples) = (0f64, 0f64, 0f64, 0usize);
        let mut per_marker = vec![(0f64, 0usize); n_markers];
        let mut per_frame = Vec::with_capacity(frames);
        for f in 0..frames {
            let (mut fs, mut fc) = (0f64, 0usize);
            for m in 0..n_markers {
                if !observed[f * n_markers + m] {
                    continue;
                }
                let at = f * o + 3 * m;
                let e = (0..3)
                    .map(|k| (f64::from(predicted[at + k]) - f64::from(targets[at + k])).powi(2))
                    .sum::<f64>()
                    .sqrt();
                sum += e;
                sq += e * e;
                max = max.max(e);
                samples += 1;
                per_marker[m].0 += e;
                per_marker[m].1 += 1;
                fs += e;
                fc += 1;
            }
            per_frame.push((fc > 0).then(|| fs / fc as f64));
        }
        let n = samples.max(1) as f64;
        let mean = sum / n;
        Ok(ErrorStats {
            frames,
            samples,
            mean_mm: mean,
            std_mm: (sq / n - mean * mean).max(0.0).sqrt(),
            max_mm: max,
            per_marker_mean_mm: per_marker.iter().map(|&(s, c)| (c > 0).then(|| s / c as f64)).collect(),
            per_frame_mean_mm: per_frame,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_are_euclidean_and_unobserved_markers_do_not_count() {
        let truth = [0.0, 0.0, 0.0, 10.0, 0.0, 0.0];
        let pred = [3.0, 4.0, 0.0, 10.0, 0.0, 99.0];
        let s = ErrorStats::compute(&pred, &truth, &[true, false], 2).unwrap();
        assert_eq!((s.samples, s.mean_mm, s.max_mm, s.std_mm), (1, 5.0, 5.0, 0.0));
        let s = ErrorStats::compute(&pred, &truth, &[true, true], 2).unwrap();
        assert_eq!((s.mean_mm, s.max_mm, s.std_mm), (52.0, 99.0, 47.0));
        assert_eq!(s.per_marker_mean_mm, vec![Some(5.0), Some(99.0)]);
        let s = ErrorStats::compute(&pred, &truth, &[true, false], 1).unwrap();
        assert_eq!(s.per_frame_mean_mm, vec![Some(5.0), None], "a frame with nothing measured has no score");
    }
}
