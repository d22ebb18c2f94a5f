//! `stretchcap sim board` and `stretchcap sim mocap`: the emulators, live and in real time,
//! for other programs (or `stretchcap record`) to connect to.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use anyhow::Context;
use stretchcap_actors::emulators::natnet_server::{NatNetServer, NatNetServerConfig, natnet_event};
use stretchcap_actors::emulators::pace::{Pace, Pacer, spawn_world};
use stretchcap_actors::emulators::serial_emitter::{emit_serial, serial_event};
use stretchcap_actors::{Clock, SystemClock};
use tokio_serial::SerialPortBuilderExt;

use crate::commands::sim_args::{BuiltWorld, WorldArgs};

/// The emulators.
#[derive(clap::Subcommand, Debug)]
pub enum SimCommand {
    /// The sensor board on a serial port: a device path, or a new pty whose path is printed.
    Board(BoardArgs),
    /// The mocap system as a NatNet server on UDP.
    Mocap(MocapArgs),
    /// Draw a scenario (the mesh at its most deformed instant, every cell's stretch over
    /// the take) as SVG.
    Figure(FigureArgs),
}

/// Arguments of `sim figure`.
#[derive(clap::Args, Debug)]
pub struct FigureArgs {
    #[command(flatten)]
    world: WorldArgs,
    /// The SVG file to write.
    #[arg(long)]
    out: PathBuf,
    /// Sampling step, s.
    #[arg(long, default_value_t = 0.1)]
    step: f64,
}

/// Arguments of `sim board`.
#[derive(clap::Args, Debug)]
pub struct BoardArgs {
    #[command(flatten)]
    world: WorldArgs,
    /// Write to this serial device (e.g. one end of a null-modem pair) instead of a new pty.
    #[arg(long)]
    port: Option<PathBuf>,
    /// Baud rate when opening `--port`.
    #[arg(long, default_value_t = 921_600)]
    baud: u32,
    /// Keep a symlink at this path to the pty's current device (a reconnect makes a new pty).
    #[arg(long)]
    link: Option<PathBuf>,
    /// Speed against real time.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Write the take's description here when it starts: the world (scenario, seed,
    /// faults) and the wall-clock instant of its time zero, to align the simulator's truth
    /// with a recording made by another process.
    #[arg(long)]
    take: Option<PathBuf>,
}

/// Arguments of `sim mocap`.
#[derive(clap::Args, Debug)]
pub struct MocapArgs {
    #[command(flatten)]
    world: WorldArgs,
    /// Send every frame to this address (repeatable); clients that send NAT_CONNECT or a
    /// keep-alive to the data port are added too.
    #[arg(long)]
    to: Vec<SocketAddr>,
    /// The command socket (NAT_CONNECT → SERVERINFO).
    #[arg(long, default_value = "127.0.0.1:1510")]
    command: SocketAddr,
    /// The data socket frames are sent from.
    #[arg(long, default_value = "127.0.0.1:1511")]
    data: SocketAddr,
    /// Also multicast frames to this group and port (e.g. 239.255.42.99:1511).
    #[arg(long)]
    multicast: Option<SocketAddr>,
    /// Speed against real time.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Write the take's description here when it starts: the world (scenario, seed,
    /// faults) and the wall-clock instant of its time zero, to align the simulator's truth
    /// with a recording made by another process.
    #[arg(long)]
    take: Option<PathBuf>,
}

/// Runs `sim board` or `sim mocap`.
pub fn run(cmd: SimCommand) -> anyhow::Result<()> {
    if let SimCommand::Figure(a) = cmd {
        let built = a.world.build()?;
        let svg = stretchcap_sim::figure::scenario_figure(&built.scenario, a.step.max(1e-3));
        std::fs::write(&a.out, svg).with_context(|| format!("writing {}", a.out.display()))?;
        println!("{}", a.out.display());
        return Ok(());
    }
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    rt.block_on(async move {
        match cmd {
            SimCommand::Board(a) => board(a).await,
            SimCommand::Mocap(a) => mocap(a).await,
            SimCommand::Figure(_) => Ok(()),
        }
    })
}

async fn board(args: BoardArgs) -> anyhow::Result<()> {
    let built = args.world.build()?;
    let world = built.world()?;
    let start = world.params().start_ns;
    let events = spawn_world(world, serial_event, 4096)?;
    let pacer = start_take(args.speed, start, &built, args.take.as_deref())?;
    let stats = match &args.port {
        Some(path) => {
            let (path, baud) = (path.display().to_string(), args.baud);
            eprintln!("board emulator ({}) writing to {path}", built.name);
            emit_serial(
                events,
                move || tokio_serial::new(&path, baud).open_native_async().map_err(std::io::Error::from),
                pacer,
            )
            .await?
        }
        None => {
            let link = args.link.clone();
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
                    eprintln!("board emulator on pty {name}");
                    println!("{name}");
                    slaves.push(slave);
                    Ok(master)
                },
                pacer,
            )
            .await?
        }
    };
    let (stats, port) = stats;
    eprintln!("board emulator done: {}", serde_json::to_string(&stats)?);
    // Give the reader a moment to drain before the port (a pty) goes away.
    tokio::time::sleep(std::time::Duration::from_secs(2)).await;
    drop(port);
    Ok(())
}

async fn mocap(args: MocapArgs) -> anyhow::Result<()> {
    let built = args.world.build()?;
    let world = built.world()?;
    let start = world.params().start_ns;
    let config = NatNetServerConfig {
        command: args.command,
        data: args.data,
        destinations: args.to.clone(),
        multicast: args.multicast,
        version: built.params.natnet,
    };
    let server =
        NatNetServer::bind(&config).await.with_context(|| format!("binding {} and {}", args.command, args.data))?;
    eprintln!(
        "mocap emulator ({}) NatNet {}.{}: commands on {}, data from {}",
        built.name,
        config.version.major,
        config.version.minor,
        server.command_addr()?,
        server.data_addr()?
    );
    let events = spawn_world(world, natnet_event, 4096)?;
    let pacer = start_take(args.speed, start, &built, args.take.as_deref())?;
    let stats = server.run(events, pacer).await?;
    eprintln!("mocap emulator done: {}", serde_json::to_string(&stats)?);
    Ok(())
}

/// Starts pacing the take at `speed`, first writing its description to `take` if asked: the
/// world, and the wall-clock time (Unix ns) at which host time `start_ns` of the take is due.
fn start_take(speed: f64, start_ns: u64, built: &BuiltWorld, take: Option<&Path>) -> anyhow::Result<Pacer> {
    let clock = SystemClock::new();
    let pacer = Pacer::start(Pace::RealTime(speed), start_ns);
    if let Some(path) = take {
        let json = serde_json::json!({
            "world": built.config_json(),
            "take_start_ns": start_ns,
            "wall_ns_at_take_start": clock.origin_wall().0,
            "speed": speed,
        });
        std::fs::write(path, serde_json::to_string_pretty(&json)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(pacer)
}
