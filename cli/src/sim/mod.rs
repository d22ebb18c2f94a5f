//! `stretchcap sim board|mocap|figure`: the emulators live, in real time, for other
//! programs (or `stretchcap record`) to connect to, and a scenario's picture.

use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::Context;
use stretchcap_emulators::live::{BoardPort, BoundMocap, LiveOptions, MocapPorts, run_board};
use stretchcap_emulators::world::WorldSpec;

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
    world: WorldSpec,
    /// The SVG file to write.
    #[arg(long)]
    out: PathBuf,
    /// Sampling step, s.
    #[arg(long, default_value_t = 0.1)]
    step: f64,
    #[command(flatten)]
    json: crate::commands::stdout::JsonFlag,
}

/// Arguments of `sim board`.
#[derive(clap::Args, Debug)]
pub struct BoardArgs {
    #[command(flatten)]
    world: WorldSpec,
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
    world: WorldSpec,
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
    /// Write the take's description here when it starts (as `sim board --take`).
    #[arg(long)]
    take: Option<PathBuf>,
}

/// Runs `sim board`, `sim mocap` or `sim figure`.
pub fn run(cmd: SimCommand) -> anyhow::Result<()> {
    if let SimCommand::Figure(a) = cmd {
        let built = a.world.build()?;
        let svg = stretchcap_sim::figure::scenario_figure(&built.scenario, a.step.max(1e-3))?;
        std::fs::write(&a.out, svg).with_context(|| format!("writing {}", a.out.display()))?;
        if a.json.json {
            let scenario = &built.scenario.spec.name;
            return crate::commands::stdout::emit_json(&serde_json::json!({"wrote": a.out, "scenario": scenario}));
        }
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
    let port = match &args.port {
        Some(path) => {
            eprintln!("board emulator ({}) writing to {}", built.name, path.display());
            BoardPort::Device { path: path.clone(), baud: args.baud }
        }
        None => BoardPort::Pty { link: args.link.clone() },
    };
    let pty = args.port.is_none();
    let options = LiveOptions { speed: args.speed, take: args.take.clone() };
    let stats = run_board(&built, &port, &options, move |name| {
        if pty {
            eprintln!("board emulator on pty {name}");
            println!("{name}");
        }
    })
    .await?;
    eprintln!("board emulator done: {}", serde_json::to_string(&stats)?);
    Ok(())
}

async fn mocap(args: MocapArgs) -> anyhow::Result<()> {
    let built = args.world.build()?;
    let ports = MocapPorts { command: args.command, data: args.data, to: args.to.clone(), multicast: args.multicast };
    let server = BoundMocap::bind(&built, &ports).await?;
    let (command, data) = server.addrs()?;
    eprintln!("mocap emulator ({}) NatNet {}: commands on {command}, data from {data}", built.name, server.version());
    let stats = server.run(&built, &LiveOptions { speed: args.speed, take: args.take.clone() }).await?;
    eprintln!("mocap emulator done: {}", serde_json::to_string(&stats)?);
    Ok(())
}
