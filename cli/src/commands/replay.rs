//! `stretchcap replay SESSION --out DIR [--speed X|max]`: the acquisition graph re-run from a
//! session's raw streams (a recorded or a simulated one) into a new session; with
//! `--model M`, the reconstructor too, so a live reconstruction can be reproduced.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, bail};
use stretchcap_actors::emulators::pace::Pace;
use stretchcap_actors::graph::{AcquisitionGraph, GraphSpec};
use stretchcap_actors::stages::replay_source::{read_raw, replay_raw};
use stretchcap_actors::viewer::Timeline;
use stretchcap_actors::{Spawner, SystemClock};
use stretchcap_protocol::natnet::NatNetVersion;
use stretchcap_sensor::Layout;
use stretchcap_sensor::physics::Ne555;
use stretchcap_sessions::{Anchors, Manifest, Session};

use crate::commands::reconstruction::load_reconstruction;
use crate::commands::view::attach_viewer;

/// Arguments of `replay`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The session whose raw streams to replay.
    session: PathBuf,
    /// The new session.
    #[arg(long)]
    out: PathBuf,
    /// `max` (as fast as the graph takes it, nothing dropped) or a multiple of real time.
    #[arg(long, default_value = "max")]
    speed: String,
    /// The layout, if the session does not carry one.
    #[arg(long)]
    layout: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    /// Reconstruct every round with this model (as `record --model` did live).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Serve the browser viewer here (with `--model`; use `--speed 1` to watch in real time).
    #[arg(long, num_args = 0..=1, default_missing_value = "127.0.0.1:8080")]
    view: Option<std::net::SocketAddr>,
    /// Print nothing (errors still fail the command).
    #[arg(long)]
    quiet: bool,
}

fn layout_of(manifest: &Manifest, session: &Path, given: Option<&Path>) -> anyhow::Result<Layout> {
    if let Some(path) = given {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        return Ok(Layout::from_toml(&text, &path.display().to_string())?);
    }
    if let Some(text) = manifest.config["layout_toml"].as_str() {
        return Ok(Layout::from_toml(text, &format!("{}/manifest.json: layout_toml", session.display()))?);
    }
    if let Some(path) = manifest.config["session"]["layout"].as_str() {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading the session's layout {path}"))?;
        return Ok(Layout::from_toml(&text, path)?);
    }
    bail!("{} names no layout; pass --layout", session.display())
}

/// Runs `replay`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let pace = match args.speed.as_str() {
        "max" => Pace::Max,
        s => match s.parse::<f64>() {
            Ok(x) if x > 0.0 => Pace::RealTime(x),
            _ => bail!("--speed is `max` or a positive number, got {s:?}"),
        },
    };
    let manifest = Manifest::read(&args.session).with_context(|| format!("reading {}", args.session.display()))?;
    let layout = layout_of(&manifest, &args.session, args.layout.as_deref())?;
    let c = &manifest.config;
    let ne555 = Ne555 {
        r1_ohm: c["board"]["r1_ohm"].as_f64().unwrap_or(Ne555::default().r1_ohm),
        r2_ohm: c["board"]["r2_ohm"].as_f64().unwrap_or(Ne555::default().r2_ohm),
    };
    let sensor = &c["scenario"]["sensor"];
    let (eps, d) = (sensor["epsilon_r"].as_f64().unwrap_or(2.8), sensor["dielectric_mm"].as_f64().unwrap_or(0.2));
    let natnet = c["natnet_version"]
        .as_str()
        .and_then(|v| v.split_once('.'))
        .and_then(|(a, b)| Some(NatNetVersion { major: a.parse().ok()?, minor: b.parse().ok()? }))
        .unwrap_or(NatNetVersion { major: 4, minor: 1 });
    let (serial, datagrams) = read_raw(&args.session).context("reading the raw streams")?;
    if serial.is_empty() {
        bail!("{} has no raw_serial rows to replay", args.session.display());
    }
    if args.view.is_some() && args.model.is_none() {
        bail!("--view shows the reconstruction: it needs --model");
    }
    let timeline = match (serial.first(), serial.last()) {
        (Some(a), Some(b)) => Some(Timeline { start_ns: a.host_time_ns.0, end_ns: b.host_time_ns.0 }),
        _ => None,
    };
    let mut spec = GraphSpec::replay(&layout, ne555, eps, d, natnet);
    spec.mocap = !datagrams.is_empty();
    let mut mesh = None;
    if let Some(m) = &args.model {
        let l = load_reconstruction(m, &layout, false)?;
        spec.reconstruction = Some(l.reconstruction);
        mesh = Some(l.mesh);
    }
    let config = Arc::new(stretchcap_config::SessionConfig::new("replay", &args.out));
    let record = serde_json::json!({
        "kind": "replay",
        "source": args.session.display().to_string(),
        "speed": args.speed,
        "source_config": manifest.config,
    });
    let session =
        Session::create(&args.out, record, Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 }, config.flush)
            .with_context(|| format!("creating {}", args.out.display()))?;
    let (sent_serial, sent_datagrams) = (serial.len() as u64, datagrams.len() as u64);
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    let (stats, status) = rt.block_on(async {
        let spawner = Spawner::new(config, SystemClock::shared());
        let viewer = match (args.view, spec.reconstruction.as_mut(), &mesh) {
            (Some(addr), Some(r), Some(mesh)) => {
                Some(attach_viewer(&spawner, addr, &layout.name, mesh, timeline, r).await?)
            }
            _ => None,
        };
        let graph = AcquisitionGraph::spawn(spawner, &session, spec).await;
        let stats = replay_raw(serial, datagrams, graph.serial_input(), graph.datagram_input(), pace).await;
        let status = graph.shutdown().await;
        if let Some(v) = viewer {
            v.stop();
        }
        anyhow::Ok((stats, status))
    })?;
    session.close(serde_json::json!({ "replay": stats, "stages": status })).context("closing the session")?;
    let dir = session.dir().to_path_buf();
    drop(session);
    let summary = stretchcap_sessions::inspect(&dir)?;
    let rows = |name: &str| summary.streams.iter().find(|s| s.name == name).map_or(0, |s| s.rows);
    if stats.serial_chunks != sent_serial || rows("raw_serial") != sent_serial || rows("raw_natnet") != sent_datagrams {
        bail!(
            "replay lost data: {} of {sent_serial} serial chunks and {} of {sent_datagrams} datagrams recorded",
            rows("raw_serial"),
            rows("raw_natnet")
        );
    }
    if args.quiet {
    } else if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "{}: {} serial chunks and {} datagrams replayed, all recorded; {} cell frames, {} synchronized frames",
            dir.display(),
            sent_serial,
            sent_datagrams,
            rows("cell_frames"),
            rows("synced_frames")
        );
    }
    Ok(())
}
