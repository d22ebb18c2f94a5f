//! The board emulator on a serial line: the board's frames written, in real time, to a
//! serial port (a user's device path, or a pty pair made with `SerialStream::pair`), with the
//! simulated link outages closing and reopening the port.

use stretchcap_sim::{FaultKind, WorldEvent};
use tokio::io::{AsyncWrite, AsyncWriteExt};
use tokio::sync::mpsc;

use stretchcap_actors::Pacer;

/// What the emitter did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct SerialEmitterStats {
    /// Board frames written.
    pub frames: u64,
    /// Bytes written.
    pub bytes: u64,
    /// Link outages (the port closed).
    pub link_downs: u64,
    /// Board resets.
    pub resets: u64,
}

/// Whether an event concerns the serial emitter.
pub fn serial_event(e: &WorldEvent) -> bool {
    matches!(
        e,
        WorldEvent::Serial { .. }
            | WorldEvent::Fault { kind: FaultKind::LinkDown | FaultKind::LinkUp | FaultKind::BoardReset, .. }
    )
}

/// Writes the world's serial events to the port `open` returns, reopening it after each
/// simulated outage, paced by `pacer`; ends when the take does, and hands back the port
/// still open: closing a pty's master discards what the reader has not read yet.
pub async fn emit_serial<W, F>(
    mut events: mpsc::Receiver<WorldEvent>,
    mut open: F,
    pacer: Pacer,
) -> std::io::Result<(SerialEmitterStats, Option<W>)>
where
    W: AsyncWrite + Unpin,
    F: FnMut() -> std::io::Result<W>,
{
    let mut stats = SerialEmitterStats::default();
    let mut port = Some(open()?);
    while let Some(event) = events.recv().await {
        pacer.wait_for(event.host_time_ns()).await;
        match event {
            WorldEvent::Serial { bytes, .. } => {
                if let Some(p) = port.as_mut() {
                    p.write_all(&bytes).await?;
                    p.flush().await?;
                    stats.frames += 1;
                    stats.bytes += bytes.len() as u64;
                }
            }
            WorldEvent::Fault { kind: FaultKind::LinkDown, .. } => {
                stats.link_downs += 1;
                port = None;
            }
            WorldEvent::Fault { kind: FaultKind::LinkUp, .. } => port = Some(open()?),
            WorldEvent::Fault { kind: FaultKind::BoardReset, .. } => stats.resets += 1,
            _ => {}
        }
    }
    Ok((stats, port))
}
