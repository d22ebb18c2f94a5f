//! Deformation scenarios: the sensor mesh's vertex positions over time in a limb frame, the
//! limb's rigid motion in the room, and the solids that can hide markers from the cameras.
//!
//! A scenario file (`config/scenarios/*.toml`, format in [`spec`]) names a layout, a
//! deformation model ([`deform`]), the range of motion, the limb's motion and the sensor's
//! placement. Everything random is drawn from the seed, so a seed gives one take exactly.

pub mod deform;
pub mod mount;
pub mod spec;
pub mod stretch;
pub mod tissue;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use stretchcap_sensor::{Layout, SensorMesh, Topology};

use crate::geom::{Capsule, M3, Rigid, V3, axis_angle, mul_m};
use crate::motion::SmoothSignal;
use deform::{Deformation, Extent, Placed};
use mount::{Mount, MountError, Seat};
use spec::{DeformationSpec, LimbSpec, PlacementSpec, ScenarioSpec};
use tissue::Tissue;

/// Why a scenario cannot be built for a layout.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ScenarioError {
    /// The sensor cannot be mounted as the scenario asks.
    #[error("scenario {scenario}: {source}")]
    Mount {
        /// The scenario's name.
        scenario: String,
        /// Why.
        #[source]
        source: MountError,
    },
    /// The deformation needs a sensor on a limb, or on a table.
    #[error("scenario {scenario}: the {kind} deformation needs {needs}, but layout {layout} is {is}")]
    Topology {
        /// The scenario's name.
        scenario: String,
        /// The deformation kind.
        kind: &'static str,
        /// What it needs.
        needs: &'static str,
        /// The layout's name.
        layout: String,
        /// What the layout is.
        is: &'static str,
    },
    /// A number out of its range.
    #[error("scenario {scenario}: {key}: {message}")]
    Value {
        /// The scenario's name.
        scenario: String,
        /// The key.
        key: &'static str,
        /// What is wrong.
        message: String,
    },
}

/// The world at one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    /// Time since the take began, s.
    pub t_s: f64,
    /// Every mesh vertex, limb frame, mm.
    pub vertices: Vec<V3>,
    /// Every vertex's outward normal of the underlying smooth surface, limb frame.
    pub normals: Vec<V3>,
    /// Limb frame → room frame.
    pub limb_to_room: Rigid,
    /// Solids that can block a camera's view, limb frame.
    pub occluders: Vec<Capsule>,
    /// The deformation's driving values (names: [`Scenario::drive_names`]).
    pub drive: Vec<f64>,
}

/// The limb's rigid motion in the room.
#[derive(Clone, Debug, PartialEq)]
struct RigidMotion {
    base: M3,
    center: V3,
    signals: [SmoothSignal; 6],
}

impl RigidMotion {
    fn new(limb: &LimbSpec, on_limb: bool, duration_s: f64, rng: &mut ChaCha8Rng) -> RigidMotion {
        // A limb is held horizontally: its axis (z) along room y, its +x side facing up.
        let base = if on_limb { [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]] } else { crate::geom::IDENTITY };
        let every = limb.mean_interval_s;
        let mut s = |amp: f64| SmoothSignal::new(rng, duration_s, every, -amp, amp, 0.0);
        let roll = limb.roll_deg.to_radians();
        let swing = limb.swing_deg.to_radians();
        let sway = limb.sway_mm;
        RigidMotion { base, center: limb.center_mm, signals: [s(roll), s(swing), s(swing), s(sway), s(sway), s(sway)] }
    }

    fn at(&self, t: f64) -> Rigid {
        let [roll, yaw, pitch, x, y, z] = self.signals.each_ref().map(|s| s.value(t));
        let r = mul_m(
            &axis_angle([0.0, 0.0, 1.0], yaw),
            &mul_m(&axis_angle([1.0, 0.0, 0.0], pitch), &mul_m(&self.base, &axis_angle([0.0, 0.0, 1.0], roll))),
        );
        Rigid { rotation: r, translation: [self.center[0] + x, self.center[1] + y, self.center[2] + z] }
    }
}

/// A scenario bound to a layout and a seed.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The scenario file it came from.
    pub spec: ScenarioSpec,
    /// The sensor mesh that deforms.
    pub mesh: SensorMesh,
    /// For each layout marker, its mesh vertex (the marker cell's center).
    pub marker_vertices: Vec<u32>,
    /// The three frame markers, as indices into `marker_vertices`.
    pub frame_markers: [usize; 3],
    /// The length of the take, s.
    pub duration_s: f64,
    seats: Vec<Seat>,
    extent: Extent,
    deformation: Deformation,
    rigid: RigidMotion,
    slide: Option<Slide>,
    tissue: Option<Tissue>,
}

/// The sheet sliding on the skin: a share that follows the motion and a slow wander.
#[derive(Clone, Debug, PartialEq)]
struct Slide {
    /// mm along the limb and around it at full activity.
    follow: [f64; 2],
    /// The wander along and around, mm.
    wander: [SmoothSignal; 2],
}

