//! The NatNet client against a server that goes quiet: it connects again once per silence,
//! one NAT_CONNECT at a time, and announces each connection once.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use kameo::actor::{Actor, ActorRef, Spawn};
use kameo::message::{Context, Message};
use stretchcap_actors::{Spawner, SystemClock};
use stretchcap_protocol::natnet::{self, NatNetVersion, Packet, ServerInfo};
use stretchcap_stages::mocap::{Datagram, ServerAnnounced};
use stretchcap_stages::natnet_source::{NatNetSourceConfig, run_natnet_source};
use tokio::net::UdpSocket;
use tokio::sync::watch;

/// Counts what the client hands on.
#[derive(Default, Clone)]
struct Seen {
    datagrams: Arc<Mutex<usize>>,
    announced: Arc<Mutex<usize>>,
}

struct Collector(Seen);

impl Actor for Collector {
    type Args = Seen;
    type Error = kameo::error::Infallible;

    async fn on_start(seen: Seen, _: ActorRef<Self>) -> Result<Self, Self::Error> {
        Ok(Collector(seen))
    }
}

impl Message<Datagram> for Collector {
    type Reply = ();
    async fn handle(&mut self, _: Datagram, _: &mut Context<Self, ()>) {
        *self.0.datagrams.lock().unwrap() += 1;
    }
}

impl Message<ServerAnnounced> for Collector {
    type Reply = ();
    async fn handle(&mut self, _: ServerAnnounced, _: &mut Context<Self, ()>) {
        *self.0.announced.lock().unwrap() += 1;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_silent_server_is_connected_again_once_per_silence_without_a_burst() {
    let text = "[session]\nname = \"t\"\noutput_dir = \"out\"\n";
    let cfg = Arc::new(stretchcap_settings::parse_str(text, std::path::Path::new("t.toml")).unwrap());
    let spawner = Spawner::new(cfg, SystemClock::shared());
    let seen = Seen::default();
    let collector = Collector::spawn(seen.clone());
    let command = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let data = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let info = ServerInfo {
        name: "quiet".into(),
        app_version: [1, 0, 0, 0],
        natnet_version: [4, 1, 0, 0],
        clock_frequency: 1_000_000,
        data_port: data.local_addr().unwrap().port(),
        multicast: false,
        multicast_group: [0; 4],
    };
    let (stop_tx, stop_rx) = watch::channel(false);
    let client = tokio::spawn(run_natnet_source(
        NatNetSourceConfig::new(
            command.local_addr().unwrap(),
            "127.0.0.1:0".parse().unwrap(),
            NatNetVersion { major: 4, minor: 1 },
        ),
        spawner.edge("natnet->collector", "mocap", &collector),
        spawner.edge("natnet->collector.server", "mocap", &collector),
        SystemClock::shared(),
        stop_rx,
    ));
    // The server: answers every NAT_CONNECT; streams a datagram every 10 ms for the first
    // 4 s to whoever sent the keep-alive, then goes quiet (the command port still answers)
    // for 7 s: more than three silences of 2 s.
    let t0 = Instant::now();
    let mut connects: Vec<Duration> = Vec::new();
    let mut client_data = None;
    let (mut buf, mut data_buf) = (vec![0u8; 2048], vec![0u8; 2048]);
    let mut tick = tokio::time::interval(Duration::from_millis(10));
    while t0.elapsed() < Duration::from_secs(11) {
        tokio::select! {
            r = command.recv_from(&mut buf) => {
                let (n, from) = r.unwrap();
                if matches!(natnet::decode_packet(&buf[..n], NatNetVersion { major: 4, minor: 1 }), Ok(Packet::Connect)) {
                    connects.push(t0.elapsed());
                    command.send_to(&natnet::encode_server_info(&info), from).await.unwrap();
                }
            }
            r = data.recv_from(&mut data_buf) => client_data = Some(r.unwrap().1),
            _ = tick.tick() => {
                if let Some(to) = client_data
                    && t0.elapsed() < Duration::from_secs(4)
                {
                    data.send_to(b"frame", to).await.unwrap();
                }
            }
        }
    }
    // A NAT_CONNECT answered in the loop's last moment is announced after it: let the client
    // read that answer before it is stopped (CI once counted 4 connects and 3 announcements,
    // the fourth answered at 11.0017 s).
    tokio::time::sleep(Duration::from_millis(300)).await;
    let _ = stop_tx.send(true);
    client.await.unwrap().unwrap();
    let (datagrams, announced) = (*seen.datagrams.lock().unwrap(), *seen.announced.lock().unwrap());
    eprintln!("{} connects at {connects:?}; {datagrams} datagrams, {announced} announcements", connects.len());
    assert!(datagrams > 200, "{datagrams} datagrams");
    // The first connection, then one per silence: at least two more in 7 quiet seconds.
    assert!(connects.len() >= 3 && connects.len() <= 6, "{connects:?}");
    let closest = connects.windows(2).map(|w| w[1] - w[0]).min().unwrap();
    assert!(closest > Duration::from_millis(400), "NAT_CONNECTs {closest:?} apart: {connects:?}");
    assert_eq!(announced, connects.len(), "each connection announced once");
}
