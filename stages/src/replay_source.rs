//! Feeds a recorded session's raw streams (`raw_serial`, `raw_natnet`) back into the graph in
//! their recorded host-time order, at a multiple of real time or as fast as the graph takes
//! them (then every edge blocks instead of dropping, so nothing is lost).

use std::path::Path;

use stretchcap_schemas::streams::{RawDatagram, RawSerialChunk};
use stretchcap_sessions::{SessionError, StreamReader};

use crate::board::SerialBytes;
use crate::mocap::Datagram;
use stretchcap_actors::{Edge, Rows};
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

/// At most this many reads or datagrams in one message. A replay at full speed sends every
/// row that is due in batches (per-message costs were most of the graph's time: waking
/// actors, queues, allocations); a paced replay sends what is due, mostly one at a time.
/// 1024 is about 0.7 s of the prototype's take; from 256 it took the 600 s replay's wall
/// time from 1.20-1.26 s to 0.96-1.11 s (`docs/benchmarks.md`, acquisition), and it is
/// small enough that the synchronizer's queues stay short.
pub const REPLAY_BATCH: usize = 1024;

/// Sends the raw rows into the graph, merged by host time (serial first at a tie): each
/// turn, the next row once it is due and every row after it already due (at most
/// [`REPLAY_BATCH`]), as one batch to the board and one to the mocap stage.
pub async fn replay_raw(
    serial: Vec<RawSerialChunk>,
    natnet: Vec<RawDatagram>,
    to_board: Edge<Rows<SerialBytes>>,
    to_mocap: Option<Edge<Rows<Datagram>>>,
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
        let next = |s: &mut std::iter::Peekable<std::vec::IntoIter<RawSerialChunk>>,
                    n: &mut std::iter::Peekable<std::vec::IntoIter<RawDatagram>>| {
            match (s.peek(), n.peek()) {
                (Some(a), Some(b)) => {
                    Some((a.host_time_ns.0 <= b.host_time_ns.0, a.host_time_ns.0.min(b.host_time_ns.0)))
                }
                (Some(a), None) => Some((true, a.host_time_ns.0)),
                (None, Some(b)) => Some((false, b.host_time_ns.0)),
                (None, None) => None,
            }
        };
        let Some((_, first)) = next(&mut s, &mut n) else { break };
        pacer.wait_for(first).await;
        let (mut reads, mut datagrams) = (Vec::new(), Vec::new());
        while reads.len() + datagrams.len() < REPLAY_BATCH {
            let Some((serial_next, t)) = next(&mut s, &mut n) else { break };
            if t > first && !pacer.is_due(t) {
                break;
            }
            if serial_next {
                let Some(r) = s.next() else { break };
                reads.push(SerialBytes { host_time_ns: r.host_time_ns, bytes: r.bytes });
            } else {
                let Some(r) = n.next() else { break };
                datagrams.push(Datagram { host_time_ns: r.host_time_ns, source: r.source, bytes: r.bytes });
            }
        }
        let (nr, nd) = (reads.len() as u64, datagrams.len() as u64);
        if nr > 0 && to_board.send(Rows(reads)).await.is_ok() {
            stats.serial_chunks += nr;
        }
        if nd > 0
            && let Some(to) = &to_mocap
            && to.send(Rows(datagrams)).await.is_ok()
        {
            stats.datagrams += nd;
        }
    }
    stats
}
