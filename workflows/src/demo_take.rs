//! One take of the demo through the real capture path: the board emulator on a new pty and
//! the mocap emulator as a NatNet server on UDP loopback, each on its own thread, recorded
//! by [`capture`] through the serial port and the NatNet client as a lab's devices would be.

use std::path::{Path, PathBuf};
use std::time::Duration;

use stretchcap_emulators::live::{BoardPort, BoundMocap, LiveError, LiveOptions, MocapPorts, run_board};
use stretchcap_emulators::world::WorldSpec;

use crate::record::{RecordSpec, capture};
use crate::{Context, Observer, Quiet, bail};

/// What a take is.
pub struct TakeSpec<'a> {
    /// Scenario name.
    pub scenario: &'a str,
    /// The world's seed.
    pub seed: u64,
    /// Seconds recorded.
    pub seconds: f64,
    /// The session directory.
    pub out: &'a Path,
    /// Reconstruct live with this model.
    pub model: Option<&'a Path>,
    /// The sensor layout file of the scenario.
    pub layout: &'a Path,
}

/// The emulators' thread; it ends with the first emulator's failure, if one failed.
type Emulators = std::thread::JoinHandle<Option<String>>;

/// Runs the emulators of `world` until the take ends or `stop` is set: the board on a pty
/// linked at `link`, the mocap bound at `command` (and sending from `data`).
fn start_emulators(
    world: WorldSpec,
    link: PathBuf,
    command: std::net::SocketAddr,
    data: std::net::SocketAddr,
) -> crate::Result<(Emulators, tokio::sync::watch::Sender<bool>)> {
    let (stop_tx, mut stop) = tokio::sync::watch::channel(false);
    let built = world.build()?;
    let rt = crate::runtime()?;
    let mocap =
        rt.block_on(BoundMocap::bind(&built, &MocapPorts { command, data, to: Vec::new(), multicast: None }))?;
    let thread = std::thread::Builder::new()
        .name("demo-emulators".into())
        .spawn(move || {
            let options = LiveOptions { speed: 1.0, take: None };
            rt.block_on(async {
                let port = BoardPort::Pty { link: Some(link) };
                let board = run_board(&built, &port, &options, |_| {});
                let mocap = mocap.run(&built, &options);
                tokio::select! {
                    (board, mocap) = async { tokio::join!(board, mocap) } => {
                        let failed = |what: &str, e: LiveError| format!("the {what} emulator failed: {e}");
                        board.err().map(|e| failed("board", e)).or_else(|| mocap.err().map(|e| failed("mocap", e)))
                    }
                    _ = stop.changed() => None,
                }
            })
        })
        .context("starting the emulators' thread")?;
    Ok((thread, stop_tx))
}

fn free_udp_port() -> crate::Result<u16> {
    Ok(std::net::UdpSocket::bind("127.0.0.1:0")?.local_addr()?.port())
}

/// Records the take and returns its session directory.
pub fn record_take(t: &TakeSpec<'_>) -> crate::Result<PathBuf> {
    let work = t.out.with_extension("emulators");
    std::fs::create_dir_all(&work).with_context(|| format!("creating {}", work.display()))?;
    let link = work.join("board-tty");
    let _ = std::fs::remove_file(&link);
    let (command, data) = (free_udp_port()?, free_udp_port()?);
    // The emulators run a little longer than the recording, so its last round is complete.
    let world = WorldSpec { seed: t.seed, duration: Some(t.seconds + 5.0), ..WorldSpec::shipped(t.scenario) };
    let localhost = |port| std::net::SocketAddr::from(([127, 0, 0, 1], port));
    let (emulators, stop) = start_emulators(world, link.clone(), localhost(command), localhost(data))?;
    let stop_emulators = |stop: tokio::sync::watch::Sender<bool>| {
        let _ = stop.send(true);
        emulators.join().unwrap_or_else(|_| Some("the emulators' thread panicked".into()))
    };
    for _ in 0..200 {
        if link.exists() {
            break;
        }
        std::thread::sleep(Duration::from_millis(25));
    }
    if !link.exists() {
        let why = stop_emulators(stop).map(|e| format!(" ({e})")).unwrap_or_default();
        bail!("the board emulator made no pty at {} within 5 s{why}", link.display());
    }
    let recorded = record_with(t, &work, &link, command);
    // An emulator that failed during the take left the recording short: say which.
    if let Some(e) = stop_emulators(stop) {
        bail!("{}: {e}", t.out.display());
    }
    recorded
}

/// Writes the take's lab config (the emulators as a lab's devices) and records it.
fn record_with(t: &TakeSpec<'_>, work: &Path, link: &Path, command: u16) -> crate::Result<PathBuf> {
    let config = work.join("lab.toml");
    // The config's paths are resolved relative to the config file: write them absolute.
    let absolute = |p: &Path| std::fs::canonicalize(p).with_context(|| format!("resolving {}", p.display()));
    let (work_abs, layout_abs) = (absolute(work)?, absolute(t.layout)?);
    let name = t.out.file_name().map_or("take".into(), |n| n.to_string_lossy().into_owned());
    std::fs::write(
        &config,
        format!(
            "# Written by `stretchcap demo`: the emulators of this take as a lab's devices.\n[session]\nname = {name:?}\noutput_dir = {:?}\nlayout = {:?}\n\n[sources.board]\nkind = \"serial\"\nport = {:?}\nbaud = 921600\n\n[sources.mocap]\nkind = \"natnet\"\nserver = \"127.0.0.1\"\ncommand_port = {command}\ndata_port = 0\n",
            work_abs.display().to_string(),
            layout_abs.display().to_string(),
            link.display().to_string()
        ),
    )
    .with_context(|| format!("writing {}", config.display()))?;
    if t.out.exists() {
        std::fs::remove_dir_all(t.out).with_context(|| format!("removing the old {}", t.out.display()))?;
    }
    let spec = RecordSpec {
        config,
        duration: Some(t.seconds),
        out: Some(t.out.to_path_buf()),
        model: t.model.map(Path::to_path_buf),
        view: None,
        quiet: true,
    };
    let quiet: &dyn Observer = &Quiet;
    capture(&spec, true, quiet)
}
