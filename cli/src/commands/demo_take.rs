//! One take of the demo through the real capture path: the board emulator on a new pty and
//! the mocap emulator as a NatNet server on UDP loopback, each its own process (this binary's
//! `sim board` and `sim mocap`), recorded by `record` in this process.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use anyhow::{Context, bail};

use crate::commands::pipeline::parse;
use crate::commands::record;

/// Kills the emulator processes when the take ends, however it ends.
struct Emulators(Vec<Child>);

impl Drop for Emulators {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn free_udp_port() -> anyhow::Result<u16> {
    Ok(std::net::UdpSocket::bind("127.0.0.1:0")?.local_addr()?.port())
}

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

/// Records the take and returns its session directory.
pub fn record_take(t: &TakeSpec<'_>) -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("finding this program to start the emulators")?;
    let work = t.out.with_extension("emulators");
    std::fs::create_dir_all(&work).with_context(|| format!("creating {}", work.display()))?;
    let link = work.join("board-tty");
    let _ = std::fs::remove_file(&link);
    let (command, data) = (free_udp_port()?, free_udp_port()?);
    // The emulators run a little longer than the recording, so its last round is complete.
    let (seed, duration) = (t.seed.to_string(), format!("{}", t.seconds + 5.0));
    let common = ["--scenario", t.scenario, "--seed", &seed, "--duration", &duration];
    let spawn = |args: &[&str]| {
        Command::new(&exe)
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .with_context(|| format!("starting {} {}", exe.display(), args.join(" ")))
    };
    let mut board_args = vec!["sim", "board"];
    board_args.extend(common);
    let link_s = link.display().to_string();
    board_args.extend(["--link", &link_s]);
    let mut mocap_args = vec!["sim", "mocap"];
    mocap_args.extend(common);
    let (command_addr, data_addr) = (format!("127.0.0.1:{command}"), format!("127.0.0.1:{data}"));
    mocap_args.extend(["--command", &command_addr, "--data", &data_addr]);
    let _emulators = Emulators(vec![spawn(&board_args)?, spawn(&mocap_args)?]);
    for _ in 0..200 {
        if link.exists() {
            break;
        }
        std::thread::sleep(Duration::from_millis(25));
    }
    if !link.exists() {
        bail!("the board emulator made no pty at {} within 5 s", link.display());
    }
    let config = work.join("lab.toml");
    // The config's paths are resolved relative to the config file: write them absolute.
    let absolute = |p: &Path| std::fs::canonicalize(p).with_context(|| format!("resolving {}", p.display()));
    let (work_abs, layout_abs) = (absolute(&work)?, absolute(t.layout)?);
    let name = t.out.file_name().map_or("take".into(), |n| n.to_string_lossy().into_owned());
    std::fs::write(
        &config,
        format!(
            "# Written by `stretchcap demo`: the emulators of this take as a lab's devices.\n[session]\nname = {name:?}\noutput_dir = {:?}\nlayout = {:?}\n\n[sources.board]\nkind = \"serial\"\nport = {:?}\nbaud = 921600\n\n[sources.mocap]\nkind = \"natnet\"\nserver = \"127.0.0.1\"\ncommand_port = {command}\ndata_port = 0\n",
            work_abs.display().to_string(),
            layout_abs.display().to_string(),
            link_s
        ),
    )
    .with_context(|| format!("writing {}", config.display()))?;
    if t.out.exists() {
        std::fs::remove_dir_all(t.out).with_context(|| format!("removing the old {}", t.out.display()))?;
    }
    let mut argv = vec![
        "--config".to_string(),
        config.display().to_string(),
        "--duration".into(),
        t.seconds.to_string(),
        "--out".into(),
        t.out.display().to_string(),
        "--quiet".into(),
    ];
    if let Some(m) = t.model {
        argv.extend(["--model".into(), m.display().to_string()]);
    }
    let args: record::Args = parse("record", &argv)?;
    record::capture(args, true)
}
