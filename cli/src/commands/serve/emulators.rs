//! `[emulators]`: the board and mocap emulators as child processes of the service (this
//! binary's `sim board` and `sim mocap`), started again whenever one exits. Each run writes
//! its take description (world and wall-clock start) to `OUTPUT_DIR/emulators/`, so a
//! recording can be checked against the simulator's truth.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context;
use stretchcap_actors::Meters;
use stretchcap_config::{BoardSource, EmulatorsConfig, MocapSource, SessionConfig};
use tokio::process::{Child, Command};
use tokio::sync::watch;

/// How to start each emulator.
#[derive(Debug, Clone)]
pub struct EmulatorPlan {
    /// This program.
    pub exe: PathBuf,
    /// `sim board ...` without `--take`.
    pub board: Vec<String>,
    /// `sim mocap ...` without `--take`, if a mocap is configured.
    pub mocap: Option<Vec<String>>,
    /// Where take descriptions go.
    pub takes: PathBuf,
}

/// The plan `[emulators]` of `config` asks for.
pub fn plan(config: &SessionConfig, e: &EmulatorsConfig) -> anyhow::Result<EmulatorPlan> {
    let exe = std::env::current_exe().context("finding this program to start the emulators")?;
    let world = |kind: &str| {
        let mut a: Vec<String> = ["sim", kind, "--scenario", &e.scenario, "--seed", &e.seed.to_string()]
            .into_iter()
            .map(String::from)
            .collect();
        a.extend(["--duration".into(), e.run_s.to_string(), "--speed".into(), e.speed.to_string()]);
        a.extend(e.world_args.iter().cloned());
        a
    };
    let Some(BoardSource::Serial { port, .. }) = &config.sources.board else {
        anyhow::bail!("[emulators] needs [sources.board] kind = \"serial\"");
    };
    let mut board = world("board");
    board.extend(["--link".into(), port.clone()]);
    let mocap = match &config.sources.mocap {
        Some(MocapSource::Natnet { server, command_port, .. }) => {
            let mut m = world("mocap");
            m.extend(["--command".into(), format!("{server}:{command_port}")]);
            m.extend(["--data".into(), format!("{server}:{}", e.mocap_data_port)]);
            Some(m)
        }
        _ => None,
    };
    Ok(EmulatorPlan { exe, board, mocap, takes: config.session.output_dir.join("emulators") })
}

fn spawn(exe: &Path, args: &[String], take: &Path) -> std::io::Result<Child> {
    Command::new(exe)
        .args(args)
        .arg("--take")
        .arg(take)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .kill_on_drop(true)
        .spawn()
}

/// One emulator kept running.
struct Kept {
    kind: &'static str,
    args: Vec<String>,
    child: Option<Child>,
    runs: u64,
}

/// Runs the emulators until `stop`, restarting each one that exits (counted as
/// `emulator.KIND.starts`, `emulator.KIND.exits` and `emulator.KIND.start_failures`).
pub async fn keep_emulators(plan: EmulatorPlan, meters: Meters, mut stop: watch::Receiver<bool>) -> anyhow::Result<()> {
    std::fs::create_dir_all(&plan.takes).with_context(|| format!("creating {}", plan.takes.display()))?;
    let mut kept = vec![Kept { kind: "board", args: plan.board.clone(), child: None, runs: 0 }];
    if let Some(m) = &plan.mocap {
        kept.push(Kept { kind: "mocap", args: m.clone(), child: None, runs: 0 });
    }
    let mut tick = tokio::time::interval(Duration::from_millis(500));
    loop {
        for k in &mut kept {
            if let Some(c) = &mut k.child
                && let Ok(Some(status)) = c.try_wait()
            {
                meters.add(&format!("emulator.{}.exits", k.kind), 1);
                tracing::warn!(emulator = k.kind, %status, "emulator exited; starting it again");
                k.child = None;
            }
            if k.child.is_none() {
                k.runs += 1;
                let take = plan.takes.join(format!("{}-take-{}.json", k.kind, k.runs));
                match spawn(&plan.exe, &k.args, &take) {
                    Ok(c) => {
                        meters.add(&format!("emulator.{}.starts", k.kind), 1);
                        k.child = Some(c);
                    }
                    Err(e) => {
                        meters.add(&format!("emulator.{}.start_failures", k.kind), 1);
                        tracing::error!(emulator = k.kind, "cannot start: {e}");
                    }
                }
            }
        }
        tokio::select! {
            _ = tick.tick() => {}
            _ = stop.changed() => break,
        }
    }
    for k in &mut kept {
        if let Some(c) = &mut k.child {
            let _ = c.kill().await;
        }
    }
    Ok(())
}
