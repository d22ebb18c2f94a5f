//! The optical mocap system, emulated: cameras around the room reconstruct the sensor's
//! markers when enough of them see a marker (facing them, not hidden by the limb), plus
//! random dropouts; every re-appearance starts a new track id, as OptiTrack's unlabeled
//! markers do; ghost markers and track swaps come on top. Frames come out as NatNet
//! frame-of-data, positions in metres, stamped by the mocap system's own clock.
//!
//! The default rig: 8 cameras on a 2.5 m ring at 2.4 m height, as a small lab mounts them on
//! a truss, all aimed at the capture volume around (0, 0, 1 m): a marker facing the floor is
//! seen by none of them.

use std::f64::consts::TAU;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Exp, StandardNormal};
use stretchcap_protocol::natnet::{self, FrameOfData, LabeledMarker};
use stretchcap_sensor::SensorMesh;

use crate::device_clock::DeviceClock;
use crate::geom::{V3, add, cross, dot, norm, normalize, scale, sub};
use crate::scenario::Pose;
use crate::scenario::spec::MocapSpec;

/// The tick rate of the emulated host-tick stamps, announced in SERVERINFO.
pub const CLOCK_FREQUENCY_HZ: u64 = natnet::DEFAULT_CLOCK_FREQUENCY_HZ;

/// Time from the cameras' mid-exposure to the server's transmit of the frame, ns (camera
/// readout 1.5 ms, then reconstruction).
pub const PROCESSING_NS: u64 = 3_000_000;

/// A stretch of frames during which one track id followed one physical marker (or a ghost).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TrackSegment {
    /// The track id the system reported.
    pub track_id: i32,
    /// The physical marker (index into the layout's markers), or `None` for a ghost.
    pub marker: Option<usize>,
    /// First frame of the stretch.
    pub first_frame: u64,
    /// Last frame of the stretch (inclusive).
    pub last_frame: u64,
}

/// One reconstructed marker in a frame, with its truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observed {
    /// Track id.
    pub track_id: i32,
    /// Reported position, room frame, mm (noise included).
    pub position_mm: V3,
    /// The physical marker it is, or `None` for a ghost.
    pub marker: Option<usize>,
}

/// One mocap frame and its truth.
#[derive(Clone, Debug, PartialEq)]
pub struct MocapSample {
    /// Frame number (from 0).
    pub frame_number: u64,
    /// Host time of the mid-exposure, ns.
    pub exposure_ns: u64,
    /// Host time at which the frame's packet reaches the host, ns.
    pub arrival_ns: u64,
    /// The markers reconstructed.
    pub observed: Vec<Observed>,
    /// The frame as NatNet sends it.
    pub frame: FrameOfData,
}

#[derive(Clone, Debug, PartialEq)]
struct MarkerState {
    segment: Option<usize>,
    dropout_until: f64,
    next_dropout: f64,
}

#[derive(Clone, Debug, PartialEq)]
struct Ghost {
    segment: usize,
    until: f64,
    position: V3,
}

/// The mocap system.
#[derive(Clone, Debug)]
pub struct MocapEmulator {
    spec: MocapSpec,
    cameras: Vec<V3>,
    clock: DeviceClock,
    rng: ChaCha8Rng,
    start_ns: u64,
    frame: u64,
    marker_vertices: Vec<u32>,
    vertex_triangles: Vec<Vec<[u32; 3]>>,
    markers: Vec<MarkerState>,
    ghosts: Vec<Ghost>,
    segments: Vec<TrackSegment>,
    next_track: i32,
    next_ghost_s: f64,
    next_swap_s: f64,
}