impl Slide {
    /// `slide_mm` split between following the motion (70 %) and wandering (30 %); the
    /// direction it follows in is the donning's (drawn from `donning_rng`).
    fn new(slide_mm: f64, duration_s: f64, donning_rng: &mut ChaCha8Rng, rng: &mut ChaCha8Rng) -> Option<Slide> {
        if !(slide_mm > 0.0 && slide_mm.is_finite()) {
            return None;
        }
        let angle = donning_rng.random_range(0.0..std::f64::consts::TAU);
        let follow = [0.7 * slide_mm * angle.cos(), 0.7 * slide_mm * angle.sin()];
        let w = 0.3 * slide_mm;
        let wander = [(); 2].map(|_| SmoothSignal::new(rng, duration_s, 8.0, -w, w, 0.0));
        Some(Slide { follow, wander })
    }

    /// How far the sheet has slid at `t` when the motion's activity is `a`: (along, around), mm.
    fn at(&self, t: f64, a: f64) -> (f64, f64) {
        (self.follow[0] * a + self.wander[0].value(t), self.follow[1] * a + self.wander[1].value(t))
    }
}

/// The placement of donning `placement.donning`: the written one for 0, else drawn around
/// it from the donning's own seed, so every take of one donning shares it.
pub fn donned(placement: &PlacementSpec) -> PlacementSpec {
    if placement.donning == 0 {
        return placement.clone();
    }
    let mut rng = donning_rng(placement.donning);
    let mut g = || rng.sample::<f64, _>(StandardNormal);
    PlacementSpec {
        rotate_deg: placement.rotate_deg + placement.donning_rotate_deg * g(),
        shift_mm: [placement.shift_mm[0] + placement.donning_shift_mm * g(), placement.shift_mm[1]],
        prestretch: placement.prestretch + placement.donning_prestretch * g(),
        ..placement.clone()
    }
}

fn donning_rng(donning: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(donning ^ 0x646f_6e6e_696e_6721);
    rng.set_stream(7);
    rng
}

fn kind_name(d: &DeformationSpec) -> &'static str {
    match d {
        DeformationSpec::Inflate { .. } => "inflate",
        DeformationSpec::Bend { .. } => "bend",
        DeformationSpec::Twist { .. } => "twist",
        DeformationSpec::Bulge { .. } => "bulge",
        DeformationSpec::Poke { .. } => "poke",
        DeformationSpec::Strings { .. } => "strings",
    }
}

impl Scenario {
    /// Binds `spec` to `layout` (meshed as `mesh`) for a take of `duration_s` from `seed`.
    pub fn new(
        spec: ScenarioSpec,
        layout: &Layout,
        mesh: SensorMesh,
        seed: u64,
        duration_s: f64,
    ) -> Result<Scenario, ScenarioError> {
        let name = spec.name.clone();
        let value = |key: &'static str, message: String| ScenarioError::Value { scenario: name.clone(), key, message };
        if !(duration_s > 0.0 && duration_s.is_finite()) {
            return Err(value("duration_s", format!("must be a positive number of seconds, got {duration_s}")));
        }
        let r = spec.motion.range;
        if !(0.0..=1.0).contains(&r[0]) || !(0.0..=1.0).contains(&r[1]) || r[0] > r[1] {
            return Err(value("motion.range", format!("must be [lo, hi] with 0 ≤ lo ≤ hi ≤ 1, got {r:?}")));
        }
        if spec.motion.mean_interval_s.is_nan() || spec.motion.mean_interval_s <= 0.0 {
            return Err(value("motion.mean_interval_s", "must be positive".into()));
        }
        let placement = donned(&spec.placement);
        let mount = Mount::new(layout, &spec.limb, &placement)
            .map_err(|source| ScenarioError::Mount { scenario: name.clone(), source })?;
        let on_limb = mount.radius.is_some();
        let needs_limb = !matches!(spec.deformation, DeformationSpec::Poke { .. } | DeformationSpec::Strings { .. });
        if needs_limb != on_limb {
            let is = match layout.topology {
                Topology::Cylinder { .. } => "a cylinder",
                Topology::Flat | Topology::Wrapped { .. } if on_limb => "wrapped around a limb",
                Topology::Flat | Topology::Wrapped { .. } => "a flat sheet on a table (set limb.radius_mm to wrap it)",
            };
            return Err(ScenarioError::Topology {
                scenario: name,
                kind: kind_name(&spec.deformation),
                needs: if needs_limb { "a sensor on a limb" } else { "a flat sensor on a table" },
                layout: layout.name.clone(),
                is,
            });
        }
        let seats: Vec<Seat> = mesh.flat.iter().map(|p| mount.seat(*p)).collect();
        let extent = extent_of(&seats, &mount, layout, &spec.deformation);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(1);
        let deformation = Deformation::new(&spec.deformation, &spec.motion, &extent, duration_s, &mut rng);
        rng.set_stream(2);
        let rigid = RigidMotion::new(&spec.limb, on_limb, duration_s, &mut rng);
        rng.set_stream(8);
        let mut sliding = donning_rng(placement.donning);
        let slide = if on_limb { Slide::new(placement.slide_mm, duration_s, &mut sliding, &mut rng) } else { None };
        // Its own generator, so that the tissue's motion does not depend on what drew before.
        let mut moving = ChaCha8Rng::seed_from_u64(seed);
        moving.set_stream(9);
        let tissue = if on_limb {
            Tissue::new(&spec.tissue, &spec.name, extent.z_max - extent.z_min, duration_s, &mut moving)
        } else {
            None
        };
        let marker_vertices = layout.markers.iter().map(|&c| mesh.cell_center[c]).collect();
        Ok(Scenario {
            spec,
            mesh,
            marker_vertices,
            frame_markers: layout.frame_marker_indices(),
            duration_s,
            seats,
            extent,
            deformation,
            rigid,
            slide,
            tissue,
        })
    }

