//! `stretchcap serve --config lab.toml [--listen ADDR]`: the lab capture service.

use std::net::SocketAddr;
use std::path::PathBuf;

/// Arguments of `serve`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The lab configuration (see `config/lab-sim.toml` and `config/lab-hardware.toml`).
    #[arg(long)]
    config: PathBuf,
    /// Listen here instead of `[serve] listen` (port 0: any free port; the address is
    /// printed on the first line of standard output).
    #[arg(long)]
    listen: Option<SocketAddr>,
}

/// Runs `serve`.
pub fn run(args: Args) -> anyhow::Result<()> {
    Ok(stretchcap_service::serve(&args.config, args.listen)?)
}