/// The default camera rig, room frame, mm: the paper's 8 cameras, four high on the truss
/// (2.4 m) and four low on tripods (0.4 m), interleaved on a 2.5 m ring, so that a limb's
/// markers are seen from above and from below.
pub fn default_cameras() -> Vec<V3> {
    let ring = |n: usize, height: f64, phase: f64| {
        (0..n).map(move |k| {
            let a = phase + TAU * k as f64 / n as f64;
            [2500.0 * a.cos(), 2500.0 * a.sin(), height]
        })
    };
    ring(4, 2400.0, TAU / 16.0).chain(ring(4, 400.0, TAU / 16.0 + TAU / 8.0)).collect()
}

fn exp_sample(rng: &mut ChaCha8Rng, mean: f64) -> f64 {
    match Exp::new(1.0 / mean) {
        Ok(d) if mean > 0.0 && mean.is_finite() => d.sample(rng),
        _ => f64::INFINITY,
    }
}

impl MocapEmulator {
    /// A mocap system tracking `marker_vertices` of `mesh`, its first exposure at host time
    /// `start_ns`, randomness from `seed`.
    pub fn new(spec: &MocapSpec, mesh: &SensorMesh, marker_vertices: &[u32], start_ns: u64, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(4);
        let vertex_triangles = marker_vertices
            .iter()
            .map(|&v| mesh.triangles.iter().filter(|t| t.contains(&v)).copied().collect())
            .collect();
        let per_marker = if spec.dropouts_per_min > 0.0 { 60.0 / spec.dropouts_per_min } else { f64::INFINITY };
        let markers = marker_vertices
            .iter()
            .map(|_| MarkerState { segment: None, dropout_until: 0.0, next_dropout: exp_sample(&mut rng, per_marker) })
            .collect();
        let ghost_gap = if spec.ghosts_per_s > 0.0 { 1.0 / spec.ghosts_per_s } else { f64::INFINITY };
        let swap_gap = if spec.swaps_per_min > 0.0 { 60.0 / spec.swaps_per_min } else { f64::INFINITY };
        let next_ghost_s = exp_sample(&mut rng, ghost_gap);
        let next_swap_s = exp_sample(&mut rng, swap_gap);
        MocapEmulator {
            spec: spec.clone(),
            cameras: default_cameras(),
            clock: DeviceClock { offset_us: spec.clock_offset_s * 1e6, drift_ppm: spec.clock_drift_ppm },
            rng,
            start_ns,
            frame: 0,
            marker_vertices: marker_vertices.to_vec(),
            vertex_triangles,
            markers,
            ghosts: vec![],
            segments: vec![],
            next_track: 1,
            next_ghost_s,
            next_swap_s,
        }
    }

    /// The mocap system's clock.
    pub fn clock(&self) -> DeviceClock {
        self.clock
    }

    /// Host time of the next frame's mid-exposure, ns.
    pub fn next_exposure_ns(&self) -> u64 {
        self.start_ns + (self.frame as f64 * 1e9 / self.spec.rate_hz).round() as u64
    }

    /// Every track stretch so far (the open ones end at the latest frame).
    pub fn segments(&self) -> &[TrackSegment] {
        &self.segments
    }

    /// How many distinct track ids were handed out.
    pub fn tracks_issued(&self) -> usize {
        (self.next_track - 1) as usize
    }

    fn open(&mut self, marker: Option<usize>) -> usize {
        let track_id = self.next_track;
        self.next_track += 1;
        self.segments.push(TrackSegment { track_id, marker, first_frame: self.frame, last_frame: self.frame });
        self.segments.len() - 1
    }

    /// Every marker's centre and facing in the limb frame at `pose`: the facing is the
    /// deformed mesh's normal around the marker's vertex (folds included), and the centre
    /// sits [`MocapSpec::marker_height_mm`] out along it, as a sphere on its base does.
    pub fn markers_local(&self, pose: &Pose) -> Vec<(V3, V3)> {
        self.marker_vertices
            .iter()
            .zip(&self.vertex_triangles)
            .map(|(&v, triangles)| {
                let p = pose.vertices[v as usize];
                let n = normalize(triangles.iter().fold([0.0; 3], |acc, tri| {
                    let [a, b, c] = tri.map(|k| pose.vertices[k as usize]);
                    add(acc, cross(sub(b, a), sub(c, a)))
                }));
                let n = if norm(n) > 0.0 { n } else { pose.normals[v as usize] };
                (add(p, scale(n, self.spec.marker_height_mm)), n)
            })
            .collect()
    }

