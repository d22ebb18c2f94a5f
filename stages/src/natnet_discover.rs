//! NatNet server discovery (`stretchcap mocap discover`): NAT_CONNECT sent to a command port,
//! usually on a broadcast address (Motive answers on 1510), and every SERVERINFO that comes
//! back within the wait: which servers there are, the NatNet version each streams, and where
//! its frames go (data port, unicast or the multicast group).

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use stretchcap_protocol::natnet::{self, NatNetVersion, Packet, ServerInfo};

/// One server that answered.
#[derive(Clone, Debug, PartialEq)]
pub struct DiscoveredServer {
    /// Where its answer came from (its command socket).
    pub address: SocketAddr,
    /// What it announced.
    pub info: ServerInfo,
}

/// Discovery could not run.
#[derive(Debug, thiserror::Error)]
pub enum DiscoverError {
    /// The socket could not be opened or set up.
    #[error("binding the discovery socket at {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A request could not be sent.
    #[error("sending NAT_CONNECT to {to}: {source}")]
    Send {
        /// Where to.
        to: SocketAddr,
        /// Why.
        #[source]
        source: std::io::Error,
    },
}

/// Requests sent to each address over the wait (a datagram may be lost).
const TRIES: u32 = 3;

/// Sends NAT_CONNECT (announcing `version`) from `bind` to each of `to`, three times over
/// `wait`, and returns every server that answered with SERVERINFO, in order of first answer.
pub fn discover(
    to: &[SocketAddr],
    bind: SocketAddr,
    version: NatNetVersion,
    wait: Duration,
) -> Result<Vec<DiscoveredServer>, DiscoverError> {
    let bind_err = |source| DiscoverError::Bind { addr: bind, source };
    let socket = UdpSocket::bind(bind).map_err(bind_err)?;
    socket.set_broadcast(true).map_err(bind_err)?;
    let request = natnet::encode_connect("stretchcap-discover", [version.major, version.minor, 0, 0]);
    let start = Instant::now();
    let mut found: Vec<DiscoveredServer> = Vec::new();
    let mut buf = vec![0u8; 65_536];
    for round in 0..TRIES {
        for &addr in to {
            socket.send_to(&request, addr).map_err(|source| DiscoverError::Send { to: addr, source })?;
        }
        let until = wait * (round + 1) / TRIES;
        loop {
            let left = until.saturating_sub(start.elapsed());
            if left.is_zero() {
                break;
            }
            socket.set_read_timeout(Some(left)).map_err(bind_err)?;
            // Timeouts end the round; an ICMP "port unreachable" from a host without a
            // server is no answer either.
            let Ok((n, from)) = socket.recv_from(&mut buf) else { continue };
            if let Ok(Packet::ServerInfo(info)) = natnet::decode_packet(&buf[..n], version)
                && !found.iter().any(|s| s.address == from)
            {
                found.push(DiscoveredServer { address: from, info });
            }
        }
    }
    Ok(found)
}
