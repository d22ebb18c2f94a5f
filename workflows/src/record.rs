//! `stretchcap record --config FILE [--duration S] [--model M]`: the board, mocap-ingest and
//! synchronizer stages under supervision, fed by the configured serial port and NatNet
//! server, recording every stream until Ctrl-C or the duration, with a status line. With
//! a model, the live reconstructor turns every round into a dense mesh as it arrives.
//! `stretchcap live --config FILE --model M` is the same without the mocap: the paper's use,
//! without line of sight.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use crate::{Context, Observer, bail};
use stretchcap_actors::{Spawner, SystemClock, flush_policy};
use stretchcap_sessions::{Anchors, Session};
use stretchcap_stages::graph::{AcquisitionGraph, GraphSpec};
use stretchcap_stages::natnet_source::BoundNatNetSource;
use stretchcap_stages::serial_source::{probe_serial_port, run_serial_source};

use stretchcap_stages::lab::{LabLayout, lab_layout, live_graph, live_sources};

use crate::status::StatusLine;
use stretchcap_stages::reconstruction_model::load_reconstruction;
use stretchcap_stages::reconstructor::BaselineParams;
use stretchcap_viewer::attach_viewer;

/// What `record` captures.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct RecordSpec {
    /// The session configuration (see `config/sessions/example.toml`).
    #[cfg_attr(feature = "clap", arg(long))]
    pub config: PathBuf,
    /// Stop after this many seconds (default: at Ctrl-C).
    #[cfg_attr(feature = "clap", arg(long))]
    pub duration: Option<f64>,
    /// The session directory (default: `OUTPUT_DIR/NAME-UNIXSECONDS`).
    #[cfg_attr(feature = "clap", arg(long))]
    pub out: Option<PathBuf>,
    /// Reconstruct every round live with this model (a directory `stretchcap train` wrote).
    #[cfg_attr(feature = "clap", arg(long))]
    pub model: Option<PathBuf>,
    /// Serve the browser viewer here (needs `--model`).
    #[cfg_attr(feature = "clap", arg(long, num_args = 0..=1, default_missing_value = "127.0.0.1:8080"))]
    pub view: Option<SocketAddr>,
    /// No status line.
    #[cfg_attr(feature = "clap", arg(long))]
    pub quiet: bool,
}

/// What `live` reconstructs.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct LiveSpec {
    /// The session configuration; its mocap source, if any, is not used.
    #[cfg_attr(feature = "clap", arg(long))]
    pub config: PathBuf,
    /// The model (a directory `stretchcap train` wrote).
    #[cfg_attr(feature = "clap", arg(long))]
    pub model: PathBuf,
    /// Stop after this many seconds (default: at Ctrl-C).
    #[cfg_attr(feature = "clap", arg(long))]
    pub duration: Option<f64>,
    /// The session directory (default: `OUTPUT_DIR/NAME-UNIXSECONDS`).
    #[cfg_attr(feature = "clap", arg(long))]
    pub out: Option<PathBuf>,
    /// Serve the browser viewer here (loopback by default).
    #[cfg_attr(feature = "clap", arg(long, num_args = 0..=1, default_missing_value = "127.0.0.1:8080"))]
    pub view: Option<SocketAddr>,
    /// No status line.
    #[cfg_attr(feature = "clap", arg(long))]
    pub quiet: bool,
}

impl LiveSpec {
    /// `record` with the model and without the mocap.
    pub fn as_record(&self) -> RecordSpec {
        RecordSpec {
            config: self.config.clone(),
            duration: self.duration,
            out: self.out.clone(),
            model: Some(self.model.clone()),
            view: self.view,
            quiet: self.quiet,
        }
    }
}