    /// Whether enough cameras see a marker at `p` (room) facing `n`, past `blockers`.
    fn seen(&self, p: V3, n: V3, blockers: &[crate::geom::Capsule]) -> bool {
        let cos_max = self.spec.max_view_deg.to_radians().cos();
        let lifted = add(p, scale(n, 3.0));
        let cams = self
            .cameras
            .iter()
            .filter(|c| dot(n, normalize(sub(**c, p))) > cos_max && !blockers.iter().any(|b| b.blocks(lifted, **c)))
            .count();
        cams >= self.spec.min_cameras
    }

    fn noise(&mut self) -> V3 {
        let s = self.spec.noise_mm;
        let mut g = || -> f64 { self.rng.sample(StandardNormal) };
        [s * g(), s * g(), s * g()]
    }

    /// The frame exposed at [`MocapEmulator::next_exposure_ns`], with the world in `pose`.
    pub fn step(&mut self, pose: &Pose) -> MocapSample {
        let exposure_ns = self.next_exposure_ns();
        let t = pose.t_s;
        let rt = pose.limb_to_room;
        let blockers: Vec<_> = pose.occluders.iter().map(|c| c.transformed(&rt)).collect();
        let room: Vec<(V3, V3)> =
            self.markers_local(pose).into_iter().map(|(p, n)| (rt.apply(p), rt.rotate(n))).collect();
        for (i, &(p, n)) in room.iter().enumerate() {
            if t >= self.markers[i].next_dropout {
                let length = exp_sample(&mut self.rng, self.spec.dropout_s);
                let gap = exp_sample(&mut self.rng, 60.0 / self.spec.dropouts_per_min.max(1e-12));
                let m = &mut self.markers[i];
                m.dropout_until = t + length;
                m.next_dropout = t + length + gap;
            }
            let visible = t >= self.markers[i].dropout_until && self.seen(p, n, &blockers);
            match (visible, self.markers[i].segment) {
                (true, Some(s)) => self.segments[s].last_frame = self.frame,
                (true, None) => self.markers[i].segment = Some(self.open(Some(i))),
                (false, _) => self.markers[i].segment = None,
            }
        }
        if t >= self.next_swap_s {
            self.swap_closest(&room);
            self.next_swap_s = t + exp_sample(&mut self.rng, 60.0 / self.spec.swaps_per_min.max(1e-12));
        }
        self.ghosts.retain(|g| g.until > t);
        for g in &self.ghosts {
            self.segments[g.segment].last_frame = self.frame;
        }
        while t >= self.next_ghost_s {
            self.spawn_ghost(&room, rt.translation, t);
            self.next_ghost_s += exp_sample(&mut self.rng, 1.0 / self.spec.ghosts_per_s.max(1e-12));
        }
        let mut observed = Vec::new();
        for (i, &(p, _)) in room.iter().enumerate() {
            if let Some(s) = self.markers[i].segment {
                let e = self.noise();
                observed.push(Observed {
                    track_id: self.segments[s].track_id,
                    position_mm: add(p, e),
                    marker: self.segments[s].marker,
                });
            }
        }
        for k in 0..self.ghosts.len() {
            let e = self.noise();
            let g = &self.ghosts[k];
            observed.push(Observed {
                track_id: self.segments[g.segment].track_id,
                position_mm: add(g.position, e),
                marker: None,
            });
        }
        observed.sort_by_key(|o| o.track_id);
        let latency = self.spec.latency_ms * 1e6 * self.rng.random_range(0.75..1.25);
        let sample = MocapSample {
            frame_number: self.frame,
            exposure_ns,
            arrival_ns: exposure_ns + PROCESSING_NS + latency.max(0.0) as u64,
            frame: self.frame_of_data(exposure_ns, &observed),
            observed,
        };
        self.frame += 1;
        sample
    }

