//! `stretchcap mocap discover`: the NatNet servers on the network.

use stretchcap_workflows::discover::{DiscoverSpec, discover_servers};

/// Mocap systems.
#[derive(clap::Subcommand, Debug)]
pub enum MocapCommand {
    /// List the NatNet servers (Motive) that answer a discovery request, with the NatNet
    /// version each streams and where its frames go.
    Discover(DiscoverSpec),
}

/// Runs `mocap`.
pub fn run(cmd: MocapCommand) -> anyhow::Result<()> {
    let MocapCommand::Discover(spec) = cmd;
    let servers = discover_servers(&spec)?;
    if spec.json {
        println!("{}", serde_json::to_string_pretty(&servers)?);
        return Ok(());
    }
    if servers.is_empty() {
        let to: Vec<String> = spec.to.iter().map(ToString::to_string).collect();
        eprintln!("no NatNet server answered at {} within {} ms", to.join(", "), spec.wait_ms);
        return Ok(());
    }
    println!("{:<22} {:<24} {:<7} {:<9} frames", "server", "application", "natnet", "data port");
    for s in servers {
        let frames = s.multicast_group.map_or("unicast".to_string(), |g| format!("multicast {g}"));
        let app = format!("{} {}", s.application, s.application_version);
        println!("{:<22} {app:<24} {:<7} {:<9} {frames}", s.address, s.natnet_version, s.data_port);
    }
    Ok(())
}
