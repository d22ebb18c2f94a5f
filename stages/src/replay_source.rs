//! Feeds a recorded session's raw streams (`raw_serial`, `raw_natnet`) back into the graph in
//! their recorded host-time order, at a multiple of real time or as fast as the graph takes
//! them (then every edge blocks instead of dropping, so nothing is lost).

use std::path::Path;

use stretchcap_schemas::streams::{RawDatagram, RawSerialChunk};
use stretchcap_schemas::{StreamRecord, board_stream};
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
    replay_rig(vec![serial], natnet, vec![to_board], to_mocap, pace).await
}

/// Reads the raw streams of every board of a rig's session (`raw_serial`, then
/// `raw_serial.board1`, ... while they exist; see [`stretchcap_schemas::board_stream`]) and
/// its `raw_natnet`.
pub fn read_raw_rig(session: &Path) -> Result<(Vec<Vec<RawSerialChunk>>, Vec<RawDatagram>), SessionError> {
    let names = stretchcap_sessions::stream_names(session)?;
    let (first, natnet) = read_raw(session)?;
    let mut boards = vec![first];
    loop {
        let name = board_stream(RawSerialChunk::STREAM, boards.len());
        if !names.contains(&name) {
            break;
        }
        boards.push(StreamReader::open_named(session, &name)?.read_all()?);
    }
    Ok((boards, natnet))
}

/// Where the next row comes from: a board (its index) or the mocap.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Source {
    Board(usize),
    Mocap,
}

/// [`replay_raw`] for a rig of several boards: `serial[i]` goes to `to_boards[i]`, every
/// row in host-time order (at a tie, boards before the mocap and a lower board first), each
/// turn's rows as one batch to each board that has some and one to the mocap stage.
pub async fn replay_rig(
    serial: Vec<Vec<RawSerialChunk>>,
    natnet: Vec<RawDatagram>,
    to_boards: Vec<Edge<Rows<SerialBytes>>>,
    to_mocap: Option<Edge<Rows<Datagram>>>,
    pace: Pace,
) -> ReplayStats {
    let start = serial
        .iter()
        .filter_map(|b| b.first())
        .map(|r| r.host_time_ns.0)
        .chain(natnet.first().map(|r| r.host_time_ns.0))
        .min()
        .unwrap_or(0);
    let pacer = Pacer::start(pace, start);
    let mut stats = ReplayStats::default();
    let mut boards: Vec<_> = serial.into_iter().map(|b| b.into_iter().peekable()).collect();
    let mut n = natnet.into_iter().peekable();
    // The earliest head of all sources, with its host time.
    let next = |boards: &mut Vec<std::iter::Peekable<std::vec::IntoIter<RawSerialChunk>>>,
                n: &mut std::iter::Peekable<std::vec::IntoIter<RawDatagram>>| {
        let mut best: Option<(Source, u64)> = None;
        for (i, b) in boards.iter_mut().enumerate() {
            if let Some(r) = b.peek()
                && best.is_none_or(|(_, t)| r.host_time_ns.0 < t)
            {
                best = Some((Source::Board(i), r.host_time_ns.0));
            }
        }
        if let Some(r) = n.peek()
            && best.is_none_or(|(_, t)| r.host_time_ns.0 < t)
        {
            best = Some((Source::Mocap, r.host_time_ns.0));
        }
        best
    };
    while let Some((_, first)) = next(&mut boards, &mut n) {
        pacer.wait_for(first).await;
        let mut reads: Vec<Vec<SerialBytes>> = vec![Vec::new(); boards.len()];
        let (mut datagrams, mut taken) = (Vec::new(), 0);
        while taken < REPLAY_BATCH {
            let Some((source, t)) = next(&mut boards, &mut n) else { break };
            if t > first && !pacer.is_due(t) {
                break;
            }
            match source {
                Source::Board(i) => {
                    let Some(r) = boards[i].next() else { break };
                    reads[i].push(SerialBytes { host_time_ns: r.host_time_ns, bytes: r.bytes });
                }
                Source::Mocap => {
                    let Some(r) = n.next() else { break };
                    datagrams.push(Datagram { host_time_ns: r.host_time_ns, source: r.source, bytes: r.bytes });
                }
            }
            taken += 1;
        }
        for (reads, to) in reads.into_iter().zip(&to_boards) {
            let nr = reads.len() as u64;
            if nr > 0 && to.send(Rows(reads)).await.is_ok() {
                stats.serial_chunks += nr;
            }
        }
        let nd = datagrams.len() as u64;
        if nd > 0
            && let Some(to) = &to_mocap
            && to.send(Rows(datagrams)).await.is_ok()
        {
            stats.datagrams += nd;
        }
    }
    stats
}
