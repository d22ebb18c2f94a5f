//! The serial source on a real pty: what the board sent before the recording opened its port
//! is discarded and counted, what it sends afterwards is read. (A port reopened during a take
//! keeps what it holds: `board_stage.rs` unplugs and replugs one.)

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use kameo::actor::{Actor, ActorRef, Spawn};
use kameo::message::{Context, Message};
use stretchcap_actors::{Spawner, SystemClock};
use stretchcap_stages::board::{PortEvent, SerialBytes};
use stretchcap_stages::serial_source::{SerialSourceConfig, run_serial_source};
use tokio::io::AsyncWriteExt;
use tokio::sync::watch;
use tokio_serial::SerialPort;

#[derive(Default, Clone)]
struct Seen {
    bytes: Arc<Mutex<Vec<u8>>>,
    events: Arc<Mutex<Vec<PortEvent>>>,
}

struct Collector(Seen);

impl Actor for Collector {
    type Args = Seen;
    type Error = kameo::error::Infallible;

    async fn on_start(seen: Seen, _: ActorRef<Self>) -> Result<Self, Self::Error> {
        Ok(Collector(seen))
    }
}

impl Message<SerialBytes> for Collector {
    type Reply = ();
    async fn handle(&mut self, m: SerialBytes, _: &mut Context<Self, ()>) {
        self.0.bytes.lock().unwrap().extend_from_slice(&m.bytes);
    }
}

impl Message<PortEvent> for Collector {
    type Reply = ();
    async fn handle(&mut self, m: PortEvent, _: &mut Context<Self, ()>) {
        self.0.events.lock().unwrap().push(m);
    }
}

async fn wait_for(what: &str, mut done: impl FnMut() -> bool) {
    let start = Instant::now();
    while !done() {
        assert!(start.elapsed() < Duration::from_secs(10), "timed out waiting for {what}");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bytes_sent_before_the_take_are_discarded_and_counted() {
    let text = "[session]\nname = \"t\"\noutput_dir = \"out\"\n";
    let cfg = Arc::new(stretchcap_settings::parse_str(text, std::path::Path::new("t.toml")).unwrap());
    let spawner = Spawner::new(cfg, SystemClock::shared());
    let seen = Seen::default();
    let collector = Collector::spawn(seen.clone());

    let (mut master, slave) = tokio_serial::SerialStream::pair().unwrap();
    let path = slave.name().unwrap();
    // The board streams before anyone reads: 1,000 bytes wait in the pty.
    let before = vec![b'x'; 1000];
    master.write_all(&before).await.unwrap();
    master.flush().await.unwrap();
    tokio::time::sleep(Duration::from_millis(50)).await;

    let (stop_tx, stop_rx) = watch::channel(false);
    let source = tokio::spawn(run_serial_source(
        SerialSourceConfig::new(&path, 921_600),
        spawner.edge("source->collector", "board", &collector),
        spawner.edge("source->collector.events", "board", &collector),
        SystemClock::shared(),
        stop_rx,
    ));
    wait_for("the port to open", || !seen.events.lock().unwrap().is_empty()).await;
    let after = b"after the port opened".to_vec();
    master.write_all(&after).await.unwrap();
    master.flush().await.unwrap();
    wait_for("the bytes sent after the open", || seen.bytes.lock().unwrap().len() >= after.len()).await;
    tokio::time::sleep(Duration::from_millis(50)).await;
    stop_tx.send(true).unwrap();
    source.await.unwrap();

    assert_eq!(*seen.bytes.lock().unwrap(), after, "only what came after the open is read");
    match seen.events.lock().unwrap().first() {
        Some(PortEvent::Opened { after_gap_ns: None, discarded_bytes, .. }) => {
            assert_eq!(*discarded_bytes, before.len() as u64, "the backlog is counted");
        }
        other => panic!("the first event is the first open, got {other:?}"),
    }
    drop(slave);
}
