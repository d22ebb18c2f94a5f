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

    /// Waits until the event at host time `host_ns` is due.
    pub async fn wait_for(&self, host_ns: u64) {
        if let Pace::RealTime(speed) = self.pace {
            let offset_s = host_ns.saturating_sub(self.take_start_ns) as f64 * 1e-9 / speed.max(1e-6);
            tokio::time::sleep_until(self.wall_start + std::time::Duration::from_secs_f64(offset_s)).await;
        }
    }
}