/// Records a session (with the mocap if `with_mocap` and configured) and returns its directory.
pub fn capture(args: &RecordSpec, with_mocap: bool, observer: &dyn Observer) -> crate::Result<PathBuf> {
    let config = Arc::new(stretchcap_settings::load(&args.config)?);
    let LabLayout { layout, toml: text } = lab_layout(&config, &args.config)?;
    let sources = live_sources(&config, &args.config)?;
    let natnet = sources.natnet.filter(|_| with_mocap);
    if args.view.is_some() && args.model.is_none() {
        bail!("--view shows the live reconstruction: it needs --model");
    }
    let (reconstruction, mesh) = match &args.model {
        Some(m) => {
            let mut l = load_reconstruction(m, &layout, true)?;
            let serve = &config.serve;
            l.reconstruction.model.baseline = BaselineParams {
                track_drift: serve.track_drift,
                window_s: serve.rezero_s,
                ..BaselineParams::default()
            };
            (Some(l.reconstruction), Some(l.mesh))
        }
        None => (None, None),
    };
    let rt = crate::runtime()?;
    // A source that cannot start fails the command, naming its address, before a session
    // exists: a board that is not there, a data port another program holds.
    let natnet = rt.block_on(async {
        probe_serial_port(&sources.serial)?;
        Ok::<_, crate::Error>(natnet.map(BoundNatNetSource::bind).transpose()?)
    })?;
    let clock = SystemClock::shared();
    let dir = args.out.clone().unwrap_or_else(|| {
        let secs = clock.origin_wall().0 / 1_000_000_000;
        config.session.output_dir.join(format!("{}-{secs}", config.session.name))
    });
    let anchors = Anchors { wall_origin_ns: clock.origin_wall().0, monotonic_start_ns: clock.now().0 };
    let mut resolved = config.to_json();
    resolved["layout_toml"] = serde_json::Value::String(text);
    let session = Session::create(&dir, resolved, anchors, flush_policy(config.flush))
        .with_context(|| format!("creating {}", dir.display()))?;
    let mut spec = GraphSpec { reconstruction, ..live_graph(&config, &layout, natnet.is_some())? };
    let status = rt.block_on(async {
        let spawner = Spawner::new(config.clone(), clock.clone());
        let viewer = match (args.view, spec.reconstruction.as_mut(), &mesh) {
            (Some(addr), Some(r), Some(mesh)) => {
                let v = attach_viewer(&spawner, addr, &layout.name, mesh, None, r, None).await?;
                observer.note(&format!("viewer at http://{}/", v.addr()));
                Some(v)
            }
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
        let mut mocap = match (natnet, graph.datagram_input(), graph.server_input()) {
            (Some(bound), Some(d), Some(s)) => Some(tokio::spawn(bound.run(d, s, clock.clone(), stop_rx))),
            _ => None,
        };
        let mut mocap_failed = None;
        let start = clock.now().0;
        let until = args.duration.map(|s| start + (s.max(0.0) * 1e9) as u64);
        let mut tick = tokio::time::interval(Duration::from_secs(1));
        let mut status = StatusLine::default();
        loop {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => break,
                _ = tick.tick() => {
                    // The NatNet client ends early only on an error: the session stops
                    // there, closed with what it holds, and the command fails with it.
                    if let Some(m) = mocap.take_if(|m| m.is_finished()) {
                        mocap_failed = Some(match m.await {
                            Ok(Ok(())) => "the NatNet client stopped".to_string(),
                            Ok(Err(e)) => format!("the NatNet client stopped: {e}"),
                            Err(e) => format!("the NatNet client failed: {e}"),
                        });
                        break;
                    }
                    let now = clock.now().0;
                    observer.status(&status.line(graph.spawner().events().meters().snapshot(), now, (now - start) as f64 * 1e-9));
                    if until.is_some_and(|u| now >= u) {
                        break;
                    }
                }
            }
        }
        observer.status("");
        let _ = stop_tx.send(true);
        let _ = serial.await;
        if let Some(m) = mocap {
            let _ = m.await;
        }
        let status = graph.shutdown().await;
        if let Some(v) = viewer {
            v.stop();
        }
        Ok::<_, crate::Error>((status, mocap_failed))
    })?;
    let (status, mocap_failed) = status;
    session.close(status).context("closing the session")?;
    drop(session);
    if let Some(why) = mocap_failed {
        bail!("{why} (the session up to then is in {})", dir.display());
    }
    Ok(dir)
}
