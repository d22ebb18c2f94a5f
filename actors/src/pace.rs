//! Releasing timed events on time: at real time (or a multiple of it) or as fast as they
//! are taken, on tokio's clock so that tests can pause and advance it.

/// How fast an emitter releases events.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pace {
    /// At `speed` × real time (1.0: as the devices would).
    RealTime(f64),
    /// As fast as the receiver takes them.
    Max,
}

/// Releases events at their host times relative to the take's start, on tokio's clock
/// (which tests can pause and advance).
#[derive(Clone, Copy, Debug)]
pub struct Pacer {
    pace: Pace,
    take_start_ns: u64,
    wall_start: tokio::time::Instant,
}

impl Pacer {
    /// A pacer for a take that begins at host time `take_start_ns`, starting now.
    pub fn start(pace: Pace, take_start_ns: u64) -> Pacer {
        Pacer { pace, take_start_ns, wall_start: tokio::time::Instant::now() }
    }

    /// A pacer whose take began at `origin`, the instant a clock's timeline reads zero: a
    /// take described by that clock's wall time is then paced on the same origin, with no
    /// gap between noting the time and starting.
    pub fn started_at(pace: Pace, take_start_ns: u64, origin: std::time::Instant) -> Pacer {
        Pacer { pace, take_start_ns, wall_start: tokio::time::Instant::from_std(origin) }
    }

    /// Waits until the event at host time `host_ns` is due (tokio's timer: up to a
    /// millisecond late).
    pub async fn wait_for(&self, host_ns: u64) {
        if let Some(due) = self.due(host_ns) {
            tokio::time::sleep_until(due).await;
        }
    }

    /// Waits until the event at host time `host_ns` is due, to well under a millisecond:
    /// tokio's timer wakes on whole milliseconds, which at a device rate commensurate with
    /// them (100 Hz) makes every event late by the same fraction of one, a bias a real device
    /// does not have. Sleeps to a millisecond before, then yields until due (at most ~1.5 ms
    /// of wall time, so a paused test clock falls through to the plain sleep).
    pub async fn wait_precisely_for(&self, host_ns: u64) {
        let Some(due) = self.due(host_ns) else { return };
        let early = due.checked_sub(std::time::Duration::from_millis(1)).unwrap_or(due);
        tokio::time::sleep_until(early).await;
        let bound = std::time::Instant::now() + std::time::Duration::from_micros(1500);
        while tokio::time::Instant::now() < due && std::time::Instant::now() < bound {
            tokio::task::yield_now().await;
        }
        tokio::time::sleep_until(due).await;
    }

    /// Whether the event at `host_ns` is due now (always, as fast as taken).
    pub fn is_due(&self, host_ns: u64) -> bool {
        self.due(host_ns).is_none_or(|due| due <= tokio::time::Instant::now())
    }

    /// When the event at `host_ns` is due on tokio's clock (`None`: as fast as taken).
    fn due(&self, host_ns: u64) -> Option<tokio::time::Instant> {
        let Pace::RealTime(speed) = self.pace else { return None };
        let offset_s = host_ns.saturating_sub(self.take_start_ns) as f64 * 1e-9 / speed.max(1e-6);
        Some(self.wall_start + std::time::Duration::from_secs_f64(offset_s))
    }
}
