//! A device clock mapped onto the host's monotonic clock.
//!
//! Every sample pairs a device timestamp with the host time the data arrived. Arrival is
//! the true instant plus a delay that is never negative, so the mapping runs along the lower
//! envelope of the samples (as Lab Streaming Layer estimates its offsets): per window of
//! device time the sample with the least apparent delay is kept, and a line
//! `host = offset + (1 + drift) · device` is fitted to those minima over the most recent
//! windows: the line below every minimum that is closest to them in sum (the linear
//! program of Moon, Skelly and Towsley, "Estimation and removal of clock skew from network
//! delay measurements", 1999). Its solution is the lower convex hull's edge above the mean
//! device time, so windows whose minima were delayed (a burst after a stall, a busy host)
//! do not move it at all, where least squares would tilt the drift.
//!
//! A device clock that jumps (a restarted mocap server, a board whose clock was set) is
//! detected, and the estimator starts over: a sample whose device time runs backwards by
//! more than the tolerance (a reordered datagram runs back by milliseconds), or
//! that arrived more than [`JUMP_TOLERANCE_NS`] before the fitted line allows (arrivals are
//! never early, so its clock leapt forward). A host stall only makes arrivals late, so it
//! is never taken for a jump.

use std::collections::VecDeque;

/// How far a sample may arrive before the fitted line, or its device time run backwards,
/// before the clock counts as jumped, ns.
pub const JUMP_TOLERANCE_NS: f64 = 1e9;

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
    last_device_us: Option<f64>,
    /// The fit of `minima`, computed when they change (`fit` is asked for on every sample
    /// and every round; the hull over `keep` minima was the graph's costliest step).
    fitted: Option<ClockFit>,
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
            last_device_us: None,
            fitted: None,
        }
    }

    /// Adds a sample: data stamped `device_us` by the device arrived at host `host_ns`.
    /// Returns whether the device clock jumped there (the estimator then started over from
    /// this sample).
    pub fn push(&mut self, device_us: f64, host_ns: u64) -> bool {
        let backwards = self.last_device_us.is_some_and(|last| device_us < last - JUMP_TOLERANCE_NS * 1e-3);
        let early = self.fit().is_some_and(|f| (host_ns as f64) < f.host_ns(device_us) - JUMP_TOLERANCE_NS);
        let jumped = backwards || early;
        if jumped {
            self.reset();
        }
        self.last_device_us = Some(self.last_device_us.map_or(device_us, |l| l.max(device_us)));
        self.add(device_us, host_ns);
        jumped
    }

    fn add(&mut self, device_us: f64, host_ns: u64) {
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
                self.fitted = self.compute_fit();
                self.current = Some((bin, device_us, host_ns as f64));
            }
            None => self.current = Some((bin, device_us, host_ns as f64)),
        }
    }

    /// Forgets everything (after a device reset or a clock jump).
    pub fn reset(&mut self) {
        self.minima.clear();
        self.fitted = None;
        self.current = None;
        self.last_device_us = None;
    }

    /// The current fit, once enough windows are complete.
    pub fn fit(&self) -> Option<ClockFit> {
        self.fitted
    }

    fn compute_fit(&self) -> Option<ClockFit> {
        let n = self.minima.len();
        if n < self.min_windows {
            return None;
        }
        let (d0, h0) = self.minima[n - 1];
        // Residuals against nominal rate, relative to the newest minimum: x in µs, y in ns.
        let points: Vec<(f64, f64)> = self.minima.iter().map(|&(d, h)| (d - d0, h - h0 - (d - d0) * 1e3)).collect();
        let hull = lower_hull(&points);
        let mean_x = points.iter().map(|p| p.0).sum::<f64>() / n as f64;
        let (slope, (px, py)) = match hull.windows(2).find(|e| e[1].0 >= mean_x) {
            Some(&[a, b]) if b.0 > a.0 => ((b.1 - a.1) / (b.0 - a.0), a),
            _ => (0.0, hull.iter().copied().fold((0.0, f64::INFINITY), |m, p| if p.1 < m.1 { p } else { m })),
        };
        let intercept = py - slope * px;
        Some(ClockFit { anchor_host_ns: h0 + intercept, anchor_device_us: d0, drift_ppm: slope * 1e3, windows: n })
    }
}

/// The lower convex hull of `points` sorted by x (Andrew's monotone chain).
fn lower_hull(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut hull: Vec<(f64, f64)> = Vec::with_capacity(points.len());
    for &p in points {
        while let [.., a, b] = hull[..] {
            // Drop `b` unless a → b → p turns left (counter-clockwise).
            if (b.0 - a.0) * (p.1 - a.1) - (b.1 - a.1) * (p.0 - a.0) <= 0.0 {
                hull.pop();
            } else {
                break;
            }
        }
        hull.push(p);
    }
    hull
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

    #[test]
    fn windows_delayed_by_a_stall_do_not_tilt_the_drift() {
        // The first two seconds arrive late (a sender that caught up after a stall), as
        // when a recorder opens a port whose writer had blocked; then 1 ms-spaced samples
        // with 50–300 µs of delay.
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut est = ClockEstimator::new(1.0, 30, 5);
        let mut device = 0.0;
        for i in 0..6_000 {
            device += 1_000.0;
            let stall = if i < 2_000 { 30_000_000.0 - f64::from(i) * 10_000.0 } else { 0.0 };
            let delay = 50_000.0 + rng.random_range(0.0..250_000.0) + stall;
            est.push(device, (device * 1e3 + delay) as u64);
        }
        let fit = est.fit().unwrap();
        assert!(fit.drift_ppm.abs() < 20.0, "drift {} ppm", fit.drift_ppm);
        let err_ns = fit.host_ns(device) - device * 1e3 - 50_000.0;
        assert!(err_ns.abs() < 20_000.0, "error {err_ns} ns");
    }

    #[test]
    fn a_clock_that_jumps_is_detected_and_fitted_anew_but_a_stall_is_not_a_jump() {
        let mut est = ClockEstimator::new(1.0, 30, 5);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut jumps = Vec::new();
        // 20 s of device clock = host − 5 s, then a restart (device time back to 0 at host 25 s),
        // then a forward leap of 100 s at host 45 s; a 3 s host stall at host 35 s.
        let mut host = 5.0e9;
        let mut i = 0;
        while host < 60.0e9 {
            host += 1e6;
            i += 1;
            let device_us = if host < 25.0e9 {
                (host - 5.0e9) * 1e-3
            } else if host < 45.0e9 {
                (host - 25.0e9) * 1e-3
            } else {
                (host - 25.0e9) * 1e-3 + 100.0e6
            };
            let stall = if (35.0e9..38.0e9).contains(&host) { 38.0e9 - host } else { 0.0 };
            let arrival = host + 100_000.0 + rng.random_range(0.0..200_000.0) + stall;
            if est.push(device_us, arrival as u64) {
                jumps.push((i, host));
            }
        }
        assert_eq!(jumps.len(), 2, "{jumps:?}");
        assert!((jumps[0].1 - 25.0e9).abs() < 2e6 && (jumps[1].1 - 45.0e9).abs() < 2e6, "{jumps:?}");
        let fit = est.fit().unwrap();
        let device_now = (host - 25.0e9) * 1e-3 + 100.0e6;
        assert!((fit.host_ns(device_now) - host - 100_000.0).abs() < 50_000.0);
    }
}
