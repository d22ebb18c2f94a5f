//! `stretchcap mocap discover`: the NatNet servers that answer a discovery request, with the
//! version each streams and where its frames go (what `[sources.mocap]` needs).

use std::net::SocketAddr;
use std::time::Duration;

use stretchcap_protocol::natnet::NatNetVersion;
use stretchcap_stages::natnet_discover::{DiscoveredServer, discover};

use crate::Context;

/// Arguments of `mocap discover`.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct DiscoverSpec {
    /// Where to send the request: a broadcast address or hosts, each with the servers'
    /// command port (Motive's is 1510); repeat for several.
    #[cfg_attr(feature = "clap", arg(long = "to", default_value = "255.255.255.255:1510"))]
    pub to: Vec<SocketAddr>,
    /// The local address to send from (choose the interface toward the mocap network).
    #[cfg_attr(feature = "clap", arg(long, default_value = "0.0.0.0:0"))]
    pub bind: SocketAddr,
    /// How long to wait for answers, ms.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 1000))]
    pub wait_ms: u64,
    /// Print the servers as JSON.
    #[cfg_attr(feature = "clap", arg(long))]
    pub json: bool,
}

/// One server as `discover` reports it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FoundServer {
    /// Its command socket (what `[sources.mocap] server` and `command_port` take).
    pub address: SocketAddr,
    /// The application (e.g. `Motive`).
    pub application: String,
    /// The application's version, `a.b.c.d`.
    pub application_version: String,
    /// The NatNet version it streams, `major.minor`.
    pub natnet_version: String,
    /// The port its frames are sent to.
    pub data_port: u16,
    /// The multicast group its frames go to, if it multicasts.
    pub multicast_group: Option<String>,
}

impl From<DiscoveredServer> for FoundServer {
    fn from(s: DiscoveredServer) -> FoundServer {
        let v = s.info.app_version;
        let g = s.info.multicast_group;
        FoundServer {
            address: s.address,
            application: s.info.name.clone(),
            application_version: format!("{}.{}.{}.{}", v[0], v[1], v[2], v[3]),
            natnet_version: format!("{}.{}", s.info.natnet_version[0], s.info.natnet_version[1]),
            data_port: s.info.data_port,
            multicast_group: s.info.multicast.then(|| format!("{}.{}.{}.{}", g[0], g[1], g[2], g[3])),
        }
    }
}

/// Asks and lists the servers that answered, in order of their first answer.
pub fn discover_servers(spec: &DiscoverSpec) -> crate::Result<Vec<FoundServer>> {
    let version = NatNetVersion { major: 4, minor: 1 };
    let found = discover(&spec.to, spec.bind, version, Duration::from_millis(spec.wait_ms))
        .context("discovering NatNet servers")?;
    Ok(found.into_iter().map(FoundServer::from).collect())
}
