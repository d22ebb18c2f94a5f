//! Running a simulated world beside the async runtime.

use stretchcap_sim::{World, WorldEvent};
use tokio::sync::mpsc;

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
