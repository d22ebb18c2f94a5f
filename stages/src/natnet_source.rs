//! A NatNet client: sends NAT_CONNECT to the server's command port until SERVERINFO comes
//! back, then receives frames on its data socket (the server learns the socket from a
//! keep-alive, re-sent every second) and feeds them to the mocap stage. When SERVERINFO
//! announces multicast (Motive's default: group 239.255.42.99, data port 1511), or a group
//! is configured, it also joins the group and takes the frames from there.
//!
//! The data socket asks for a 4 MiB receive buffer (about a second of frames at 2400 Hz,
//! ten times OptiTrack's fastest usual rate): with the kernel's default of 208 KiB, a stage that waits for a
//! moment (a segment being compacted) let the kernel drop datagrams unseen. Linux grants at
//! most `net.core.rmem_max`; the size granted is reported by [`bind_data_socket`].

use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};
use std::time::Duration;

use stretchcap_protocol::natnet::{self, NatNetVersion, Packet};
use stretchcap_schemas::SharedClock;
use tokio::net::UdpSocket;
use tokio::sync::watch;

use crate::mocap::{Datagram, ServerAnnounced};
use stretchcap_actors::Edge;

/// How the client takes multicast frames.
#[derive(Clone, Debug, PartialEq)]
pub struct MulticastJoin {
    /// The group to join; `None`: the one the server's SERVERINFO announces.
    pub group: Option<Ipv4Addr>,
    /// The interface to join on (unspecified: the kernel's choice).
    pub interface: Ipv4Addr,
    /// The port the frames are sent to; 0: the data port SERVERINFO announces.
    pub port: u16,
}

/// Where the client connects.
#[derive(Clone, Debug, PartialEq)]
pub struct NatNetSourceConfig {
    /// The server's command socket.
    pub server_command: SocketAddr,
    /// Where to bind the client's data socket (its NAT_CONNECT and keep-alives go from it,
    /// and unicast frames come to it).
    pub bind: SocketAddr,
    /// Joining the multicast group: always when the server announces multicast (with the
    /// announced group unless one is set here), or with the group set here.
    pub multicast: MulticastJoin,
    /// The version to announce in NAT_CONNECT.
    pub version: NatNetVersion,
    /// After this long without a datagram from a connected server, connect again (a
    /// restarted server has forgotten its clients).
    pub silence: Duration,
}

impl NatNetSourceConfig {
    /// The client of the server whose command socket is `server_command`, bound at `bind`,
    /// reconnecting after 2 s of silence.
    pub fn new(server_command: SocketAddr, bind: SocketAddr, version: NatNetVersion) -> Self {
        let interface = match bind.ip() {
            std::net::IpAddr::V4(ip) => ip,
            std::net::IpAddr::V6(_) => Ipv4Addr::UNSPECIFIED,
        };
        let multicast = MulticastJoin { group: None, interface, port: 0 };
        NatNetSourceConfig { server_command, bind, multicast, version, silence: Duration::from_secs(2) }
    }
}

/// The receive buffer asked for on the data socket, bytes.
pub const RECEIVE_BUFFER: usize = 4 << 20;

/// Binds the client's data socket at `addr` with a [`RECEIVE_BUFFER`] receive buffer (or as
/// much as the system grants); returns it and the size granted.
pub fn bind_data_socket(addr: SocketAddr) -> std::io::Result<(UdpSocket, usize)> {
    let socket =
        socket2::Socket::new(socket2::Domain::for_address(addr), socket2::Type::DGRAM, Some(socket2::Protocol::UDP))?;
    // Not granted in full is not an error: the size is reported.
    let _ = socket.set_recv_buffer_size(RECEIVE_BUFFER);
    socket.set_nonblocking(true)?;
    socket.bind(&addr.into())?;
    let granted = socket.recv_buffer_size().unwrap_or(0);
    Ok((UdpSocket::from_std(socket.into())?, granted))
}

