//! A device clock mapped onto the host's monotonic clock.
//!
//! Every sample pairs a device timestamp with the host time the data arrived. Arrival is
//! the true instant plus a delay that is never negative, so the mapping runs along the lower
//! envelope of the samples (as Lab Streaming Layer estimates its offsets): per window of
//! device time the sample with the least apparent delay is kept, and a line
//! `host = offset + (1 + drift) · device` is fitted by least squares to those minima over the
//! most recent windows, then lowered so no kept minimum lies below it.

use std::collections::VecDeque;

/// A fitted mapping from device time to host time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClockFit {
    /// Host time (ns) at device time `anchor_device_us`.
    pub anchor_host_ns: f64,
    /// The device time the fit is anchored at, µs.
    pub anchor_device_us: f64,
    /// Host ns per device µs, less 1000, as ppm: how much slower the device clock runs.
    pub drift_ppm: f64,
    /// Windows the fit used.
    pub windows: usize,
}

impl ClockFit {
    /// The host time of device time `device_us`, ns.
    pub fn host_ns(&self, device_us: f64) -> f64 {
        self.anchor_host_ns + (device_us - self.anchor_device_us) * 1e3 * (1.0 + self.drift_ppm * 1e-6)
    }

    /// The offset `host − device` at device time `device_us`, ns.
    pub fn offset_ns(&self, device_us: f64) -> f64 {
        self.host_ns(device_us) - device_us * 1e3
    }
}

/// Estimates a [`ClockFit`] continuously from (device, arrival) pairs.
#[derive(Clone, Debug)]
pub struct ClockEstimator {
    window_us: f64,
    keep: usize,
    minima: VecDeque<(f64, f64)>,
    current: Option<(i64, f64, f64)>,
    min_windows: usize,
}

impl ClockEstimator {
    /// An estimator with windows of `window_s` device seconds, fitting the last `keep` of
    /// them, and reporting a fit once `min_windows` windows are complete.
    pub fn new(window_s: f64, keep: usize, min_windows: usize) -> ClockEstimator {
        ClockEstimator {
            window_us: window_s.max(1e-3) * 1e6,
            keep: keep.max(2),
            minima: VecDeque::new(),
            current: None,
            min_windows: min_windows.max(2),
        }
    }

    /// Adds a sample: data stamped `device_us` by the device arrived at host `host_ns`.
    pub fn push(&mut self, device_us: f64, host_ns: u64) {
        let bin = (device_us / self.window_us).floor() as i64;
        let delay = host_ns as f64 - device_us * 1e3;
        match self.current {
            Some((b, d, h)) if b == bin => {
                if h - d * 1e3 > delay {
                    self.current = Some((bin, device_us, host_ns as f64));
                }
            }
            Some((_, d, h)) => {
                self.minima.push_back((d, h));
                while self.minima.len() > self.keep {
                    self.minima.pop_front();
                }
                self.current = Some((bin, device_us, host_ns as f64));
            }
            None => self.current = Some((bin, device_us, host_ns as f64)),
        }
    }

    /// Forgets everything (after a device reset or a clock jump).
    pub fn reset(&mut self) {
        self.minima.clear();
        self.current = None;
    }

    /// The current fit, once enough windows are complete.
    pub fn fit(&self) -> Option<ClockFit> {
        let n = self.minima.len();
        if n < self.min_windows {
            return None;
        }
        let (d0, h0) = self.minima[n - 1];
        // Least squares of (host − d0·1000 − h0) against (device − d0), in ns and µs.
        let (mut sxx, mut sxy, mut sx, mut sy) = (0.0, 0.0, 0.0, 0.0);
        for &(d, h) in &self.minima {
            let (x, y) = (d - d0, h - h0 - (d - d0) * 1e3);
            sxx += x * x;
            sxy += x * y;
            sx += x;
            sy += y;
        }
        let nf = n as f64;
        let denom = nf * sxx - sx * sx;
        let slope = if denom.abs() > 1e-9 { (nf * sxy - sx * sy) / denom } else { 0.0 };
        let intercept = (sy - slope * sx) / nf;
        // Lower the line onto the envelope: no minimum may lie below it.
        let lowest = self
            .minima
            .iter()
            .map(|&(d, h)| h - h0 - (d - d0) * 1e3 - (intercept + slope * (d - d0)))
            .fold(f64::INFINITY, f64::min);
        Some(ClockFit {
            anchor_host_ns: h0 + intercept + lowest,
            anchor_device_us: d0,
            drift_ppm: slope * 1e3,
            windows: n,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn finds_offset_and_drift_under_one_sided_delays() {
        // Device runs 20 ppm fast and is 3600 s ahead: host = (device − 3.6e9 µs) / (1 + 20e-6).
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut est = ClockEstimator::new(1.0, 60, 5);
        let true_host = |device_us: f64| (device_us - 3.6e9) * 1e3 / (1.0 + 20e-6);
        let mut device = 3.6e9 + 1.0;
        for _ in 0..60_000 {
            device += 1_000.0;
            let delay =
                if rng.random_bool(0.1) { 50_000.0 } else { rng.random_range(0.0..2_000_000.0_f64).powi(2) / 2e6 };
            est.push(device, (true_host(device) + 200_000.0 + delay) as u64);
        }
        let fit = est.fit().unwrap();
        let err_ns = fit.host_ns(device) - (true_host(device) + 200_000.0);
        assert!(err_ns.abs() < 50_000.0, "error {err_ns} ns");
        assert!((fit.drift_ppm + 20.0).abs() < 1.0, "drift {} ppm", fit.drift_ppm);
    }
}
