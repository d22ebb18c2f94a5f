//! The take of `bench acquisition --rig large`: four 144-cell boards and a mocap of 200
//! markers at 360 Hz, the load issue 22 asks the acquisition graph to carry at ten times
//! real time.
//!
//! Each board is the biceps sheet (`biceps-144`, 144 cells, its board reading its four
//! groups one after another) in a take of its own (seeds 1 to 4), standing for four sheets
//! on one subject: the graph's work per round and per marker does not depend on which
//! motion made them. The mocap runs at 360 Hz in every take, and each frame the rig sends
//! is one NatNet frame carrying the four sheets' markers (30 each) and, to make up the 200,
//! the first 80 of them again 1 m to the side: a stand-in for the rest of a full-body
//! marker set, whose markers cost the graph what a sheet's do.

use std::collections::BTreeMap;

use rayon::prelude::*;
use stretchcap_emulators::world::WorldSpec;
use stretchcap_protocol::natnet::{FrameOfData, Packet, decode_packet, encode_frame};
use stretchcap_schemas::HostTimeNs;
use stretchcap_schemas::streams::{RawDatagram, RawSerialChunk};
use stretchcap_sim::{World, WorldEvent};
use stretchcap_stages::graph::{BoardSpec, GraphSpec};

/// The large rig's boards.
pub const BOARDS: usize = 4;
/// The large rig's markers per mocap frame.
pub const MARKERS: usize = 200;
/// The large rig's mocap rate, Hz.
pub const MOCAP_HZ: f64 = 360.0;
/// The sheet every board of the large rig reads.
pub const SCENARIO: &str = "biceps";
/// How far the stand-in markers sit from the sheets' markers they copy, m.
const STAND_IN_OFFSET_M: f32 = 1.0;
/// Track ids of sheet `k`'s markers are offset by `k` times this (and the stand-ins by
/// [`BOARDS`] times it), so no two markers of a frame share an id.
const ID_STRIDE: i32 = 1 << 20;
/// Where the rig's frames come from, as a datagram's source.
const SOURCE: &str = "127.0.0.1:1511";

/// A simulated take of a rig: each board's raw serial chunks and the mocap's datagrams.
pub struct RigTake {
    /// Per board, its chunks in arrival order.
    pub serial: Vec<Vec<RawSerialChunk>>,
    /// The mocap's datagrams in arrival order.
    pub datagrams: Vec<RawDatagram>,
    /// Board rounds the boards completed, over all boards.
    pub rounds: u64,
    /// Mocap frames sent.
    pub frames: u64,
    /// The graph that records it: one board per sheet, every take's mocap merged.
    pub spec: GraphSpec,
}

/// One board's take: its chunks, its mocap frames by frame number (with their arrival and
/// any packet that is not a frame, as it came), and its rounds.
struct BoardTake {
    serial: Vec<RawSerialChunk>,
    frames: BTreeMap<u64, (u64, FrameOfData)>,
    other_packets: Vec<(u64, Vec<u8>)>,
    rounds: u64,
}

/// Simulates `seconds` of the large rig (four boards in parallel where there are cores).
pub fn large_rig(seconds: f64) -> stretchcap_workflows::Result<RigTake> {
    let built: Vec<_> = (0..BOARDS)
        .map(|board| {
            // The shipped sheet and its board as `simulate` builds them, the mocap at 360 Hz.
            let mut spec = WorldSpec::shipped(SCENARIO);
            (spec.seed, spec.duration) = (board as u64 + 1, Some(seconds));
            let mut built = spec.build()?;
            built.scenario.spec.mocap.rate_hz = MOCAP_HZ;
            Ok(built)
        })
        .collect::<stretchcap_workflows::Result<_>>()?;
    let natnet = built[0].params.natnet;
    let takes: Vec<BoardTake> = built.par_iter().map(|b| board_take(b.world(), natnet)).collect();
    let datagrams = merged_mocap(&takes, natnet);
    let (first, sensor) = (&built[0], &built[0].scenario.spec.sensor);
    let ne555 = first.params.board.ne555;
    let board = BoardSpec::of_layout(&first.layout, ne555, sensor.epsilon_r, sensor.dielectric_mm);
    let graph = GraphSpec {
        more_boards: vec![board; BOARDS - 1],
        ..GraphSpec::replay(&first.layout, ne555, sensor.epsilon_r, sensor.dielectric_mm, natnet)
    };
    Ok(RigTake {
        rounds: takes.iter().map(|t| t.rounds).sum(),
        frames: takes.first().map_or(0, |t| t.frames.len() as u64),
        serial: takes.into_iter().map(|t| t.serial).collect(),
        datagrams,
        spec: graph,
    })
}

/// Runs one board's world to its end, keeping what reaches the host.
fn board_take(mut world: World, natnet: stretchcap_protocol::natnet::NatNetVersion) -> BoardTake {
    let mut take = BoardTake { serial: Vec::new(), frames: BTreeMap::new(), other_packets: Vec::new(), rounds: 0 };
    while let Some(event) = world.next_event() {
        match event {
            WorldEvent::Serial { host_time_ns, bytes, .. } => {
                let seq = take.serial.len() as u64;
                take.serial.push(RawSerialChunk { host_time_ns: HostTimeNs(host_time_ns), seq, bytes });
            }
            WorldEvent::Natnet { host_time_ns, bytes, frame_number } => match decode_packet(&bytes, natnet) {
                Ok(Packet::Frame(f)) => {
                    take.frames.insert(frame_number, (host_time_ns, *f));
                }
                // The world's own packets decode; anything else goes on as it came.
                _ => take.other_packets.push((host_time_ns, bytes)),
            },
            WorldEvent::Round(_) => take.rounds += 1,
            WorldEvent::Mocap(_) | WorldEvent::Fault { .. } => {}
        }
    }
    take
}

/// The rig's mocap: at each of the first take's frames (and its arrival), one frame with
/// every take's markers of the same frame number, then the stand-ins up to [`MARKERS`];
/// the first take's other packets as they came.
fn merged_mocap(takes: &[BoardTake], natnet: stretchcap_protocol::natnet::NatNetVersion) -> Vec<RawDatagram> {
    let Some(first) = takes.first() else { return Vec::new() };
    let mut out: Vec<(u64, Vec<u8>)> = first.other_packets.clone();
    for (number, (arrival, frame)) in &first.frames {
        let mut merged = frame.clone();
        merged.labeled_markers.clear();
        for (k, take) in takes.iter().enumerate() {
            let Some((_, f)) = take.frames.get(number) else { continue };
            let offset = k as i32 * ID_STRIDE;
            merged.labeled_markers.extend(f.labeled_markers.iter().map(|m| {
                let mut m = m.clone();
                m.id = m.id.wrapping_add(offset);
                m
            }));
        }
        let sheets = merged.labeled_markers.len();
        if sheets > 0 {
            for i in 0..MARKERS.saturating_sub(sheets) {
                let mut m = merged.labeled_markers[i % sheets].clone();
                m.id = m.id.wrapping_add((BOARDS + i / sheets) as i32 * ID_STRIDE);
                m.position[0] += STAND_IN_OFFSET_M;
                merged.labeled_markers.push(m);
            }
        }
        out.push((*arrival, encode_frame(&merged, natnet)));
    }
    out.sort_by_key(|(t, _)| *t);
    out.into_iter()
        .enumerate()
        .map(|(seq, (t, bytes))| RawDatagram {
            host_time_ns: HostTimeNs(t),
            seq: seq as u64,
            source: SOURCE.to_string(),
            bytes,
        })
        .collect()
}