    /// The names of [`Pose::drive`]'s values.
    pub fn drive_names(&self) -> Vec<String> {
        self.deformation.drive_names()
    }

    /// The world at `t_s` seconds into the take.
    pub fn pose(&self, t_s: f64) -> Pose {
        let (along, around) = self.slide_mm(t_s);
        let tissue = self.tissue.as_ref().map(|tissue| tissue.at(t_s));
        let skin: Vec<Seat> = self
            .seats
            .iter()
            .map(|s| {
                let slid = s.slid(along, around);
                tissue.as_ref().map_or(slid, |tissue| tissue.moved(&slid))
            })
            .collect();
        let placed: Vec<Placed> = self.deformation.apply(&skin, &self.extent, t_s);
        Pose {
            t_s,
            vertices: placed.iter().map(|p| p.position).collect(),
            normals: placed.iter().map(|p| p.normal).collect(),
            limb_to_room: self.rigid.at(t_s),
            occluders: self.deformation.occluders(&self.extent, t_s),
            drive: self.deformation.drive(t_s),
        }
    }

    /// How far the sheet has slid on the skin at `t_s`: (along the limb, around it), mm.
    pub fn slide_mm(&self, t_s: f64) -> (f64, f64) {
        self.slide.as_ref().map_or((0.0, 0.0), |s| s.at(t_s, self.deformation.activity(t_s)))
    }

    /// How far the tissue has moved the skin under each vertex's seat at `t_s` (after the
    /// sheet's sliding): (out, around, along), mm; zeros when the tissue is still.
    pub fn tissue_mm(&self, t_s: f64) -> Vec<[f64; 3]> {
        let (along, around) = self.slide_mm(t_s);
        let tissue = self.tissue.as_ref().map(|tissue| tissue.at(t_s));
        self.seats
            .iter()
            .map(|s| tissue.as_ref().map_or([0.0; 3], |tissue| tissue.displacement(&s.slid(along, around))))
            .collect()
    }

    /// The vertices at the undeformed seat (the sensor put on, nothing moved), limb frame.
    pub fn seated(&self) -> Vec<V3> {
        self.seats.iter().map(Seat::position).collect()
    }
}

fn extent_of(seats: &[Seat], mount: &Mount, layout: &Layout, d: &DeformationSpec) -> Extent {
    let mut z = [f64::INFINITY, f64::NEG_INFINITY];
    let mut x = [f64::INFINITY, f64::NEG_INFINITY];
    for s in seats {
        let (a, b) = match *s {
            Seat::Limb { z, .. } => (0.0, z),
            Seat::Table { x, y } => (x, y),
        };
        x = [x[0].min(a), x[1].max(a)];
        z = [z[0].min(b), z[1].max(b)];
    }
    let clip_points = match d {
        DeformationSpec::Strings { clips, .. } => spread_along(&layout.outline, *clips)
            .into_iter()
            .map(|p| match mount.seat(p) {
                Seat::Table { x, y } => [x, y],
                Seat::Limb { theta, z, .. } => [theta, z],
            })
            .collect(),
        _ => vec![],
    };
    Extent { radius: mount.radius, z_min: z[0], z_max: z[1], x_range: x, clip_points }
}

/// `n` points spread evenly by arc length along a closed ring, the first half a step in.
fn spread_along(ring: &[[f64; 2]], n: usize) -> Vec<[f64; 2]> {
    let edges: Vec<([f64; 2], [f64; 2])> = ring.windows(2).map(|w| (w[0], w[1])).collect();
    let total: f64 = edges.iter().map(|(a, b)| (b[0] - a[0]).hypot(b[1] - a[1])).sum();
    if n == 0 || total <= 0.0 {
        return vec![];
    }
    (0..n)
        .filter_map(|k| {
            let mut at = total * (k as f64 + 0.5) / n as f64;
            for (a, b) in &edges {
                let len = (b[0] - a[0]).hypot(b[1] - a[1]);
                if at <= len && len > 0.0 {
                    let u = at / len;
                    return Some([a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])]);
                }
                at -= len;
            }
            None
        })
        .collect()
}
