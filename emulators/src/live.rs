//! The emulators live, in real time (or a multiple of it): the board on a serial device or
//! a new pty, the mocap as a NatNet server. `stretchcap sim board|mocap`, the demo and the
//! capture service's `[emulators]` all run them through these two functions.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use stretchcap_actors::{Clock, Pace, Pacer, SystemClock};
use tokio_serial::SerialPortBuilderExt;

use crate::natnet_server::{NatNetServer, NatNetServerConfig, NatNetServerStats, natnet_event};
use crate::serial_emitter::{SerialEmitterStats, emit_serial, serial_event};
use crate::world::BuiltWorld;
use crate::world_thread::spawn_world;

/// Why a live emulator stopped.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// A port, pty, socket or file could not be opened or written.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// Why it failed.
        source: std::io::Error,
    },
}

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> LiveError {
    let what = what.into();
    move |source| LiveError::Io { what, source }
}

/// Where the board emulator writes.
#[derive(Clone, Debug)]
pub enum BoardPort {
    /// An existing serial device (e.g. one end of a null-modem pair), opened at `baud`.
    Device {
        /// The device path.
        path: PathBuf,
        /// Baud rate.
        baud: u32,
    },
    /// A new pty for every connection; `link`, if given, is kept as a symlink to it.
    Pty {
        /// The symlink to keep.
        link: Option<PathBuf>,
    },
}

/// How a live emulator runs.
#[derive(Clone, Debug)]
pub struct LiveOptions {
    /// Speed against real time.
    pub speed: f64,
    /// Write the take's description here when it starts: the world, and the wall-clock
    /// instant of its time zero, to align the simulator's truth with a recording.
    pub take: Option<PathBuf>,
}

/// Runs the board emulator of `built` to the end of its take; `on_port` hears of every pty
/// made (its device path) or of the device opened.
pub async fn run_board(
    built: &BuiltWorld,
    port: &BoardPort,
    options: &LiveOptions,
    on_port: impl Fn(&str) + Send + 'static,
) -> Result<SerialEmitterStats, LiveError> {
    let world = built.world();
    let start = world.params().start_ns;
    let events = spawn_world(world, serial_event, 4096).map_err(io("starting the world thread"))?;
    let pacer = start_take(options, start, built)?;
    let (stats, port) = match port {
        BoardPort::Device { path, baud } => {
            let (name, baud) = (path.display().to_string(), *baud);
            on_port(&name);
            emit_serial(
                events,
                move || tokio_serial::new(&name, baud).open_native_async().map_err(std::io::Error::from),
                pacer,
            )
            .await
            .map_err(io(format!("writing to {}", path.display())))?
        }
        BoardPort::Pty { link } => {
            let link = link.clone();
            // The slave ends stay open so that the pty lives while nobody has it open.
            let mut slaves = Vec::new();
            emit_serial(
                events,
                move || {
                    let (master, slave) = tokio_serial::SerialStream::pair().map_err(std::io::Error::from)?;
                    let name = tokio_serial::SerialPort::name(&slave).unwrap_or_default();
                    if let Some(link) = &link {
                        let _ = std::fs::remove_file(link);
                        std::os::unix::fs::symlink(&name, link)?;
                    }
                    on_port(&name);
                    slaves.push(slave);
                    Ok(master)
                },
                pacer,
            )
            .await
            .map_err(io("writing to the pty"))?
        }
    };
    // Give the reader a moment to drain before the port (a pty) goes away.
    tokio::time::sleep(std::time::Duration::from_secs(2)).await;
    drop(port);
    Ok(stats)
}

/// Where the mocap emulator serves.
#[derive(Clone, Debug)]
pub struct MocapPorts {
    /// The command socket (NAT_CONNECT → SERVERINFO).
    pub command: SocketAddr,
    /// The data socket frames are sent from.
    pub data: SocketAddr,
    /// Every frame also goes to these addresses.
    pub to: Vec<SocketAddr>,
    /// Also multicast frames to this group and port.
    pub multicast: Option<SocketAddr>,
}

/// A bound mocap emulator, before it runs.
pub struct BoundMocap {
    server: NatNetServer,
    config: NatNetServerConfig,
}

impl BoundMocap {
    /// Binds the NatNet server of `built` at `ports`.
    pub async fn bind(built: &BuiltWorld, ports: &MocapPorts) -> Result<BoundMocap, LiveError> {
        let config = NatNetServerConfig {
            command: ports.command,
            data: ports.data,
            destinations: ports.to.clone(),
            multicast: ports.multicast,
            version: built.params.natnet,
        };
        let server =
            NatNetServer::bind(&config).await.map_err(io(format!("binding {} and {}", ports.command, ports.data)))?;
        Ok(BoundMocap { server, config })
    }

    /// Its command and data addresses.
    pub fn addrs(&self) -> Result<(SocketAddr, SocketAddr), LiveError> {
        let c = self.server.command_addr().map_err(io("reading the command address"))?;
        let d = self.server.data_addr().map_err(io("reading the data address"))?;
        Ok((c, d))
    }

    /// The NatNet version it speaks, `MAJOR.MINOR`.
    pub fn version(&self) -> String {
        format!("{}.{}", self.config.version.major, self.config.version.minor)
    }

    /// Serves the take of `built` to its end.
    pub async fn run(self, built: &BuiltWorld, options: &LiveOptions) -> Result<NatNetServerStats, LiveError> {
        let world = built.world();
        let start = world.params().start_ns;
        let events = spawn_world(world, natnet_event, 4096).map_err(io("starting the world thread"))?;
        let pacer = start_take(options, start, built)?;
        self.server.run(events, pacer).await.map_err(io("serving NatNet"))
    }
}

/// Starts pacing the take, first writing its description to `options.take` if asked: the
/// world, and the wall-clock time (Unix ns) at which host time `start_ns` of the take is due.
fn start_take(options: &LiveOptions, start_ns: u64, built: &BuiltWorld) -> Result<Pacer, LiveError> {
    let clock = SystemClock::new();
    let pacer = Pacer::started_at(Pace::RealTime(options.speed), start_ns, clock.origin());
    if let Some(path) = &options.take {
        write_take(path, built, start_ns, clock.origin_wall().0, options.speed)?;
    }
    Ok(pacer)
}

fn write_take(path: &Path, built: &BuiltWorld, start_ns: u64, wall_ns: i64, speed: f64) -> Result<(), LiveError> {
    let json = serde_json::json!({
        "world": built.config_json(),
        "take_start_ns": start_ns,
        "wall_ns_at_take_start": wall_ns,
        "speed": speed,
    });
    let what = format!("writing {}", path.display());
    let text =
        serde_json::to_string_pretty(&json).map_err(|e| LiveError::Io { what: what.clone(), source: e.into() })?;
    std::fs::write(path, text).map_err(io(what))
}
