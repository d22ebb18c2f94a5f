//! Runs a simulated world as fast as the machine allows and records it into a session: the
//! raw serial bytes and NatNet datagrams a host would have received, next to the truth.
//!
//! The flush interval is counted in simulated time; a simulated take can be run again from
//! its seed, so the default policy here flushes less often than a live recorder does.

use std::sync::Arc;

use stretchcap_schemas::streams::{
    RawDatagram, RawSerialChunk, TruthClock, TruthFault, TruthMocapFrame, TruthRound, TruthTrack,
};
use stretchcap_schemas::{FrameIndex, HostTimeNs};
use stretchcap_sessions::{Session, SessionError, StreamWriter};
use stretchcap_sim::mocap::TrackSegment;
use stretchcap_sim::{DeviceClock, FaultKind, World, WorldEvent};

/// What a simulated take produced.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct SimulationSummary {
    /// Simulated seconds.
    pub seconds: f64,
    /// Serial chunks (one per board frame delivered).
    pub serial_chunks: u64,
    /// Serial bytes delivered.
    pub serial_bytes: u64,
    /// NatNet datagrams delivered.
    pub datagrams: u64,
    /// Mocap frames exposed.
    pub mocap_frames: u64,
    /// Board rounds completed.
    pub rounds: u64,
    /// Distinct track ids the mocap issued (ghosts included).
    pub tracks: u64,
    /// Track ids that followed a real marker.
    pub marker_tracks: u64,
    /// Faults injected, by kind.
    pub faults: std::collections::BTreeMap<String, u64>,
    /// Bytes corrupted and dropped on the serial line.
    pub bytes_corrupted: u64,
    /// Bytes dropped on the serial line.
    pub bytes_dropped: u64,
}

/// The label a fault is recorded with.
pub fn fault_label(kind: FaultKind) -> &'static str {
    match kind {
        FaultKind::BoardReset => "board_reset",
        FaultKind::LinkDown => "link_down",
        FaultKind::LinkUp => "link_up",
        FaultKind::UdpLost => "udp_lost",
        FaultKind::UdpDuplicated => "udp_duplicated",
        FaultKind::UdpReordered => "udp_reordered",
    }
}

struct Writers {
    serial: StreamWriter<RawSerialChunk>,
    natnet: StreamWriter<RawDatagram>,
    rounds: StreamWriter<TruthRound>,
    mocap: StreamWriter<TruthMocapFrame>,
    clocks: StreamWriter<TruthClock>,
    faults: StreamWriter<TruthFault>,
}

fn v3f(v: &[[f64; 3]]) -> Vec<[f32; 3]> {
    v.iter().map(|p| p.map(|x| x as f32)).collect()
}

fn clock_row(source: &str, clock: DeviceClock, host_ns: u64) -> TruthClock {
    TruthClock {
        host_time_ns: HostTimeNs(host_ns),
        source: source.into(),
        device_time_us: clock.device_us(host_ns),
        offset_us: clock.offset_us,
        drift_ppm: clock.drift_ppm,
    }
}

