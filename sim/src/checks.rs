//! The paper's own checks of the sensor model, as functions of recorded rounds.

/// The paper's model-error figure (Sec. 5, strings experiment: "an average relative error of
/// 7.7 %"): for every cell and round, the measured capacitance ratio `C/C0`, with `C0` the
/// cell's reading in round `rest`, against the ratio eq. 7 gives from the cell's areas (also
/// taken against round `rest`); the mean of `|measured − model| / model` over cells and
/// rounds. `None` when there is nothing to compare or round `rest` is missing.
pub fn capacitance_ratio_error(measured_pf: &[Vec<f64>], model_ratio: &[Vec<f64>], rest: usize) -> Option<f64> {
    let (c0, r0) = (measured_pf.get(rest)?, model_ratio.get(rest)?);
    let (mut sum, mut n) = (0.0, 0usize);
    for (m, r) in measured_pf.iter().zip(model_ratio) {
        for c in 0..m.len().min(r.len()).min(c0.len()).min(r0.len()) {
            let measured = m[c] / c0[c];
            let model = r[c] / r0[c];
            if measured.is_finite() && model.is_finite() && model > 0.0 {
                sum += (measured - model).abs() / model;
                n += 1;
            }
        }
    }
    (n > 0).then(|| sum / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sensor_that_follows_the_model_up_to_a_gain_scores_zero() {
        let model = vec![vec![1.0, 1.0], vec![1.5, 2.0], vec![1.2, 0.8]];
        let measured: Vec<Vec<f64>> = model.iter().map(|r| vec![30.0 * r[0], 55.0 * r[1]]).collect();
        assert!(capacitance_ratio_error(&measured, &model, 0).unwrap() < 1e-12);
    }

    #[test]
    fn a_ten_percent_shortfall_on_stretch_scores_its_share() {
        let model = vec![vec![1.0], vec![2.0]];
        // Round 1 reads 1.8 instead of 2.0 (−10 %); round 0 is exact.
        let measured = vec![vec![10.0], vec![18.0]];
        let e = capacitance_ratio_error(&measured, &model, 0).unwrap();
        assert!((e - 0.05).abs() < 1e-12, "{e}");
        assert_eq!(capacitance_ratio_error(&measured, &model, 5), None);
    }
}
