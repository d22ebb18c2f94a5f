//! The whole simulated capture world in one deterministic event stream: the deforming
//! sensor, its board on a serial line, and the mocap system on the network, with faults.
//!
//! [`World::next_event`] yields what a host would receive, in arrival order (serial chunks,
//! NatNet packets), interleaved with the truth behind it (mocap frames, completed rounds,
//! faults). Emitters send the first kind; the simulator's recorder stores both.

use std::collections::{BTreeMap, VecDeque};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stretchcap_protocol::board::FrameKind;
use stretchcap_protocol::natnet::{self, NatNetVersion};
use stretchcap_sensor::Layout;

use crate::board::{BoardEmulator, BoardParams, Emitted};
use crate::device_clock::DeviceClock;
use crate::faults::{ByteFaults, FaultInjector, FaultLog};
use crate::geom::V3;
use crate::mocap::{MocapEmulator, MocapSample};
use crate::scenario::{Pose, Scenario};
use crate::sensor_physics::SensorPhysics;

/// Faults to inject, each off by default.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FaultPlan {
    /// Byte corruption and drops on the serial line.
    pub bytes: ByteFaults,
    /// Board resets, s into the take.
    pub resets_s: Vec<f64>,
    /// Serial link outages `[from, to]`, s: bytes sent meanwhile are lost.
    pub disconnects_s: Vec<[f64; 2]>,
    /// Probability that a NatNet packet is lost.
    pub udp_loss: f64,
    /// Probability that a NatNet packet arrives twice.
    pub udp_duplicate: f64,
    /// Probability that a NatNet packet arrives after the next one.
    pub udp_reorder: f64,
}

/// What kind of fault happened.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultKind {
    /// The board reset (its counters restart).
    BoardReset,
    /// The serial link went down.
    LinkDown,
    /// The serial link came back.
    LinkUp,
    /// A NatNet packet was lost.
    UdpLost,
    /// A NatNet packet was delivered twice.
    UdpDuplicated,
    /// A NatNet packet was delayed past the next one.
    UdpReordered,
}

/// A completed board round and the truth during it.
#[derive(Clone, Debug, PartialEq)]
pub struct RoundTruth {
    /// Boot epoch of the board (0 at the start, +1 per reset).
    pub epoch: u32,
    /// The board's round counter.
    pub round: u32,
    /// Host time of the round's first reading, ns.
    pub start_ns: u64,
    /// Host time of the round's last frame, ns.
    pub end_ns: u64,
    /// Host time of the pose the truth is taken at: the round's middle, ns.
    pub mid_ns: u64,
    /// Eq.-7 model capacitance of each cell at `mid_ns`, pF.
    pub model_pf: Vec<f64>,
    /// What the electrodes presented (bias and spikes included) at `mid_ns`, pF.
    pub seen_pf: Vec<f64>,
    /// Mesh vertices at `mid_ns`, limb frame, mm.
    pub vertices: Vec<V3>,
    /// The deformation's driving values at `mid_ns`.
    pub drive: Vec<f64>,
}

/// One mocap frame's truth: the sample and the pose behind it.
#[derive(Clone, Debug, PartialEq)]
pub struct MocapTruth {
    /// The sample (observations with their true markers).
    pub sample: MocapSample,
    /// Limb → room at the exposure.
    pub limb_to_room: crate::geom::Rigid,
    /// Every layout marker's true position, limb frame, mm.
    pub markers_local: Vec<V3>,
    /// The deformation's driving values.
    pub drive: Vec<f64>,
}

/// One thing that happened.
#[derive(Clone, Debug, PartialEq)]
pub enum WorldEvent {
    /// Bytes reach the host on the serial line (after byte faults).
    Serial {
        /// Arrival, host ns.
        host_time_ns: u64,
        /// The bytes.
        bytes: Vec<u8>,
        /// The frame they encode, with its truth.
        emitted: Emitted,
    },
    /// A NatNet packet reaches the host.
    Natnet {
        /// Arrival, host ns.
        host_time_ns: u64,
        /// The datagram.
        bytes: Vec<u8>,
        /// The mocap frame it carries.
        frame_number: u64,
    },
    /// The truth of a mocap frame, at its exposure.
    Mocap(Box<MocapTruth>),
    /// A board round completed.
    Round(Box<RoundTruth>),
    /// A fault was injected.
    Fault {
        /// When, host ns.
        host_time_ns: u64,
        /// What.
        kind: FaultKind,
    },
}

impl WorldEvent {
    /// When it happened, host ns.
    pub fn host_time_ns(&self) -> u64 {
        match self {
            WorldEvent::Serial { host_time_ns, .. }
            | WorldEvent::Natnet { host_time_ns, .. }
            | WorldEvent::Fault { host_time_ns, .. } => *host_time_ns,
            WorldEvent::Mocap(m) => m.sample.exposure_ns,
            WorldEvent::Round(r) => r.end_ns,
        }
    }
}

