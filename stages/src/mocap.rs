//! The mocap-ingest stage: NatNet datagrams in; raw datagrams and mocap frames out.
//! Malformed or truncated packets are counted and dropped, duplicates (the same frame
//! number again) too; the server's NatNet version, learned from SERVERINFO, picks the
//! packet layout.

use std::collections::VecDeque;

use kameo::actor::{Actor, ActorRef};
use kameo::message::{Context, Message};
use stretchcap_protocol::natnet::{self, FrameOfData, NatNetVersion, Packet, ServerInfo};
use stretchcap_schemas::streams::{EventKind, MocapFrame, MocapMarker, RawDatagram};
use stretchcap_schemas::{FrameIndex, HostTimeNs};

use stretchcap_actors::{Drain, Edge, Rows, StageContext, fan_out};

/// A datagram from the mocap server (or replayed from `raw_natnet`).
#[derive(Clone, Debug, PartialEq)]
pub struct Datagram {
    /// When it was received.
    pub host_time_ns: HostTimeNs,
    /// The sender, `ip:port`.
    pub source: String,
    /// The bytes.
    pub bytes: Vec<u8>,
}

/// The server told us who it is.
#[derive(Clone, Debug, PartialEq)]
pub struct ServerAnnounced(pub ServerInfo);

/// Where the mocap stage sends what it makes.
#[derive(Clone, Debug)]
pub struct MocapOutputs {
    /// Raw datagrams (`raw_natnet`); `None` when they are recorded already.
    pub raw: Option<Edge<Rows<RawDatagram>>>,
    /// Decoded frames, to every listed edge (recorder, synchronizer).
    pub frames: Vec<Edge<Rows<MocapFrame>>>,
}

/// The mocap stage's arguments.
#[derive(Clone, Debug)]
pub struct MocapStageArgs {
    /// Its context.
    pub stage: StageContext,
    /// The NatNet version until a SERVERINFO says otherwise.
    pub version: NatNetVersion,
    /// Host-tick frequency until a SERVERINFO says otherwise, Hz.
    pub clock_frequency: u64,
    /// Outputs.
    pub out: MocapOutputs,
}

/// The mocap-ingest stage.
pub struct MocapStage {
    args: MocapStageArgs,
    recent: VecDeque<i32>,
    seq: u64,
    malformed: u64,
    duplicates: u64,
}

impl Actor for MocapStage {
    type Args = MocapStageArgs;
    type Error = kameo::error::Infallible;

    async fn on_start(args: Self::Args, _: ActorRef<Self>) -> Result<Self, Self::Error> {
        args.stage.begin_epoch();
        Ok(MocapStage { args, recent: VecDeque::new(), seq: 0, malformed: 0, duplicates: 0 })
    }

    stretchcap_actors::stage_hooks!(rebuild);
}

/// A NatNet frame as a `mocap_frames` row; positions from metres to mm.
pub fn mocap_frame(f: &FrameOfData, clock_frequency: u64, host_time_ns: HostTimeNs) -> MocapFrame {
    let per_s = clock_frequency.max(1) as f64;
    MocapFrame {
        frame: FrameIndex(u64::try_from(f.frame_number).unwrap_or(0)),
        mocap_time_s: f.mid_exposure_ticks as f64 / per_s,
        transmit_time_s: f.transmit_ticks as f64 / per_s,
        host_time_ns,
        markers: f
            .labeled_markers
            .iter()
            .map(|m| MocapMarker {
                track_id: m.id,
                x_mm: m.position[0] * 1e3,
                y_mm: m.position[1] * 1e3,
                z_mm: m.position[2] * 1e3,
                residual_mm: m.residual,
                labeled: m.params & natnet::MARKER_UNLABELED == 0,
            })
            .collect(),
    }
}

impl Message<Datagram> for MocapStage {
    type Reply = ();

    async fn handle(&mut self, msg: Datagram, _: &mut Context<Self, ()>) {
        self.ingest(vec![msg]).await;
    }
}

/// Many datagrams at once (a replay at full speed): one message to each output for the lot.
impl Message<Rows<Datagram>> for MocapStage {
    type Reply = ();

    async fn handle(&mut self, msg: Rows<Datagram>, _: &mut Context<Self, ()>) {
        self.ingest(msg.0).await;
    }
}

impl MocapStage {
    /// Decodes `datagrams` in order and sends what they make, one batch per output.
    async fn ingest(&mut self, datagrams: Vec<Datagram>) {
        let mut raw = Vec::with_capacity(datagrams.len());
        let mut frames = Vec::with_capacity(datagrams.len());
        for msg in datagrams {
            let seq = self.seq;
            self.seq += 1;
            match natnet::decode_packet(&msg.bytes, self.args.version) {
                Ok(Packet::Frame(f)) => {
                    if self.recent.contains(&f.frame_number) {
                        self.duplicates += 1;
                        self.args.stage.emit(EventKind::Drop, 1, format!("duplicate mocap frame {}", f.frame_number));
                    } else {
                        self.recent.push_back(f.frame_number);
                        if self.recent.len() > 64 {
                            self.recent.pop_front();
                        }
                        frames.push(mocap_frame(&f, self.args.clock_frequency, msg.host_time_ns));
                    }
                }
                Ok(Packet::ServerInfo(info)) => self.announce(info),
                Ok(_) => {}
                Err(e) => {
                    self.malformed += 1;
                    self.args.stage.emit(
                        EventKind::Drop,
                        1,
                        format!("malformed NatNet packet {seq} ({} bytes): {e}", msg.bytes.len()),
                    );
                }
            }
            raw.push(RawDatagram { host_time_ns: msg.host_time_ns, seq, source: msg.source, bytes: msg.bytes });
        }
        if let Some(edge) = &self.args.out.raw {
            let _ = edge.send(Rows(raw)).await;
        }
        if !frames.is_empty() {
            self.args.stage.meters().add("mocap.frames", frames.len() as u64);
            fan_out(&self.args.out.frames, frames).await;
        }
    }

    fn announce(&mut self, info: ServerInfo) {
        self.args.version = info.version();
        self.args.clock_frequency = info.clock_frequency;
        let v = info.version();
        self.args.stage.emit(
            EventKind::Start,
            0,
            format!("mocap server {} speaks NatNet {}.{}", info.name, v.major, v.minor),
        );
    }
}

impl Message<ServerAnnounced> for MocapStage {
    type Reply = ();

    async fn handle(&mut self, msg: ServerAnnounced, _: &mut Context<Self, ()>) {
        self.announce(msg.0);
    }
}

impl Message<Drain> for MocapStage {
    type Reply = ();

    async fn handle(&mut self, _: Drain, _: &mut Context<Self, ()>) {}
}
