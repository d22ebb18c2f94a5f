//! Reads a serial port and feeds the board stage; on unplug it keeps trying to reopen the
//! port with exponential backoff (50 ms doubling to 1 s), and tells the stage when the port
//! was lost and when it came back. What waits in the port when it is first opened is
//! discarded (and counted): see [`discard_backlog`].

use std::time::Duration;

use stretchcap_schemas::SharedClock;
use tokio::io::AsyncReadExt;
use tokio::sync::watch;
use tokio_serial::{ClearBuffer, SerialPort, SerialPortBuilderExt, SerialStream};

use crate::board::{PortEvent, SerialBytes};
use stretchcap_actors::Edge;

/// What the source reads from.
#[derive(Clone, Debug, PartialEq)]
pub struct SerialSourceConfig {
    /// The device path.
    pub path: String,
    /// Baud rate.
    pub baud: u32,
    /// First retry delay after a failure.
    pub retry_start: Duration,
    /// Longest retry delay.
    pub retry_max: Duration,
}

impl SerialSourceConfig {
    /// A source for `path` at `baud` with the default backoff.
    pub fn new(path: &str, baud: u32) -> Self {
        SerialSourceConfig {
            path: path.into(),
            baud,
            retry_start: Duration::from_millis(50),
            retry_max: Duration::from_secs(1),
        }
    }
}

/// The serial port could not be opened.
#[derive(Debug, thiserror::Error)]
#[error("opening the serial port {path}: {source}")]
pub struct OpenError {
    /// The device path.
    pub path: String,
    /// Why.
    #[source]
    pub source: tokio_serial::Error,
}

/// Opens `config.path` once and closes it again (inside a Tokio runtime): a command checks
/// that its board is there before it records, where the source itself would keep retrying.
pub fn probe_serial_port(config: &SerialSourceConfig) -> Result<(), OpenError> {
    tokio_serial::new(&config.path, config.baud)
        .open_native_async()
        .map(drop)
        .map_err(|source| OpenError { path: config.path.clone(), source })
}

/// Empties the input buffer of a port the recording has just opened for the first time and
/// says how many bytes it held. A board streams from power-on; what it sent before the
/// recording opened its port (in the demo, the second or so the recorder takes to load its
/// model) waits in the OS buffer, and read now it would arrive as one burst: a second of
/// rounds stamped with one arrival time, which the live latency and the host-time alignment
/// would take for the truth. Those rounds were measured before the take, so they are not
/// part of it. A port reopened during a take keeps what it holds: that is the take's.
fn discard_backlog(port: &SerialStream, path: &str) -> u64 {
    let waiting = port.bytes_to_read().unwrap_or(0);
    match port.clear(ClearBuffer::Input) {
        Ok(()) => u64::from(waiting),
        Err(e) => {
            tracing::warn!("{path}: could not discard what the port held before the take ({e}); reading it");
            0
        }
    }
}

/// Reads `config.path` until `stop` turns true, sending bytes and port events to the stage.
pub async fn run_serial_source(
    config: SerialSourceConfig,
    bytes: Edge<SerialBytes>,
    events: Edge<PortEvent>,
    clock: SharedClock,
    mut stop: watch::Receiver<bool>,
) {
    let mut lost_at: Option<u64> = None;
    let mut delay = config.retry_start;
    let mut buf = vec![0u8; 4096];
    let mut first_open = true;
    while !*stop.borrow() {
        let port = tokio_serial::new(&config.path, config.baud).open_native_async();
        let mut port = match port {
            Ok(p) => p,
            Err(e) => {
                if lost_at.is_none() {
                    let now = clock.now();
                    lost_at = Some(now.0);
                    let _ = events
                        .send(PortEvent::Lost { host_time_ns: now, reason: format!("{}: {e}", config.path) })
                        .await;
                }
                tokio::select! {
                    () = tokio::time::sleep(delay) => {}
                    _ = stop.changed() => {}
                }
                delay = (delay * 2).min(config.retry_max);
                continue;
            }
        };
        let discarded_bytes = if first_open { discard_backlog(&port, &config.path) } else { 0 };
        first_open = false;
        let now = clock.now();
        let after_gap_ns = lost_at.map(|t| now.0.saturating_sub(t));
        let _ = events.send(PortEvent::Opened { host_time_ns: now, after_gap_ns, discarded_bytes }).await;
        delay = config.retry_start;
        loop {
            let read = tokio::select! {
                r = port.read(&mut buf) => r,
                _ = stop.changed() => return,
            };
            match read {
                Ok(n) if n > 0 => {
                    let msg = SerialBytes { host_time_ns: clock.now(), bytes: buf[..n].to_vec() };
                    if bytes.send(msg).await.is_err() {
                        return;
                    }
                }
                other => {
                    let reason = match other {
                        Ok(_) => "end of stream".to_string(),
                        Err(e) => e.to_string(),
                    };
                    let now = clock.now();
                    lost_at = Some(now.0);
                    let _ = events
                        .send(PortEvent::Lost { host_time_ns: now, reason: format!("{}: {reason}", config.path) })
                        .await;
                    break;
                }
            }
        }
    }
}
