//! `stretchcap record --config FILE [--duration S] [--model M]`: the board, mocap-ingest and
//! synchronizer stages under supervision, fed by the configured serial port and NatNet
//! server, recording every stream until Ctrl-C or the duration, with a status line. With
//! a model, the live reconstructor turns every round into a dense mesh as it arrives.
//! `stretchcap live --config FILE --model M` is the same without the mocap: the paper's use,
//! without line of sight.

use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, bail};
use stretchcap_actors::graph::{AcquisitionGraph, GraphSpec};
use stretchcap_actors::stages::natnet_source::run_natnet_source;
use stretchcap_actors::stages::serial_source::run_serial_source;
use stretchcap_actors::{Spawner, SystemClock};
use stretchcap_sessions::{Anchors, Session};

use crate::commands::capture_setup::{LabLayout, lab_layout, live_graph, live_sources};

use crate::commands::reconstruction::load_reconstruction;
use crate::commands::status::StatusLine;
use crate::commands::view::attach_viewer;

/// Arguments of `record`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The session configuration (see `config/sessions/example.toml`).
    #[arg(long)]
    config: PathBuf,
    /// Stop after this many seconds (default: at Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
    /// The session directory (default: `OUTPUT_DIR/NAME-UNIXSECONDS`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Reconstruct every round live with this model (a directory `stretchcap train` wrote).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Serve the browser viewer here (needs `--model`).
    #[arg(long, num_args = 0..=1, default_missing_value = "127.0.0.1:8080")]
    view: Option<SocketAddr>,
    /// No status line.
    #[arg(long)]
    quiet: bool,
}

/// Arguments of `live`.
#[derive(clap::Args, Debug)]
pub struct LiveArgs {
    /// The session configuration; its mocap source, if any, is not used.
    #[arg(long)]
    config: PathBuf,
    /// The model (a directory `stretchcap train` wrote).
    #[arg(long)]
    model: PathBuf,
    /// Stop after this many seconds (default: at Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
    /// The session directory (default: `OUTPUT_DIR/NAME-UNIXSECONDS`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Serve the browser viewer here (loopback by default).
    #[arg(long, num_args = 0..=1, default_missing_value = "127.0.0.1:8080")]
    view: Option<SocketAddr>,
    /// No status line.
    #[arg(long)]
    quiet: bool,
}

/// Runs `live`: `record` with the model and without the mocap.
pub fn run_live(args: LiveArgs) -> anyhow::Result<()> {
    capture(
        Args {
            config: args.config,
            duration: args.duration,
            out: args.out,
            model: Some(args.model),
            view: args.view,
            quiet: args.quiet,
        },
        false,
    )
    .map(|_| ())
}

/// Runs `record`.
pub fn run(args: Args) -> anyhow::Result<()> {
    capture(args, true).map(|_| ())
}

/// Records a session (with the mocap if `with_mocap` and configured) and returns its directory.
pub fn capture(args: Args, with_mocap: bool) -> anyhow::Result<PathBuf> {
    let config = Arc::new(stretchcap_config::load(&args.config)?);
    let LabLayout { layout, toml: text } = lab_layout(&config, &args.config)?;
    let sources = live_sources(&config, &args.config)?;
    let natnet = sources.natnet.filter(|_| with_mocap);
    if args.view.is_some() && args.model.is_none() {
        bail!("--view shows the live reconstruction: it needs --model");
    }
    let (reconstruction, mesh) = match &args.model {
        Some(m) => {
            let l = load_reconstruction(m, &layout, true)?;
            (Some(l.reconstruction), Some(l.mesh))
        }
        None => (None, None),
    };
    let clock = SystemClock::shared();
    let dir = args.out.clone().unwrap_or_else(|| {
        let secs = clock.origin_wall().0 / 1_000_000_000;
        config.session.output_dir.join(format!("{}-{secs}", config.session.name))
    });
    let anchors = Anchors { wall_origin_ns: clock.origin_wall().0, monotonic_start_ns: clock.now().0 };
    let mut resolved = config.to_json();
    resolved["layout_toml"] = serde_json::Value::String(text);
    let session = Session::create(&dir, resolved, anchors, config.flush)
        .with_context(|| format!("creating {}", dir.display()))?;
    let mut spec = GraphSpec { reconstruction, ..live_graph(&config, &layout, natnet.is_some())? };
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    let status = rt.block_on(async {
        let spawner = Spawner::new(config.clone(), clock.clone());
        let viewer = match (args.view, spec.reconstruction.as_mut(), &mesh) {
            (Some(addr), Some(r), Some(mesh)) => Some(attach_viewer(&spawner, addr, &layout.name, mesh, None, r).await?),
            _ => None,
        };
        let graph = AcquisitionGraph::spawn(spawner, &session, spec).await;
        let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
        let serial = tokio::spawn(run_serial_source(
            sources.serial,
            graph.serial_input(),
            graph.port_events(),
            clock.clone(),
            stop_rx.clone(),
        ));
        let mocap = match (natnet, graph.datagram_input(), graph.server_input()) {
            (Some(cfg), Some(d), Some(s)) => Some(tokio::spawn(run_natnet_source(cfg, d, s, clock.clone(), stop_rx))),
            _ => None,
        };
        let start = clock.now().0;
        let until = args.duration.map(|s| start + (s.max(0.0) * 1e9) as u64);
        let mut tick = tokio::time::interval(Duration::from_secs(1));
        let mut status = StatusLine::default();
        loop {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => break,
                _ = tick.tick() => {
                    let now = clock.now().0;
                    if !args.quiet {
                        let line = status.line(graph.spawner().events().meters().snapshot(), now, (now - start) as f64 * 1e-9);
                        eprint!("\r{line}   ");
                        let _ = std::io::stderr().flush();
                    }
                    if until.is_some_and(|u| now >= u) {
                        break;
                    }
                }
            }
        }
        if !args.quiet {
            eprintln!();
        }
        let _ = stop_tx.send(true);
        let _ = serial.await;
        if let Some(m) = mocap {
            let _ = m.await;
        }
        let status = graph.shutdown().await;
        if let Some(v) = viewer {
            v.stop();
        }
        anyhow::Ok(status)
    })?;
    session.close(status).context("closing the session")?;
    drop(session);
    if !args.quiet {
        let summary = stretchcap_sessions::inspect(&dir)?;
        println!("{}", dir.display());
        for s in &summary.streams {
            println!("  {:<20} {:>9} rows", s.name, s.rows);
        }
    }
    Ok(dir)
}