/// Settings of a world beyond its scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldParams {
    /// The board.
    pub board: BoardParams,
    /// Faults.
    pub faults: FaultPlan,
    /// The NatNet version the mocap server speaks.
    pub natnet: NatNetVersion,
    /// Host time at which the take begins, ns.
    pub start_ns: u64,
}

impl Default for WorldParams {
    fn default() -> Self {
        WorldParams {
            board: BoardParams::default(),
            faults: FaultPlan::default(),
            natnet: NatNetVersion { major: 4, minor: 1 },
            start_ns: 0,
        }
    }
}

struct Snapshot {
    t_ns: u64,
    ratios: Vec<f64>,
    vertices: Vec<V3>,
    drive: Vec<f64>,
}

/// The simulated world.
pub struct World {
    scenario: Scenario,
    physics: SensorPhysics,
    board: BoardEmulator,
    mocap: MocapEmulator,
    params: WorldParams,
    injector: FaultInjector,
    rng: ChaCha8Rng,
    end_ns: u64,
    epoch: u32,
    resets: VecDeque<u64>,
    history: VecDeque<Snapshot>,
    round_start_ns: Option<u64>,
    link_up: bool,
    pending: BTreeMap<(u64, u64), WorldEvent>,
    seq: u64,
    rest_areas: Vec<f64>,
}

