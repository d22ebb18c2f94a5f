//! The one injectable clock. Stage code never reads `Instant::now` or `SystemTime::now`;
//! it asks a [`Clock`], so tests and deterministic replays can drive time by hand.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use crate::time::{HostTimeNs, WallTimeNs};

/// A source of host time: a monotonic timeline plus the wall time of its origin.
pub trait Clock: Send + Sync + std::fmt::Debug {
    /// Now, on the monotonic host timeline.
    fn now(&self) -> HostTimeNs;
    /// The wall-clock time at which the monotonic timeline reads zero.
    fn origin_wall(&self) -> WallTimeNs;
}

/// A clock shared between stages.
pub type SharedClock = Arc<dyn Clock>;

/// The real clock: `Instant` for the timeline, the system time once, at construction.
#[derive(Debug)]
pub struct SystemClock {
    origin: Instant,
    origin_wall: WallTimeNs,
}

impl SystemClock {
    /// A clock whose timeline starts now. The wall time is read between two monotonic
    /// readings, a few times, and the tightest pair kept (its midpoint is the origin): a
    /// thread preempted between the two reads on a busy host would otherwise misplace the
    /// timeline on the wall clock by a whole time slice (4 ms seen on a loaded 2-core host),
    /// and every cross-process comparison of recordings with it.
    pub fn new() -> Self {
        let pair = || {
            let before = Instant::now();
            let wall = wall_now_ns();
            let gap = Instant::now().duration_since(before);
            (gap, before + gap / 2, wall)
        };
        let mut best = pair();
        for _ in 1..PAIRING_TRIES {
            if best.0 < PAIRING_GOOD_ENOUGH {
                break;
            }
            let next = pair();
            if next.0 < best.0 {
                best = next;
            }
        }
        let (_, origin, wall) = best;
        Self { origin, origin_wall: WallTimeNs(wall) }
    }

    /// A shareable system clock.
    pub fn shared() -> SharedClock {
        Arc::new(Self::new())
    }

    /// The instant the timeline reads zero, for timers that must run on the same origin.
    pub fn origin(&self) -> Instant {
        self.origin
    }
}

/// Readings of (monotonic, wall, monotonic) taken at most to pair the two clocks.
const PAIRING_TRIES: usize = 16;
/// A bracket this tight ends the pairing early: far below any timestamp we compare.
const PAIRING_GOOD_ENOUGH: std::time::Duration = std::time::Duration::from_micros(20);

/// The wall-clock time now, Unix ns (0 before 1970, saturated after 2262).
fn wall_now_ns() -> i64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX)).unwrap_or(0)
}

impl Default for SystemClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for SystemClock {
    fn now(&self) -> HostTimeNs {
        HostTimeNs(u64::try_from(self.origin.elapsed().as_nanos()).unwrap_or(u64::MAX))
    }

    fn origin_wall(&self) -> WallTimeNs {
        self.origin_wall
    }
}

/// A clock that only moves when told to: for tests and deterministic re-simulation.
#[derive(Debug, Clone, Default)]
pub struct ManualClock {
    now_ns: Arc<AtomicU64>,
    origin_wall: WallTimeNs,
}

impl ManualClock {
    /// A manual clock reading `start`, whose origin is at wall time `origin_wall`.
    pub fn new(start: HostTimeNs, origin_wall: WallTimeNs) -> Self {
        Self { now_ns: Arc::new(AtomicU64::new(start.0)), origin_wall }
    }

    /// Move the clock forward by `ns` nanoseconds.
    pub fn advance_ns(&self, ns: u64) {
        self.now_ns.fetch_add(ns, Ordering::SeqCst);
    }

    /// Set the clock to `t` (which may not move it backwards).
    pub fn set(&self, t: HostTimeNs) {
        self.now_ns.fetch_max(t.0, Ordering::SeqCst);
    }

    /// This clock as a [`SharedClock`] (sharing the same time).
    pub fn shared(&self) -> SharedClock {
        Arc::new(self.clone())
    }
}

impl Clock for ManualClock {
    fn now(&self) -> HostTimeNs {
        HostTimeNs(self.now_ns.load(Ordering::SeqCst))
    }

    fn origin_wall(&self) -> WallTimeNs {
        self.origin_wall
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn manual_clock_moves_only_forward() {
        let clock = ManualClock::new(HostTimeNs(10), WallTimeNs(0));
        let shared = clock.shared();
        clock.advance_ns(5);
        assert_eq!(shared.now(), HostTimeNs(15));
        clock.set(HostTimeNs(3));
        assert_eq!(shared.now(), HostTimeNs(15));
        clock.set(HostTimeNs(30));
        assert_eq!(shared.now(), HostTimeNs(30));
    }

    #[test]
    fn system_clock_is_monotonic() {
        let clock = SystemClock::new();
        let a = clock.now();
        let b = clock.now();
        assert!(b >= a);
        assert!(clock.origin_wall().0 > 0);
    }
}
