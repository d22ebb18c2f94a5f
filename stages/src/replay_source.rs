//! Feeds a recorded session's raw streams (`raw_serial`, `raw_natnet`) back into the graph in
//! their recorded host-time order, at a multiple of real time or as fast as the graph takes
//! them (then every edge blocks instead of dropping, so nothing is lost).

use std::path::Path;

use stretchcap_schemas::streams::{RawDatagram, RawSerialChunk};
use stretchcap_sessions::{SessionError, StreamReader};

use crate::board::SerialBytes;
use crate::mocap::Datagram;
use stretchcap_actors::Edge;
use stretchcap_actors::{Pace, Pacer};

/// What a replay sent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct ReplayStats {
    /// Serial chunks sent to the board stage.
    pub serial_chunks: u64,
    /// Datagrams sent to the mocap stage.
    pub datagrams: u64,
}

/// Reads both raw streams of `session` (a missing stream is empty).
pub fn read_raw(session: &Path) -> Result<(Vec<RawSerialChunk>, Vec<RawDatagram>), SessionError> {
    let names = stretchcap_sessions::stream_names(session)?;
    let serial = if names.contains("raw_serial") { StreamReader::open(session)?.read_all()? } else { vec![] };
    let natnet = if names.contains("raw_natnet") { StreamReader::open(session)?.read_all()? } else { vec![] };
    Ok((serial, natnet))
}

/// Sends the raw rows into the graph, merged by host time (serial first at a tie).
pub async fn replay_raw(
    serial: Vec<RawSerialChunk>,
    natnet: Vec<RawDatagram>,
    to_board: Edge<SerialBytes>,
    to_mocap: Option<Edge<Datagram>>,
    pace: Pace,
) -> ReplayStats {
    let start = serial
        .first()
        .map(|r| r.host_time_ns.0)
        .into_iter()
        .chain(natnet.first().map(|r| r.host_time_ns.0))
        .min()
        .unwrap_or(0);
    let pacer = Pacer::start(pace, start);
    let mut stats = ReplayStats::default();
    let (mut s, mut n) = (serial.into_iter().peekable(), natnet.into_iter().peekable());
    loop {
        let serial_next = match (s.peek(), n.peek()) {
            (Some(a), Some(b)) => a.host_time_ns.0 <= b.host_time_ns.0,
            (Some(_), None) => true,
            (None, Some(_)) => false,
            (None, None) => break,
        };
        if serial_next {
            let Some(r) = s.next() else { break };
            pacer.wait_for(r.host_time_ns.0).await;
            if to_board.send(SerialBytes { host_time_ns: r.host_time_ns, bytes: r.bytes }).await.is_ok() {
                stats.serial_chunks += 1;
            }
        } else {
            let Some(r) = n.next() else { break };
            pacer.wait_for(r.host_time_ns.0).await;
            if let Some(to) = &to_mocap
                && to.send(Datagram { host_time_ns: r.host_time_ns, source: r.source, bytes: r.bytes }).await.is_ok()
            {
                stats.datagrams += 1;
            }
        }
    }
    stats
}