    /// Two visible markers close together trade track ids, as a mislabel does.
    fn swap_closest(&mut self, room: &[(V3, V3)]) {
        let visible: Vec<usize> = (0..self.markers.len()).filter(|&i| self.markers[i].segment.is_some()).collect();
        let mut best: Option<(f64, usize, usize)> = None;
        for (k, &i) in visible.iter().enumerate() {
            for &j in &visible[k + 1..] {
                let d = norm(sub(room[i].0, room[j].0));
                if best.is_none_or(|b| d < b.0) {
                    best = Some((d, i, j));
                }
            }
        }
        let Some((d, i, j)) = best else { return };
        if d > 60.0 {
            return;
        }
        let (Some(si), Some(sj)) = (self.markers[i].segment, self.markers[j].segment) else { return };
        if self.segments[si].first_frame == self.frame || self.segments[sj].first_frame == self.frame {
            return;
        }
        let (ti, tj) = (self.segments[si].track_id, self.segments[sj].track_id);
        for (m, track, seg) in [(i, tj, sj), (j, ti, si)] {
            // The old stretch ended last frame; the swapped id continues on the other marker.
            self.segments[seg].last_frame = self.frame - 1;
            self.segments.push(TrackSegment {
                track_id: track,
                marker: Some(m),
                first_frame: self.frame,
                last_frame: self.frame,
            });
            self.markers[m].segment = Some(self.segments.len() - 1);
        }
    }

    fn spawn_ghost(&mut self, room: &[(V3, V3)], limb_origin: V3, t: f64) {
        let life = exp_sample(&mut self.rng, self.spec.ghost_s);
        let visible: Vec<usize> = (0..self.markers.len()).filter(|&i| self.markers[i].segment.is_some()).collect();
        let position = if !visible.is_empty() && self.rng.random_bool(0.6) {
            // A reflection: a phantom a few centimetres off a real marker.
            let i = visible[self.rng.random_range(0..visible.len())];
            let dir = normalize(self.noise());
            add(room[i].0, scale(dir, self.rng.random_range(15.0..45.0)))
        } else {
            // A stray: something shiny near the subject.
            let r = [0, 1, 2].map(|_| self.rng.random_range(-250.0..250.0));
            add(limb_origin, r)
        };
        let segment = self.open(None);
        self.ghosts.push(Ghost { segment, until: t + life, position });
    }

    fn frame_of_data(&self, exposure_ns: u64, observed: &[Observed]) -> FrameOfData {
        let device_us = self.clock.device_us(exposure_ns);
        let ticks = |ns: u64| (self.clock.device_us(ns) * (CLOCK_FREQUENCY_HZ as f64 / 1e6)).max(0.0) as u64;
        let m = |p: V3| p.map(|v| (v * 1e-3) as f32);
        FrameOfData {
            frame_number: (self.frame & 0x7fff_ffff) as i32,
            unlabeled: observed.iter().map(|o| m(o.position_mm)).collect(),
            labeled_markers: observed
                .iter()
                .map(|o| LabeledMarker {
                    id: o.track_id,
                    position: m(o.position_mm),
                    size: 0.0095,
                    params: natnet::MARKER_UNLABELED,
                    residual: self.spec.noise_mm as f32,
                })
                .collect(),
            timestamp_s: device_us * 1e-6,
            mid_exposure_ticks: ticks(exposure_ns),
            data_received_ticks: ticks(exposure_ns + 1_500_000),
            transmit_ticks: ticks(exposure_ns + PROCESSING_NS),
            ..FrameOfData::default()
        }
    }
}