/// Runs `world` to its end and records it into `session`, with the NatNet sender named
/// `natnet_source` (`ip:port`). `observe` sees every event first (progress, C3D export).
pub fn record_world(
    mut world: World,
    session: &Arc<Session>,
    natnet_source: &str,
    mut observe: impl FnMut(&WorldEvent),
) -> Result<SimulationSummary, SessionError> {
    let mut w = Writers {
        serial: session.writer()?,
        natnet: session.writer()?,
        rounds: session.writer()?,
        mocap: session.writer()?,
        clocks: session.writer()?,
        faults: session.writer()?,
    };
    let mut summary = SimulationSummary::default();
    let start = world.params().start_ns;
    let end = world.end_ns();
    let mut next_clock = start;
    let marker_vertices = world.scenario().marker_vertices.clone();
    while let Some(event) = world.next_event() {
        let now = event.host_time_ns();
        while next_clock <= now {
            w.clocks.append(clock_row("board", world.board_clock(), next_clock), HostTimeNs(now))?;
            w.clocks.append(clock_row("mocap", world.mocap_clock(), next_clock), HostTimeNs(now))?;
            next_clock += 1_000_000_000;
        }
        observe(&event);
        let t = HostTimeNs(now);
        match event {
            WorldEvent::Serial { host_time_ns, bytes, .. } => {
                summary.serial_bytes += bytes.len() as u64;
                let row = RawSerialChunk { host_time_ns: HostTimeNs(host_time_ns), seq: summary.serial_chunks, bytes };
                summary.serial_chunks += 1;
                w.serial.append(row, t)?;
            }
            WorldEvent::Natnet { host_time_ns, bytes, .. } => {
                let row = RawDatagram {
                    host_time_ns: HostTimeNs(host_time_ns),
                    seq: summary.datagrams,
                    source: natnet_source.to_string(),
                    bytes,
                };
                summary.datagrams += 1;
                w.natnet.append(row, t)?;
            }
            WorldEvent::Mocap(m) => {
                summary.mocap_frames += 1;
                let mut marker_tracks = vec![-1; marker_vertices.len()];
                for o in &m.sample.observed {
                    if let Some(i) = o.marker {
                        marker_tracks[i] = o.track_id;
                    }
                }
                let r = m.limb_to_room;
                let limb_to_room = (0..3)
                    .flat_map(|i| [r.rotation[i][0], r.rotation[i][1], r.rotation[i][2], r.translation[i]])
                    .collect();
                let row = TruthMocapFrame {
                    frame: FrameIndex(m.sample.frame_number),
                    host_time_ns: HostTimeNs(m.sample.exposure_ns),
                    limb_to_room,
                    markers_mm: v3f(&m.markers_local),
                    marker_tracks,
                    drive: m.drive,
                };
                w.mocap.append(row, t)?;
            }
            WorldEvent::Round(r) => {
                summary.rounds += 1;
                let row = TruthRound {
                    board_epoch: r.epoch,
                    round: r.round,
                    start_host_ns: HostTimeNs(r.start_ns),
                    end_host_ns: HostTimeNs(r.end_ns),
                    host_time_ns: HostTimeNs(r.mid_ns),
                    model_pf: r.model_pf,
                    seen_pf: r.seen_pf,
                    drive: r.drive,
                    vertices_mm: v3f(&r.vertices),
                };
                w.rounds.append(row, t)?;
            }
            WorldEvent::Fault { host_time_ns, kind } => {
                *summary.faults.entry(fault_label(kind).to_string()).or_default() += 1;
                let row = TruthFault {
                    host_time_ns: HostTimeNs(host_time_ns),
                    kind: fault_label(kind).into(),
                    detail: String::new(),
                };
                w.faults.append(row, t)?;
            }
        }
    }
    let mut tracks: Vec<TrackSegment> = world.track_segments().to_vec();
    tracks.sort_by_key(|s| (s.first_frame, s.track_id));
    let period_ns = 1e9 / world.scenario().spec.mocap.rate_hz;
    let mut track_writer: StreamWriter<TruthTrack> = session.writer()?;
    for s in &tracks {
        let host = start + (s.first_frame as f64 * period_ns).round() as u64;
        let row = TruthTrack {
            track_id: s.track_id,
            marker: s.marker.map(|m| m as u32),
            vertex: s.marker.map(|m| marker_vertices[m]),
            first_frame: FrameIndex(s.first_frame),
            last_frame: FrameIndex(s.last_frame),
            host_time_ns: HostTimeNs(host),
        };
        track_writer.append(row, HostTimeNs(end))?;
    }
    let ids: std::collections::BTreeSet<i32> = tracks.iter().map(|s| s.track_id).collect();
    let marker_ids: std::collections::BTreeSet<i32> =
        tracks.iter().filter(|s| s.marker.is_some()).map(|s| s.track_id).collect();
    summary.tracks = ids.len() as u64;
    summary.marker_tracks = marker_ids.len() as u64;
    summary.seconds = (end - start) as f64 * 1e-9;
    let log = world.byte_faults();
    summary.bytes_corrupted = log.corrupted;
    summary.bytes_dropped = log.dropped;
    track_writer.close()?;
    w.serial.close()?;
    w.natnet.close()?;
    w.rounds.close()?;
    w.mocap.close()?;
    w.clocks.close()?;
    w.faults.close()?;
    Ok(summary)
}
