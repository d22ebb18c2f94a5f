//! When a live reconstructor warms its path between rounds. A round that comes after
//! ~125 ms of idleness finds the model's weights and the mesh step's matrices evicted by
//! everything else the machine ran meanwhile (the emulators, the recorders, other guests of
//! the VM): in the paper-size demo the prediction then took 0.8 ms
//! and the mesh step 0.7 ms, against 0.3 and 0.2 ms back to back in `bench live`. So, from
//! a little before the soonest the next round can come until it is overdue, the stage runs
//! the last round's work again every few milliseconds and throws it away
//! ([`stretchcap_reconstruct::Reconstructor::warm`]).
//!
//! Warm-ups a few milliseconds apart help where one long before does not: `bench live
//! --idle-ms` times frames after idling, with nothing else running, and the paper-size q8
//! frame took 0.93 ms back to back, 1.19 ms after 1 ms idle, 1.34 ms after 2, 1.55 ms after
//! 4 and 1.93 ms after 125 ms (on this project's 2-core VM, where other guests share the
//! physical cores and their caches). Keeping the cores from halting instead (a thread per
//! core spinning under SCHED_IDLE through the window) bought nothing there: 1.69 against
//! 1.57 ms after 125 ms idle, so what the frame pays for is the data it left, not a
//! sleeping core.
//!
//! The board's rounds do not come on a fixed beat: a round lasts as long as its cells'
//! NE555 periods add up to (110–139 ms between rounds in a demo take), so the window is
//! drawn from the gaps between recent rounds.

use std::collections::VecDeque;

/// Gaps between rounds the window is drawn from.
pub const RECENT_ROUNDS: usize = 16;

/// Warming starts this long before the soonest the next round can come (the last round plus
/// the shortest recent gap), ns.
pub const LEAD_NS: u64 = 5_000_000;

/// Between two warm-ups, ns. A warm-up of the paper-size q8 model takes 0.6–1 ms of both
/// cores, so a round comes in the middle of one about a third of the time and waits for
/// its end, and a window of ~30 ms costs about a tenth of the machine; 4 ms apart cost half
/// that and warmed half as well (the demo's median 1.34 and 1.58 ms against 1.50–1.62 ms
/// without warm-ups).
pub const EVERY_NS: u64 = 2_000_000;

/// The host times of recent rounds and the warm-up window they give.
#[derive(Clone, Debug, Default)]
pub struct WarmUpWindow {
    recent: VecDeque<u64>,
}

impl WarmUpWindow {
    /// Notes a round that came at `host_time_ns` (a board reset starts the history over:
    /// call [`WarmUpWindow::clear`]).
    pub fn round(&mut self, host_time_ns: u64) {
        if self.recent.back().is_some_and(|&t| host_time_ns <= t) {
            self.recent.clear();
        }
        self.recent.push_back(host_time_ns);
        if self.recent.len() > RECENT_ROUNDS + 1 {
            self.recent.pop_front();
        }
    }

    /// Forgets the history (after a board reset).
    pub fn clear(&mut self) {
        self.recent.clear();
    }

    /// Host times of the warm-ups until the next round, from [`LEAD_NS`] before the soonest
    /// it can come to the latest it came in the recent gaps (overdue after that: the board
    /// has stopped or paused, and warming would only burn the cores); empty before two
    /// rounds.
    pub fn times(&self) -> Vec<u64> {
        let Some(&last) = self.recent.back() else {
            return Vec::new();
        };
        let gaps = self.recent.iter().zip(self.recent.iter().skip(1)).map(|(a, b)| b - a);
        let Some((shortest, longest)) =
            gaps.fold(None, |acc: Option<(u64, u64)>, g| Some(acc.map_or((g, g), |(lo, hi)| (lo.min(g), hi.max(g)))))
        else {
            return Vec::new();
        };
        let (from, until) = (last + shortest.saturating_sub(LEAD_NS), last + longest);
        (from..=until).step_by(EVERY_NS as usize).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn the_window_runs_from_before_the_soonest_round_to_the_latest() {
        let mut w = WarmUpWindow::default();
        assert!(w.times().is_empty());
        w.round(1000 * MS);
        assert!(w.times().is_empty(), "one round gives no gap");
        for t in [1120, 1250, 1380] {
            w.round(t * MS);
        }
        // Gaps 120, 130, 130 ms: from 1380 + 120 − 5 to 1380 + 130, every 2 ms.
        let times = w.times();
        assert_eq!(times.first(), Some(&(1495 * MS)));
        assert_eq!(times.last(), Some(&(1509 * MS)));
        assert_eq!(times.len(), 8);
        assert!(times.windows(2).all(|p| p[1] - p[0] == EVERY_NS));
    }

    #[test]
    fn old_gaps_leave_the_window_and_a_reset_or_a_step_back_starts_over() {
        let mut w = WarmUpWindow::default();
        w.round(0);
        w.round(50 * MS); // a short gap, soon forgotten
        for k in 1..=RECENT_ROUNDS as u64 {
            w.round(50 * MS + k * 100 * MS);
        }
        let last = 50 * MS + RECENT_ROUNDS as u64 * 100 * MS;
        assert_eq!(w.times().first(), Some(&(last + 95 * MS)));
        w.round(last - 1);
        assert!(w.times().is_empty(), "a round earlier than the last starts the history over");
        w.round(last + 200 * MS);
        w.clear();
        assert!(w.times().is_empty());
    }
}
