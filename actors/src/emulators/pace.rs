//! Running a simulated world beside the async runtime and releasing its events on time.

use stretchcap_sim::{World, WorldEvent};
use tokio::sync::mpsc;

/// How fast an emitter releases events.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pace {
    /// At `speed` × real time (1.0: as the devices would).
    RealTime(f64),
    /// As fast as the receiver takes them.
    Max,
}

/// Runs `world` on its own thread and sends the events `keep` selects into a bounded
/// channel of `capacity`; the thread ends when the take ends or the receiver is dropped.
pub fn spawn_world(
    mut world: World,
    keep: fn(&WorldEvent) -> bool,
    capacity: usize,
) -> std::io::Result<mpsc::Receiver<WorldEvent>> {
    let (tx, rx) = mpsc::channel(capacity.max(1));
    std::thread::Builder::new().name("sim-world".into()).spawn(move || {
        while let Some(e) = world.next_event() {
            if keep(&e) && tx.blocking_send(e).is_err() {
                break;
            }
        }
    })?;
    Ok(rx)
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
