//! Quantiles of timing samples, as the benchmarks and the demo report them.

/// The `q`-quantile (nearest rank) of ascending `sorted`; NaN if it is empty.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize]
}
