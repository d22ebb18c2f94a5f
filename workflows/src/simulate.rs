//! `stretchcap simulate`: a complete simulated session (raw serial bytes, raw NatNet
//! packets, truth, a C3D of the take), as fast as the machine allows.

use std::path::PathBuf;

use std::sync::Arc;

use stretchcap_actors::{Pace, Spawner, SystemClock};
use stretchcap_emulators::record::{SimulationSummary, record_world};
use stretchcap_emulators::world::{BuiltWorld, WorldSpec};
use stretchcap_formats::C3dTake;
use stretchcap_sessions::{Anchors, FlushPolicy, Session};
use stretchcap_sim::WorldEvent;
use stretchcap_stages::graph::{AcquisitionGraph, GraphSpec};
use stretchcap_stages::replay_source::{ReplayStats, read_raw, replay_raw};

use crate::{Context, Observer, bail};

/// What `simulate` makes.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct SimulateSpec {
    /// The world.
    #[cfg_attr(feature = "clap", command(flatten))]
    pub world: WorldSpec,
    /// The session directory to create.
    #[cfg_attr(feature = "clap", arg(long))]
    pub out: PathBuf,
    /// Replace `--out` if it holds an earlier simulated session (never a recorded one).
    #[cfg_attr(feature = "clap", arg(long))]
    pub overwrite: bool,
    /// Do not write the take as `mocap.c3d` in the session.
    #[cfg_attr(feature = "clap", arg(long))]
    pub no_c3d: bool,
    /// Print the summary as JSON.
    #[cfg_attr(feature = "clap", arg(long))]
    pub json: bool,
    /// No progress bar and no summary.
    #[cfg_attr(feature = "clap", arg(long))]
    pub quiet: bool,
}

/// A simulated session.
#[derive(Debug)]
pub struct Simulated {
    /// What the simulator made.
    pub summary: SimulationSummary,
    /// The take as C3D, if written.
    pub c3d: Option<PathBuf>,
    /// The session's final status (also in its manifest).
    pub status: serde_json::Value,
}

/// Simulates the session `args` asks for.
pub fn simulate(args: &SimulateSpec, observer: &dyn Observer) -> crate::Result<Simulated> {
    let built = args.world.build()?;
    if args.overwrite && args.out.join("manifest.json").is_file() {
        let manifest = stretchcap_sessions::Manifest::read(&args.out).context("reading the session to overwrite")?;
        if manifest.config["kind"] != "simulation" {
            bail!("{} holds a recorded session; --overwrite replaces only simulated ones", args.out.display());
        }
        std::fs::remove_dir_all(&args.out).with_context(|| format!("removing {}", args.out.display()))?;
    }
    let policy = FlushPolicy { rows: 65_536, interval_ms: 5_000, segment_rows: 200_000, ..FlushPolicy::default() };
    let anchors = Anchors { wall_origin_ns: 0, monotonic_start_ns: built.params.start_ns };
    let session = Session::create(&args.out, built.config_json(), anchors, policy)
        .with_context(|| format!("creating session {}", args.out.display()))?;
    let what = format!("simulating {}", built.name);
    let world = built.world();
    let (start, end) = (world.params().start_ns, world.end_ns());
    let frames = (built.scenario.duration_s * built.scenario.spec.mocap.rate_hz) as usize;
    if !args.no_c3d && frames > u16::MAX as usize {
        bail!("a C3D file holds at most 65535 frames and this take has {frames}; pass --no-c3d");
    }
    let mut take = (!args.no_c3d).then(|| C3dTake::new(built.scenario.spec.mocap.rate_hz));
    let summary = record_world(world, &session, "127.0.0.1:1511", |e| {
        observer.progress((e.host_time_ns().saturating_sub(start)) * 1000 / (end - start).max(1), 1000, &what);
        if let (Some(take), WorldEvent::Mocap(m)) = (take.as_mut(), e) {
            let markers: Vec<(i32, [f64; 3])> = m.sample.observed.iter().map(|o| (o.track_id, o.position_mm)).collect();
            take.push(&markers);
        }
    })
    .context("recording the simulated take")?;
    let c3d = match take {
        Some(take) => {
            let path = args.out.join("mocap.c3d");
            take.write(&path).with_context(|| format!("writing {}", path.display()))?;
            Some(path)
        }
        None => None,
    };
    let (replayed, stages) = derive(&session, &built).context("deriving cells and synchronized frames")?;
    let status = serde_json::json!({ "simulation": summary, "c3d": c3d, "derived": replayed, "stages": stages });
    session.close(status.clone()).context("closing the session")?;
    Ok(Simulated { summary, c3d, status })
}

/// Runs the acquisition graph over the session's raw streams, as `replay` does, adding the
/// derived streams (board readings, cells, mocap frames, clocks, synchronized frames) to
/// the same session, so a simulated session holds what a recorded one does.
fn derive(session: &Arc<Session>, built: &BuiltWorld) -> crate::Result<(ReplayStats, serde_json::Value)> {
    let sensor = &built.scenario.spec.sensor;
    let spec = GraphSpec {
        record_raw: false,
        labeler: None,
        reconstruction: None,
        warm_clocks: None,
        ..GraphSpec::replay(
            &built.layout,
            built.params.board.ne555,
            sensor.epsilon_r,
            sensor.dielectric_mm,
            built.params.natnet,
        )
    };
    let (serial, datagrams) = read_raw(session.dir())?;
    let config = Arc::new(stretchcap_settings::SessionConfig::new("simulate", session.dir()));
    let rt = crate::runtime()?;
    Ok(rt.block_on(async {
        let graph = AcquisitionGraph::spawn(Spawner::new(config, SystemClock::shared()), session, spec).await;
        let stats =
            replay_raw(serial, datagrams, graph.serial_batch_input(), graph.datagram_batch_input(), Pace::Max).await;
        (stats, graph.shutdown().await)
    }))
}
