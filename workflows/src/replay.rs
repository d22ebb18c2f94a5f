//! `stretchcap replay SESSION --out DIR [--speed X|max]`: the acquisition graph re-run from a
//! session's raw streams (a recorded or a simulated one) into a new session; with
//! `--model M`, the reconstructor too, so a live reconstruction can be reproduced.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::{Context, Observer, bail};
use stretchcap_actors::Pace;
use stretchcap_actors::{Spawner, SystemClock, flush_policy};
use stretchcap_protocol::natnet::NatNetVersion;
use stretchcap_schemas::StreamRecord;
use stretchcap_schemas::streams::BaselineCorrection;
use stretchcap_sensor::Layout;
use stretchcap_sensor::physics::Ne555;
use stretchcap_sessions::{Anchors, Manifest, Session, StreamReader};
use stretchcap_stages::graph::{AcquisitionGraph, GraphSpec};
use stretchcap_stages::replay_source::{read_raw, replay_raw};
use stretchcap_viewer::Timeline;

use stretchcap_stages::reconstruction_model::load_reconstruction;
use stretchcap_stages::reconstructor::BaselineParams;
use stretchcap_viewer::attach_viewer;

/// Arguments of `replay`.
#[derive(Debug)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct ReplaySpec {
    /// The session whose raw streams to replay.
    pub session: PathBuf,
    /// The new session.
    #[cfg_attr(feature = "clap", arg(long))]
    pub out: PathBuf,
    /// `max` (as fast as the graph takes it, nothing dropped) or a multiple of real time.
    #[cfg_attr(feature = "clap", arg(long, default_value = "max"))]
    pub speed: String,
    /// The layout, if the session does not carry one.
    #[cfg_attr(feature = "clap", arg(long))]
    pub layout: Option<PathBuf>,
    /// Print the summary as JSON.
    #[cfg_attr(feature = "clap", arg(long))]
    pub json: bool,
    /// Reconstruct every round with this model (as `record --model` did live).
    #[cfg_attr(feature = "clap", arg(long))]
    pub model: Option<PathBuf>,
    /// Serve the browser viewer here (with `--model`; use `--speed 1` to watch in real time).
    #[cfg_attr(feature = "clap", arg(long, num_args = 0..=1, default_missing_value = "127.0.0.1:8080"))]
    pub view: Option<std::net::SocketAddr>,
    /// Print nothing (errors still fail the command).
    #[cfg_attr(feature = "clap", arg(long))]
    pub quiet: bool,
}

fn layout_of(manifest: &Manifest, session: &Path, given: Option<&Path>) -> crate::Result<Layout> {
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

/// A replayed session.
#[derive(Debug)]
pub struct Replayed {
    /// Its directory.
    pub dir: PathBuf,
    /// What it holds.
    pub summary: stretchcap_sessions::SessionSummary,
    /// Serial chunks and datagrams replayed (all recorded).
    pub sent: (u64, u64),
}

/// Replays `args.session` through the acquisition graph into `args.out`; the viewer's
/// address, if asked for, goes to `observer`.
pub fn replay(args: &ReplaySpec, observer: &dyn Observer) -> crate::Result<Replayed> {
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
    // A rig's further boards have layouts of their own that its manifest does not give
    // (`bench acquisition --rig large` writes such sessions); leaving them out would look
    // like a replay of the whole take. Checked before the raw streams are read.
    let streams = stretchcap_sessions::stream_names(&args.session).context("listing the streams")?;
    let kind = stretchcap_schemas::streams::RawSerialChunk::STREAM;
    if let Some(more) = streams.iter().find(|n| stretchcap_schemas::board_of(n, kind).is_some_and(|b| b > 0)) {
        bail!(
            "{} records more than one board ({more}); replay reads one board's layout and cannot replay a rig",
            args.session.display()
        );
    }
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
        let mut l = load_reconstruction(m, &layout, false)?;
        // The baseline kept as the recording kept it: its drift tracking, and its re-zeros
        // over the same rounds.
        let serve = &c["serve"];
        let defaults = BaselineParams::default();
        l.reconstruction.model.baseline = BaselineParams {
            track_drift: serve["track_drift"].as_bool().unwrap_or(false),
            window_s: serve["rezero_s"].as_f64().unwrap_or(defaults.window_s),
            ..defaults
        };
        l.reconstruction.model.replay_rezeros = recorded_rezeros(&args.session)?;
        spec.reconstruction = Some(l.reconstruction);
        mesh = Some(l.mesh);
    }
    let config = Arc::new(stretchcap_settings::SessionConfig::new("replay", &args.out));
    let record = serde_json::json!({
        "kind": "replay",
        "source": args.session.display().to_string(),
        "speed": args.speed,
        "source_config": manifest.config,
    });
    let session = Session::create(
        &args.out,
        record,
        Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 },
        flush_policy(config.flush),
    )
    .with_context(|| format!("creating {}", args.out.display()))?;
    let (sent_serial, sent_datagrams) = (serial.len() as u64, datagrams.len() as u64);
    let rt = crate::runtime()?;
    let (stats, status) = rt.block_on(async {
        let spawner = Spawner::new(config, SystemClock::shared());
        let viewer = match (args.view, spec.reconstruction.as_mut(), &mesh) {
            (Some(addr), Some(r), Some(mesh)) => {
                let v = attach_viewer(&spawner, addr, &layout.name, mesh, timeline, r, None).await?;
                observer.note(&format!("viewer at http://{}/", v.addr()));
                Some(v)
            }
            _ => None,
        };
        let graph = AcquisitionGraph::spawn(spawner, &session, spec).await;
        let stats = replay_raw(serial, datagrams, graph.serial_batch_input(), graph.datagram_batch_input(), pace).await;
        let status = graph.shutdown().await;
        if let Some(v) = viewer {
            v.stop();
        }
        Ok::<_, crate::Error>((stats, status))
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
    Ok(Replayed { dir, summary, sent: (sent_serial, sent_datagrams) })
}

/// The first rounds' host times of the re-zeros `session` recorded (none without the stream).
fn recorded_rezeros(session: &Path) -> crate::Result<Vec<u64>> {
    if !stretchcap_sessions::stream_names(session)
        .with_context(|| format!("listing the streams of {}", session.display()))?
        .contains(BaselineCorrection::STREAM)
    {
        return Ok(Vec::new());
    }
    let rows = StreamReader::<BaselineCorrection>::open(session)
        .and_then(|r| r.read_all())
        .with_context(|| format!("reading the baseline corrections of {}", session.display()))?;
    Ok(rows.iter().filter(|r| r.trigger == "rezero").map(|r| r.window_start_ns).collect())
}
