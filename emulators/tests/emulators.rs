//! The emulators through the real paths: the board's bytes over a pty pair read back from
//! the pty's device path, and the mocap's NatNet over UDP loopback after NAT_CONNECT.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::time::Duration;

use stretchcap_actors::{Pace, Pacer};
use stretchcap_emulators::natnet_server::{NatNetServer, NatNetServerConfig, natnet_event};
use stretchcap_emulators::serial_emitter::{emit_serial, serial_event};
use stretchcap_emulators::shipped::load_scenario;
use stretchcap_emulators::world_thread::spawn_world;
use stretchcap_protocol::board::{BoardDecoder, BoardFrame, Decoded};
use stretchcap_protocol::natnet::{self, Packet};
use stretchcap_sim::{FaultPlan, Scenario, World, WorldEvent, WorldParams};
use tokio::io::AsyncReadExt;
use tokio_serial::{SerialPort, SerialPortBuilderExt};

fn world(name: &str, seconds: f64, faults: FaultPlan) -> World {
    let l = load_scenario(name, None).unwrap();
    let scenario = Scenario::new(l.spec, &l.layout, l.mesh, 21, seconds).unwrap();
    World::new(scenario, &l.layout, WorldParams { faults, ..WorldParams::default() }, 21)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_board_emulator_on_a_pty_delivers_every_frame_in_order() {
    let expected: Vec<BoardFrame> = world("poke", 2.0, FaultPlan::default())
        .filter_map(|e| match e {
            WorldEvent::Serial { emitted, .. } => Some(emitted.frame),
            _ => None,
        })
        .collect();
    let (master, slave) = tokio_serial::SerialStream::pair().unwrap();
    let path = slave.name().unwrap();
    let mut reader = tokio_serial::new(&path, 921_600).open_native_async().unwrap();
    let w = world("poke", 2.0, FaultPlan::default());
    let start = w.params().start_ns;
    let events = spawn_world(w, serial_event, 256).unwrap();
    let mut master = Some(master);
    let emitter = tokio::spawn(emit_serial(
        events,
        move || master.take().ok_or_else(|| std::io::Error::other("reopened")),
        Pacer::start(Pace::Max, start),
    ));
    let mut decoder = BoardDecoder::default();
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    while got.len() < expected.len() {
        let n = tokio::time::timeout(Duration::from_secs(10), reader.read(&mut buf))
            .await
            .expect("pty read timed out")
            .unwrap();
        assert!(n > 0, "the pty closed after {} of {} frames", got.len(), expected.len());
        for d in decoder.push(&buf[..n]) {
            match d {
                Decoded::Frame(f) => got.push(f),
                other => panic!("a clean pty delivered a bad chunk: {other:?}"),
            }
        }
    }
    let (stats, _port) = emitter.await.unwrap().unwrap();
    assert_eq!(stats.frames as usize, expected.len());
    assert_eq!(got, expected, "the pty carries the board's frames unchanged");
    drop(slave);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_mocap_emulator_answers_nat_connect_and_streams_frames_over_udp() {
    let expected: Vec<Vec<u8>> = world("elbow", 1.0, FaultPlan::default())
        .filter_map(|e| match e {
            WorldEvent::Natnet { bytes, .. } => Some(bytes),
            _ => None,
        })
        .collect();
    let config = NatNetServerConfig {
        command: "127.0.0.1:0".parse().unwrap(),
        data: "127.0.0.1:0".parse().unwrap(),
        destinations: vec![],
        multicast: None,
        version: WorldParams::default().natnet,
    };
    let server = NatNetServer::bind(&config).await.unwrap();
    let (command, data) = (server.command_addr().unwrap(), server.data_addr().unwrap());
    let w = world("elbow", 1.0, FaultPlan::default());
    let start = w.params().start_ns;
    // The client connects, and its data socket sends a keep-alive so the server learns
    // where to send; both wait in the sockets until the server runs.
    let client = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
    client.send_to(&natnet::encode_connect("test", [4, 1, 0, 0]), command).await.unwrap();
    let receiver = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let keep_alive = natnet::encode_keepalive();
    receiver.send_to(&keep_alive, data).await.unwrap();
    let events = spawn_world(w, natnet_event, 256).unwrap();
    let serve = tokio::spawn(server.run(events, Pacer::start(Pace::RealTime(4.0), start)));
    let mut buf = vec![0u8; 4096];
    let (n, _) = tokio::time::timeout(Duration::from_secs(5), client.recv_from(&mut buf)).await.unwrap().unwrap();
    let Packet::ServerInfo(info) = natnet::decode_packet(&buf[..n], config.version).unwrap() else {
        panic!("no SERVERINFO")
    };
    assert_eq!(info.data_port, data.port());
    assert_eq!(info.natnet_version[..2], [4, 1]);
    let mut got = Vec::new();
    while got.len() < expected.len() {
        let (n, from) = tokio::time::timeout(Duration::from_secs(5), receiver.recv_from(&mut buf))
            .await
            .expect("frames stopped")
            .unwrap();
        assert_eq!(from, data, "frames come from the data port");
        got.push(buf[..n].to_vec());
    }
    let stats = serve.await.unwrap().unwrap();
    assert_eq!(stats.connects, 1);
    assert_eq!(got, expected, "every datagram arrives as sent");
    let Packet::Frame(f) = natnet::decode_packet(&got[50], config.version).unwrap() else { panic!() };
    assert_eq!(f.frame_number, 50);
}
