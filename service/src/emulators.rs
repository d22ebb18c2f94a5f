//! `[emulators]`: the board and mocap emulators run by the service itself, each started
//! again whenever its run ends or fails. They are the same functions `stretchcap sim board`
//! and `sim mocap` run; the board writes to a new pty linked at `sources.board.port`, the
//! mocap serves NatNet at `sources.mocap`'s server and command port. Each run writes its
//! take description (world and wall-clock start) to `OUTPUT_DIR/emulators/`, so a recording
//! can be checked against the simulator's truth.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use stretchcap_actors::Meters;
use stretchcap_emulators::live::{BoardPort, BoundMocap, LiveOptions, MocapPorts, run_board};
use stretchcap_emulators::world::{BuiltWorld, WorldSpec};
use stretchcap_settings::{BoardSource, EmulatorsConfig, MocapSource, SessionConfig};
use tokio::sync::watch;

use crate::ServiceError;

/// What the emulators run.
#[derive(Clone)]
pub struct EmulatorPlan {
    /// The world both run, built once; every run starts it afresh.
    pub world: Arc<BuiltWorld>,
    /// Speed against real time.
    pub speed: f64,
    /// The board's pty link.
    pub board_link: PathBuf,
    /// The mocap's command and data sockets, if a mocap is configured.
    pub mocap: Option<(SocketAddr, SocketAddr)>,
    /// The group and port the mocap multicasts to, if it does.
    pub mocap_multicast: Option<SocketAddr>,
    /// Where take descriptions go.
    pub takes: PathBuf,
}

/// The plan `[emulators]` of `config` asks for.
pub fn plan(config: &SessionConfig, e: &EmulatorsConfig) -> Result<EmulatorPlan, ServiceError> {
    let Some(BoardSource::Serial { port, .. }) = &config.sources.board else {
        return Err(ServiceError::Config("[emulators] needs [sources.board] kind = \"serial\"".into()));
    };
    let f = e.faults;
    let world = WorldSpec {
        seed: e.seed,
        duration: Some(e.run_s),
        corrupt: f.corrupt,
        drop: f.drop,
        udp_loss: f.udp_loss,
        udp_duplicate: f.udp_duplicate,
        udp_reorder: f.udp_reorder,
        still: e.still,
        rest_pauses: e.rest_pauses,
        ..WorldSpec::shipped(&e.scenario)
    };
    // Built now, so that a bad scenario fails the service's start instead of every run.
    let world = Arc::new(world.build().map_err(|e| ServiceError::Config(format!("[emulators]: {e}")))?);
    let mocap = match &config.sources.mocap {
        Some(MocapSource::Natnet { server, command_port, .. }) => {
            let ip: std::net::IpAddr = server
                .parse()
                .map_err(|_| ServiceError::Config(format!("sources.mocap.server: {server:?} is not an IP address")))?;
            Some((SocketAddr::new(ip, *command_port), SocketAddr::new(ip, e.mocap_data_port)))
        }
        _ => None,
    };
    let mocap_multicast =
        match &e.mocap_multicast {
            Some(m) => Some(m.parse().map_err(|_| {
                ServiceError::Config(format!("emulators.mocap_multicast: {m:?} is not a group and port"))
            })?),
            None => None,
        };
    Ok(EmulatorPlan {
        world,
        speed: e.speed,
        board_link: PathBuf::from(port),
        mocap,
        mocap_multicast,
        takes: config.session.output_dir.join("emulators"),
    })
}

/// One run of one emulator, counted in `emulator.KIND.starts` once it has started: `Err`
/// if it could not start (a socket not bound), else how the run ended.
async fn run_once(
    kind: &'static str,
    plan: &EmulatorPlan,
    run: u64,
    meters: &Meters,
) -> Result<Result<(), String>, String> {
    let started = || meters.add(&format!("emulator.{kind}.starts"), 1);
    let built = plan.world.as_ref();
    let options = LiveOptions { speed: plan.speed, take: Some(plan.takes.join(format!("{kind}-take-{run}.json"))) };
    match (kind, plan.mocap) {
        ("mocap", Some((command, data))) => {
            let ports = MocapPorts { command, data, to: Vec::new(), multicast: plan.mocap_multicast };
            let bound = BoundMocap::bind(built, &ports).await.map_err(|e| e.to_string())?;
            started();
            Ok(bound.run(built, &options).await.map(|_| ()).map_err(|e| e.to_string()))
        }
        _ => {
            let port = BoardPort::Pty { link: Some(plan.board_link.clone()) };
            started();
            Ok(run_board(built, &port, &options, |_| {}).await.map(|_| ()).map_err(|e| e.to_string()))
        }
    }
}

/// Keeps one emulator running until `stop`, counting `emulator.KIND.starts`, `.exits` and
/// `.start_failures`; after a failure it waits half a second before the next try.
async fn keep(kind: &'static str, plan: EmulatorPlan, meters: Meters, mut stop: watch::Receiver<bool>) {
    for run in 1.. {
        let ended = tokio::select! {
            r = run_once(kind, &plan, run, &meters) => r,
            _ = stop.changed() => return,
        };
        let failed = match ended {
            Err(e) => {
                meters.add(&format!("emulator.{kind}.start_failures"), 1);
                tracing::error!(emulator = kind, "cannot start: {e}");
                true
            }
            Ok(result) => {
                meters.add(&format!("emulator.{kind}.exits"), 1);
                match &result {
                    Ok(()) => tracing::warn!(emulator = kind, "emulator run ended; starting it again"),
                    Err(e) => tracing::error!(emulator = kind, "emulator failed: {e}; starting it again"),
                }
                result.is_err()
            }
        };
        if failed {
            tokio::select! {
                _ = tokio::time::sleep(Duration::from_millis(500)) => {}
                _ = stop.changed() => return,
            }
        }
    }
}

/// Runs the emulators until `stop`, restarting each one whose run ends.
pub async fn keep_emulators(
    plan: EmulatorPlan,
    meters: Meters,
    stop: watch::Receiver<bool>,
) -> Result<(), ServiceError> {
    std::fs::create_dir_all(&plan.takes)
        .map_err(|source| ServiceError::Io { what: format!("creating {}", plan.takes.display()), source })?;
    let board = tokio::spawn(keep("board", plan.clone(), meters.clone(), stop.clone()));
    if plan.mocap.is_some() {
        let _ = tokio::spawn(keep("mocap", plan, meters, stop)).await;
    }
    let _ = board.await;
    Ok(())
}