/// Binds `group:port` shared (`SO_REUSEADDR`, so other clients on the host and a server's
/// data socket on the same port can be there too) and joins `group` on `interface`.
pub fn join_multicast(group: Ipv4Addr, port: u16, interface: Ipv4Addr) -> std::io::Result<UdpSocket> {
    let addr = SocketAddr::V4(SocketAddrV4::new(group, port));
    let socket = socket2::Socket::new(socket2::Domain::IPV4, socket2::Type::DGRAM, Some(socket2::Protocol::UDP))?;
    socket.set_reuse_address(true)?;
    let _ = socket.set_recv_buffer_size(RECEIVE_BUFFER);
    socket.set_nonblocking(true)?;
    socket.bind(&addr.into())?;
    socket.join_multicast_v4(&group, &interface)?;
    UdpSocket::from_std(socket.into())
}

/// Receives on the multicast socket if there is one, else never.
async fn recv_multicast(socket: Option<&UdpSocket>, buf: &mut [u8]) -> std::io::Result<(usize, SocketAddr)> {
    match socket {
        Some(s) => s.recv_from(buf).await,
        None => std::future::pending().await,
    }
}

/// The client's data socket could not be bound.
#[derive(Debug, thiserror::Error)]
#[error("binding the NatNet data socket at {addr}: {source}")]
pub struct BindError {
    /// The address asked for.
    pub addr: SocketAddr,
    /// Why.
    #[source]
    pub source: std::io::Error,
}

/// A client whose data socket is bound: binding first lets a command fail, naming the
/// address, before it records anything.
#[derive(Debug)]
pub struct BoundNatNetSource {
    config: NatNetSourceConfig,
    socket: UdpSocket,
    granted: usize,
}

impl BoundNatNetSource {
    /// Binds `config.bind` (inside a Tokio runtime).
    pub fn bind(config: NatNetSourceConfig) -> Result<BoundNatNetSource, BindError> {
        let (socket, granted) =
            bind_data_socket(config.bind).map_err(|source| BindError { addr: config.bind, source })?;
        Ok(BoundNatNetSource { config, socket, granted })
    }

    /// Where the data socket is bound.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// Runs the client until `stop` turns true.
    pub async fn run(
        self,
        datagrams: Edge<Datagram>,
        announced: Edge<ServerAnnounced>,
        clock: SharedClock,
        stop: watch::Receiver<bool>,
    ) -> std::io::Result<()> {
        run_bound(self, datagrams, announced, clock, stop).await
    }
}

/// Binds and runs the client until `stop` turns true.
pub async fn run_natnet_source(
    config: NatNetSourceConfig,
    datagrams: Edge<Datagram>,
    announced: Edge<ServerAnnounced>,
    clock: SharedClock,
    stop: watch::Receiver<bool>,
) -> std::io::Result<()> {
    let bound = BoundNatNetSource::bind(config).map_err(|e| std::io::Error::new(e.source.kind(), e.to_string()))?;
    bound.run(datagrams, announced, clock, stop).await
}