impl World {
    /// A world for `scenario` on `layout`, randomness from `seed`.
    pub fn new(scenario: Scenario, layout: &Layout, params: WorldParams, seed: u64) -> World {
        let physics = SensorPhysics::new(layout, &scenario.spec.sensor, scenario.duration_s, seed);
        let start = params.start_ns;
        let board = BoardEmulator::new(layout, params.board, start, seed ^ 0x0b0a_4d00);
        let mocap = MocapEmulator::new(&scenario.spec.mocap, &scenario.mesh, &scenario.marker_vertices, start, seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(5);
        let to_ns = |s: f64| start + (s.max(0.0) * 1e9) as u64;
        let mut resets: Vec<u64> = params.faults.resets_s.iter().map(|&s| to_ns(s)).collect();
        resets.sort_unstable();
        let rest_areas = scenario.mesh.areas_3d(&scenario.mesh.rest);
        World {
            end_ns: to_ns(scenario.duration_s),
            injector: FaultInjector::new(params.faults.bytes, seed ^ 0xfa17),
            physics,
            board,
            mocap,
            scenario,
            params,
            rng,
            epoch: 0,
            resets: resets.into(),
            history: VecDeque::new(),
            round_start_ns: None,
            link_up: true,
            pending: BTreeMap::new(),
            seq: 0,
            rest_areas,
        }
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The sensor physics (rest capacitances, spikes).
    pub fn physics(&self) -> &SensorPhysics {
        &self.physics
    }

    /// The board's clock.
    pub fn board_clock(&self) -> DeviceClock {
        self.params.board.clock
    }

    /// The mocap system's clock.
    pub fn mocap_clock(&self) -> DeviceClock {
        self.mocap.clock()
    }

    /// The world's settings.
    pub fn params(&self) -> &WorldParams {
        &self.params
    }

    /// Byte faults injected so far.
    pub fn byte_faults(&self) -> FaultLog {
        self.injector.log()
    }

    /// The mocap system's track stretches so far.
    pub fn track_segments(&self) -> &[crate::mocap::TrackSegment] {
        self.mocap.segments()
    }

    /// Host time at which the take ends, ns.
    pub fn end_ns(&self) -> u64 {
        self.end_ns
    }

    fn push(&mut self, event: WorldEvent) {
        self.pending.insert((event.host_time_ns(), self.seq), event);
        self.seq += 1;
    }

    fn t_s(&self, ns: u64) -> f64 {
        ns.saturating_sub(self.params.start_ns) as f64 * 1e-9
    }

    fn ratios(&self, pose: &Pose) -> Vec<f64> {
        self.scenario.mesh.cell_capacitance_ratios_from(&self.rest_areas, &pose.vertices)
    }

    fn snapshot_at(&self, ns: u64) -> Option<&Snapshot> {
        self.history.iter().min_by_key(|s| s.t_ns.abs_diff(ns))
    }

    fn mocap_step(&mut self) {
        let exposure = self.mocap.next_exposure_ns();
        let pose = self.scenario.pose(self.t_s(exposure));
        let ratios = self.ratios(&pose);
        let sample = self.mocap.step(&pose);
        let bytes = natnet::encode_frame(&sample.frame, self.params.natnet);
        let f = &self.params.faults;
        let (lost, dup, late) = (
            self.rng.random_bool(f.udp_loss.clamp(0.0, 1.0)),
            self.rng.random_bool(f.udp_duplicate.clamp(0.0, 1.0)),
            self.rng.random_bool(f.udp_reorder.clamp(0.0, 1.0)),
        );
        let period_ns = (1e9 / self.scenario.spec.mocap.rate_hz) as u64;
        let arrival = sample.arrival_ns;
        let frame_number = sample.frame_number;
        if lost {
            self.push(WorldEvent::Fault { host_time_ns: arrival, kind: FaultKind::UdpLost });
        } else {
            let at = if late { arrival + period_ns + period_ns / 2 } else { arrival };
            if late {
                self.push(WorldEvent::Fault { host_time_ns: arrival, kind: FaultKind::UdpReordered });
            }
            if dup {
                self.push(WorldEvent::Fault { host_time_ns: at, kind: FaultKind::UdpDuplicated });
                self.push(WorldEvent::Natnet { host_time_ns: at + 50_000, bytes: bytes.clone(), frame_number });
            }
            self.push(WorldEvent::Natnet { host_time_ns: at, bytes, frame_number });
        }
        let markers_local = self.mocap.markers_local(&pose).into_iter().map(|(p, _)| p).collect();
        self.history.push_back(Snapshot { t_ns: exposure, ratios, vertices: pose.vertices, drive: pose.drive.clone() });
        while self.history.front().is_some_and(|s| s.t_ns + 1_000_000_000 < exposure) {
            self.history.pop_front();
        }
        self.push(WorldEvent::Mocap(Box::new(MocapTruth {
            sample,
            limb_to_room: pose.limb_to_room,
            markers_local,
            drive: pose.drive,
        })));
    }

    fn board_step(&mut self) {
        let now = self.board.now_ns();
        if self.resets.front().is_some_and(|&r| r <= now) {
            self.resets.pop_front();
            self.board.reset();
            self.epoch += 1;
            self.round_start_ns = None;
            self.push(WorldEvent::Fault { host_time_ns: now, kind: FaultKind::BoardReset });
        }
        let t = self.t_s(now);
        let ratios = match self.history.back() {
            Some(s) => s.ratios.clone(),
            None => vec![1.0; self.physics.rest_pf().len()],
        };
        let seen = self.physics.seen_pf(&ratios, t);
        let (_, step) = self.board.position();
        let emitted = self.board.next(&seen);
        if emitted.frame.kind == FrameKind::Reading && step == 0 {
            self.round_start_ns = Some(now);
        }
        let end = emitted.host_time_ns;
        let round_done = match emitted.frame.kind {
            FrameKind::Parasitic => true,
            FrameKind::Reading => !self.params.board.parasitic_reading && step + 1 == self.board.steps_per_round(),
            FrameKind::Boot => false,
        };
        let (round, kind) = (emitted.frame.round, emitted.frame.kind);
        let up = !self.params.faults.disconnects_s.iter().any(|d| (d[0]..d[1]).contains(&self.t_s(end)));
        if up != self.link_up {
            self.link_up = up;
            let kind = if up { FaultKind::LinkUp } else { FaultKind::LinkDown };
            self.push(WorldEvent::Fault { host_time_ns: end, kind });
        }
        if up {
            let bytes = self.injector.apply(&emitted.frame.encode());
            self.push(WorldEvent::Serial { host_time_ns: end, bytes, emitted });
        }
        if round_done
            && kind != FrameKind::Boot
            && let Some(start) = self.round_start_ns.take()
        {
            {
                let mid = start + (end - start) / 2;
                if let Some(s) = self.snapshot_at(mid) {
                    let truth = RoundTruth {
                        epoch: self.epoch,
                        round,
                        start_ns: start,
                        end_ns: end,
                        mid_ns: mid,
                        model_pf: self.physics.model_pf(&s.ratios),
                        seen_pf: self.physics.seen_pf(&s.ratios, self.t_s(s.t_ns)),
                        vertices: s.vertices.clone(),
                        drive: s.drive.clone(),
                    };
                    self.push(WorldEvent::Round(Box::new(truth)));
                }
            }
        }
    }

    /// The next event in host-time order, or `None` once the take is over.
    pub fn next_event(&mut self) -> Option<WorldEvent> {
        loop {
            let board_at = self.board.now_ns();
            let mocap_at = self.mocap.next_exposure_ns();
            let frontier = board_at.min(mocap_at);
            let done = frontier >= self.end_ns;
            if let Some(entry) = self.pending.first_entry()
                && (entry.key().0 <= frontier || done)
            {
                return Some(entry.remove());
            }
            if done {
                return None;
            }
            // The mocap goes first at a tie so the board reads the newest shape.
            if mocap_at <= board_at {
                self.mocap_step();
            } else {
                self.board_step();
            }
        }
    }
}

impl Iterator for World {
    type Item = WorldEvent;

    fn next(&mut self) -> Option<WorldEvent> {
        self.next_event()
    }
}
