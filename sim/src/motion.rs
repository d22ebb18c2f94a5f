//! Smooth, aperiodic, seeded motion signals: the joint angles and inflation levels that drive
//! the deformation scenarios.

use rand::Rng;

/// The shortest time a signal takes to ease into a pause at rest and out of it, s.
pub const PAUSE_EASE_S: f64 = 1.0;

/// A smooth random signal: keyframes at random intervals with values drawn uniformly from a
/// range, joined by smoothstep easing (zero velocity at each keyframe, like a limb that
/// moves, slows and turns back). Values stay inside the range.
#[derive(Clone, Debug, PartialEq)]
pub struct SmoothSignal {
    keys: Vec<(f64, f64)>,
}

impl SmoothSignal {
    /// A signal covering `[0, duration_s]`, keyframes every `mean_interval_s` on average
    /// (uniform in 0.5–1.5× of it), values uniform in `[lo, hi]`, starting at `start`.
    pub fn new<R: Rng + ?Sized>(
        rng: &mut R,
        duration_s: f64,
        mean_interval_s: f64,
        lo: f64,
        hi: f64,
        start: f64,
    ) -> Self {
        let interval = mean_interval_s.max(1e-3);
        let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        let mut keys = vec![(0.0, start.clamp(lo, hi))];
        let mut t = 0.0;
        while t <= duration_s {
            t += interval * rng.random_range(0.5..1.5);
            let v = if hi > lo { rng.random_range(lo..=hi) } else { lo };
            keys.push((t, v));
        }
        SmoothSignal { keys }
    }

    /// The signal at time `t_s` (held at its last keyframe past the end).
    pub fn value(&self, t_s: f64) -> f64 {
        let i = self.keys.partition_point(|k| k.0 <= t_s);
        match (i.checked_sub(1).map(|j| self.keys[j]), self.keys.get(i)) {
            (Some((t0, v0)), Some(&(t1, v1))) => {
                let u = ((t_s - t0) / (t1 - t0)).clamp(0.0, 1.0);
                v0 + (v1 - v0) * u * u * (3.0 - 2.0 * u)
            }
            (Some((_, v)), None) => v,
            (None, Some(&(_, v))) => v,
            (None, None) => 0.0,
        }
    }

    /// The same signal held at `rest` through each of `pauses` (`[start, end]`, s): keyframes
    /// at `rest` at both ends of a pause, and none within [`PAUSE_EASE_S`] of it, so the
    /// motion eases into the pause and out of it over at least that long.
    pub fn paused(mut self, pauses: &[[f64; 2]], rest: f64) -> SmoothSignal {
        if pauses.is_empty() {
            return self;
        }
        self.keys.retain(|k| !pauses.iter().any(|p| k.0 > p[0] - PAUSE_EASE_S && k.0 < p[1] + PAUSE_EASE_S));
        self.keys.extend(pauses.iter().flat_map(|p| [(p[0], rest), (p[1], rest)]));
        self.keys.sort_by(|a, b| a.0.total_cmp(&b.0));
        self
    }

    /// Where the signal is at `t_s` within the span of its keyframes, 0 to 1 (0 when flat).
    pub fn fraction(&self, t_s: f64) -> f64 {
        let (lo, hi) = self.keys.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), k| (l.min(k.1), h.max(k.1)));
        if hi > lo { ((self.value(t_s) - lo) / (hi - lo)).clamp(0.0, 1.0) } else { 0.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn a_paused_signal_holds_rest_through_each_pause_and_eases_in_and_out() {
        let s = SmoothSignal::new(&mut ChaCha8Rng::seed_from_u64(9), 60.0, 2.0, 0.0, 1.0, 0.0);
        let p = s.clone().paused(&[[10.0, 13.0], [40.0, 42.5]], 0.0);
        for k in 0..=30 {
            assert_eq!(p.value(10.0 + 0.1 * k as f64), 0.0);
        }
        assert_eq!(p.value(41.0), 0.0);
        // Outside a pause and its easing it is the signal as drawn.
        for t in [2.0, 5.5, 20.0, 33.3, 50.0] {
            assert_eq!(p.value(t), s.value(t), "at {t} s");
        }
        // It eases: no faster than 1.5·(range)/PAUSE_EASE_S.
        let mut prev = p.value(0.0);
        for k in 1..60_000 {
            let v = p.value(k as f64 * 1e-3);
            assert!((v - prev).abs() <= 1e-3 * 1.5 / PAUSE_EASE_S + 1e-12, "jump at {k}");
            prev = v;
        }
        assert_eq!(s.clone().paused(&[], 0.0), s);
    }

    #[test]
    fn stays_in_range_is_continuous_and_reproducible() {
        let make = || SmoothSignal::new(&mut ChaCha8Rng::seed_from_u64(5), 60.0, 2.0, 0.2, 0.8, 0.5);
        let s = make();
        assert_eq!(s, make());
        let mut prev = s.value(0.0);
        assert!((prev - 0.5).abs() < 1e-12);
        for k in 1..60_000 {
            let v = s.value(k as f64 * 1e-3);
            assert!((0.2..=0.8).contains(&v));
            // Largest slope of smoothstep is 1.5·Δv/Δt ≤ 1.5·0.6/1.0 per s.
            assert!((v - prev).abs() <= 1e-3 * 0.9 + 1e-12, "jump at {k}");
            prev = v;
        }
    }
}