async fn run_bound(
    bound: BoundNatNetSource,
    datagrams: Edge<Datagram>,
    announced: Edge<ServerAnnounced>,
    clock: SharedClock,
    mut stop: watch::Receiver<bool>,
) -> std::io::Result<()> {
    let BoundNatNetSource { config, socket, granted } = bound;
    if granted < RECEIVE_BUFFER {
        tracing::warn!(
            "NatNet data socket: receive buffer {granted} bytes granted of {RECEIVE_BUFFER} asked; raise net.core.rmem_max so a busy moment does not drop frames"
        );
    }
    // The first hello announces the configured version; once a server has said which it
    // streams (Motive 2.x: 3.0, 3.x: 4.x), reconnects announce that one.
    let hello = |v: NatNetVersion| natnet::encode_connect("stretchcap", [v.major, v.minor, 0, 0]);
    let mut connect = hello(config.version);
    let keepalive_msg = natnet::encode_keepalive();
    let mut buf = vec![0u8; 65_536];
    let mut multicast_buf = vec![0u8; 65_536];
    let mut server_data: Option<SocketAddr> = None;
    let mut multicast: Option<(SocketAddrV4, Option<UdpSocket>)> = None;
    // Delay, not tokio's default burst: the retry timer is idle while connected, and after
    // minutes of that a burst would send one NAT_CONNECT per missed tick at once (each
    // answered, each announced again: 338 in one soak session).
    let mut retry = tokio::time::interval(Duration::from_millis(500));
    retry.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut keepalive = tokio::time::interval(Duration::from_secs(1));
    keepalive.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut last_data_ns = clock.now().0;
    let silence_ns = u64::try_from(config.silence.as_nanos()).unwrap_or(u64::MAX);
    loop {
        tokio::select! {
            _ = stop.changed() => return Ok(()),
            _ = retry.tick(), if server_data.is_none() => {
                socket.send_to(&connect, config.server_command).await.map_err(|e| {
                    std::io::Error::new(e.kind(), format!("sending NAT_CONNECT to {}: {e}", config.server_command))
                })?;
            }
            _ = keepalive.tick(), if server_data.is_some() => {
                if clock.now().0.saturating_sub(last_data_ns) > silence_ns {
                    // The server went quiet: it may have restarted. Connect again.
                    server_data = None;
                    continue;
                }
                if let Some(to) = server_data {
                    let _ = socket.send_to(&keepalive_msg, to).await;
                }
            }
            r = socket.recv_from(&mut buf) => {
                // An ICMP error from a server not yet up must not end the client.
                let Ok((n, from)) = r else { continue };
                let now = clock.now();
                last_data_ns = now.0;
                if from == config.server_command {
                    if let Ok(Packet::ServerInfo(info)) = natnet::decode_packet(&buf[..n], config.version) {
                        let data = SocketAddr::new(from.ip(), info.data_port);
                        let join = &config.multicast;
                        let group = join.group.or(info.multicast.then(|| Ipv4Addr::from(info.multicast_group)));
                        if let Some(group) = group {
                            let port = if join.port == 0 { info.data_port } else { join.port };
                            let at = SocketAddrV4::new(group, port);
                            if multicast.as_ref().is_none_or(|(m, _)| *m != at) {
                                let failed = |e: std::io::Error| {
                                    std::io::Error::new(
                                        e.kind(),
                                        format!("joining the NatNet multicast group {at} on {}: {e}", join.interface),
                                    )
                                };
                                // A data socket bound to any address on the group's port takes
                                // the group's frames itself; otherwise a socket of its own.
                                let local = socket.local_addr()?;
                                let own = if local.port() == port && local.ip().is_unspecified() {
                                    socket.join_multicast_v4(group, join.interface).map_err(failed)?;
                                    None
                                } else {
                                    Some(join_multicast(group, port, join.interface).map_err(failed)?)
                                };
                                tracing::info!("NatNet: joined multicast group {at} on {}", join.interface);
                                multicast = Some((at, own));
                            }
                        }
                        connect = hello(info.version());
                        let fresh = server_data.replace(data).is_none();
                        let _ = socket.send_to(&keepalive_msg, data).await;
                        // A late answer to an earlier NAT_CONNECT is no new connection.
                        if fresh {
                            let _ = announced.send(ServerAnnounced(info)).await;
                        }
                    }
                    continue;
                }
                let msg = Datagram { host_time_ns: now, source: from.to_string(), bytes: buf[..n].to_vec() };
                if datagrams.send(msg).await.is_err() {
                    return Ok(());
                }
            }
            r = recv_multicast(multicast.as_ref().and_then(|(_, s)| s.as_ref()), &mut multicast_buf) => {
                let Ok((n, from)) = r else { continue };
                let now = clock.now();
                last_data_ns = now.0;
                let msg = Datagram { host_time_ns: now, source: from.to_string(), bytes: multicast_buf[..n].to_vec() };
                if datagrams.send(msg).await.is_err() {
                    return Ok(());
                }
            }
        }
    }
}
