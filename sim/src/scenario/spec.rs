//! The scenario file format (`config/scenarios/*.toml`): what deforms, how far, how the limb
//! moves, how the sensor was put on, and how the mocap system and sensor behave.

use serde::{Deserialize, Serialize};

/// A whole scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// Short name (`elbow`).
    pub name: String,
    /// One line for humans.
    #[serde(default)]
    pub description: String,
    /// The sensor layout: a path relative to the scenario file.
    pub layout: String,
    /// Default length of a take, s.
    #[serde(default = "default_duration")]
    pub duration_s: f64,
    /// What deforms the sensor.
    pub deformation: DeformationSpec,
    /// The timing and range of the driving motion.
    #[serde(default)]
    pub motion: MotionSpec,
    /// The limb (or table) the sensor is on, and its rigid motion in the room.
    #[serde(default)]
    pub limb: LimbSpec,
    /// How the sensor was put on for this session.
    #[serde(default)]
    pub placement: PlacementSpec,
    /// The sensor's physics.
    #[serde(default)]
    pub sensor: SensorSpec,
    /// The optical mocap system.
    #[serde(default)]
    pub mocap: MocapSpec,
    /// The tissue under the sheet moving on its own.
    #[serde(default)]
    pub tissue: TissueSpec,
    /// The board that reads the sheet (left out of a manifest when it is the default).
    #[serde(default, skip_serializing_if = "BoardSpec::is_default")]
    pub board: BoardSpec,
}

/// The board that reads the sheet (`[board]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BoardSpec {
    /// Whether the layout's groups (sub-sensors) are timed at once, each by its own NE555
    /// (true), or one after another through one, each after its own settling time.
    pub parallel_groups: bool,
}

impl Default for BoardSpec {
    fn default() -> Self {
        BoardSpec { parallel_groups: true }
    }
}

impl BoardSpec {
    fn is_default(&self) -> bool {
        *self == BoardSpec::default()
    }
}

fn default_duration() -> f64 {
    90.0
}

/// What deforms the sensor. Angles in degrees, lengths in mm; every "range" is the full
/// range of motion, scaled by [`MotionSpec::range`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DeformationSpec {
    /// A balloon inflated and deflated under a cylindrical sensor.
    Inflate {
        /// Largest diameter at the sensor's middle, mm.
        max_diameter_mm: f64,
        /// Length of the bulge profile along the axis (longer: a more uniform tube), mm.
        profile_mm: f64,
    },
    /// A joint bending under a cylindrical sensor (elbow, wrist).
    Bend {
        /// Flexion range (bending toward the limb's +x side), degrees.
        flexion_deg: [f64; 2],
        /// Deviation range (bending toward +y; the wrist's radial/ulnar), degrees.
        #[serde(default)]
        deviation_deg: [f64; 2],
        /// Length of the bending region along the axis, mm.
        region_mm: f64,
        /// Axial position of the joint relative to the sensor's middle, mm.
        #[serde(default)]
        center_mm: f64,
        /// How far toward the inside of the bend the hinge line lies from the limb axis, mm:
        /// the skin outside stretches by `1 + κ(r + h)`, inside it shortens by `1 − κ(r − h)`.
        #[serde(default)]
        hinge_mm: f64,
        /// Height of the skin fold on the inside of the bend at full flexion, mm.
        #[serde(default)]
        fold_mm: f64,
        /// Largest relative radius change of the distal part (fingers splaying), e.g. 0.05.
        #[serde(default)]
        swell: f64,
    },
    /// A forearm twisting (pronation/supination) under a cylindrical sensor.
    Twist {
        /// Largest rotation of the sensor's far end against its near end, degrees (±).
        max_deg: f64,
        /// Cross-section ellipticity of the far end at full supination (radius and ulna side
        /// by side), falling to 0 at full pronation (the bones crossed): radius
        /// `r (1 + e · (1 + s)/2 · cos 2θ)` for twist fraction `s` ∈ [−1, 1]. Without it a
        /// pure twist changes each cell's area by the same amount either way, and no area
        /// sensor can tell pronation from supination.
        #[serde(default)]
        ellipticity: f64,
        /// The wrist under the sheet's distal end (`[deformation.wrist]`): the hand flexing
        /// bends that end, in a plane that turns with the twist. None: the wrist stays
        /// straight.
        #[serde(default)]
        wrist: Option<WristSpec>,
    },
    /// A muscle bulging under a sensor wrapped around the upper arm.
    Bulge {
        /// Largest bulge height, mm.
        max_mm: f64,
        /// Angular half-width of the bulge around the arm, degrees.
        width_deg: f64,
        /// Length of the bulge along the arm, mm.
        length_mm: f64,
        /// The elbow under the sheet's distal end (`[deformation.elbow]`): the arm flexing
        /// bends that end, and the biceps contracts with it. None: the arm stays straight.
        #[serde(default)]
        elbow: Option<ElbowSpec>,
    },
    /// A finger pressing local dents into a flat sensor on foam.
    Poke {
        /// Deepest dent, mm.
        max_depth_mm: f64,
        /// Radius (σ of a Gaussian) of a dent, mm.
        radius_mm: f64,
    },
    /// Clips on strings pulling selected edges of a flat sensor.
    Strings {
        /// How many clips, spread evenly along the outline.
        clips: usize,
        /// Largest pull of a clip, mm.
        max_pull_mm: f64,
        /// How far a clip's pull reaches into the sheet (σ of a Gaussian), mm.
        reach_mm: f64,
    },
}

/// The elbow of an upper-arm scenario (`[deformation.elbow]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElbowSpec {
    /// Flexion range (bending toward the limb's +x side, the biceps' own), degrees.
    pub flexion_deg: [f64; 2],
    /// Length of the bending region along the axis, mm.
    pub region_mm: f64,
    /// Axial position of the joint's middle relative to the sensor's middle, mm. The limb
    /// beyond the joint (larger z) moves; below it stays.
    pub center_mm: f64,
    /// As in `bend`: how far toward the inside of the bend the hinge line lies, mm.
    #[serde(default)]
    pub hinge_mm: f64,
    /// Height of the skin fold on the inside of the bend at full flexion, mm.
    #[serde(default)]
    pub fold_mm: f64,
    /// Share of the bulge's height that follows the flexion (a biceps contracts as the arm
    /// flexes), 0 to 1; the rest moves on the bulge's own signal.
    #[serde(default)]
    pub follow: f64,
}

/// The wrist of a forearm scenario (`[deformation.wrist]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WristSpec {
    /// Flexion range (palmar positive, in the hand's plane, which turns with the twist),
    /// degrees.
    pub flexion_deg: [f64; 2],
    /// Length of the bending region along the axis, mm.
    pub region_mm: f64,
    /// Axial position of the joint's middle relative to the sensor's middle, mm. The limb
    /// beyond it (the hand) moves; the forearm before it stays.
    pub center_mm: f64,
    /// As in `bend`: how far toward the inside of the bend the hinge line lies, mm.
    #[serde(default)]
    pub hinge_mm: f64,
    /// Height of the skin fold on the inside of the bend at full flexion, mm.
    #[serde(default)]
    pub fold_mm: f64,
}

/// Timing and range of the driving motion.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionSpec {
    /// Mean time between the motion's turning points, s.
    pub mean_interval_s: f64,
    /// The part of the full range of motion used, as fractions `[lo, hi]` of it.
    pub range: [f64; 2],
    /// The subject holds the rest pose all take: every driving value stays at its rest
    /// (a calibration's "hold still"); the limb's sway and the tissue still move.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub hold_rest: bool,
    /// The subject comes back to the rest pose now and then and holds it (a long session's
    /// breaks between exercises); `None`: never on purpose.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rest_pauses: Option<RestPauses>,
}

impl Default for MotionSpec {
    fn default() -> Self {
        MotionSpec { mean_interval_s: 2.0, range: [0.0, 1.0], hold_rest: false, rest_pauses: None }
    }
}

/// Pauses at the rest pose during a take.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RestPauses {
    /// Time from the take's start to the first pause, and between pauses' starts, s.
    pub every_s: f64,
    /// How long each pause holds the rest pose, s.
    pub hold_s: f64,
}

impl RestPauses {
    /// The pauses of a take of `duration_s`, `[start, end]` each, s (none for a schedule
    /// that is not positive).
    pub fn schedule(&self, duration_s: f64) -> Vec<[f64; 2]> {
        if !(self.every_s > 0.0 && self.hold_s > 0.0 && self.every_s.is_finite()) {
            return vec![];
        }
        (1..).map(|k| k as f64 * self.every_s).take_while(|&t| t < duration_s).map(|t| [t, t + self.hold_s]).collect()
    }
}

/// The limb or table the sensor is on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimbSpec {
    /// Radius of the limb a flat sensor is wrapped around, mm; `None`: a cylindrical sensor
    /// fits its limb, a flat one lies on a table.
    pub radius_mm: Option<f64>,
    /// Where the limb frame's origin sits in the room, mm (room z is up).
    pub center_mm: [f64; 3],
    /// Largest translation of the limb about its center, mm per axis.
    pub sway_mm: f64,
    /// Largest rotation of the limb about its own axis, degrees (±).
    pub roll_deg: f64,
    /// Largest rotation of the limb's axis (yaw and pitch), degrees (±).
    pub swing_deg: f64,
    /// Mean time between the rigid motion's turning points, s.
    pub mean_interval_s: f64,
}

impl Default for LimbSpec {
    fn default() -> Self {
        LimbSpec {
            radius_mm: None,
            center_mm: [0.0, 0.0, 1000.0],
            sway_mm: 50.0,
            roll_deg: 45.0,
            swing_deg: 15.0,
            mean_interval_s: 3.0,
        }
    }
}

/// How the sensor was put on, and how it moves on the skin during a take.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlacementSpec {
    /// Rotation about the limb axis (or the table normal), degrees.
    pub rotate_deg: f64,
    /// Shift along the limb axis (or the table's x, y), mm.
    pub shift_mm: [f64; 2],
    /// Circumferential pre-stretch of a sheet on a limb (0.02: 2 % tighter than its own
    /// size), so that the seated sheet is already stretched.
    pub prestretch: f64,
    /// Which donning this is: 0 is the placement as written; any other number puts the
    /// sheet on anew, its rotation, shift and pre-stretch drawn around the written ones
    /// with the spreads below (the same number, the same donning).
    pub donning: u64,
    /// Spread (σ) of a new donning's rotation, degrees.
    pub donning_rotate_deg: f64,
    /// Spread (σ) of a new donning's shift along the limb, mm.
    pub donning_shift_mm: f64,
    /// Spread (σ) of a new donning's pre-stretch.
    pub donning_prestretch: f64,
    /// How far the sheet slides on the skin during a take, mm: it follows the motion
    /// (pulled toward the joint as it flexes, round as it twists) and wanders a little. 0
    /// keeps it where it was put on. Only sheets on a limb slide.
    pub slide_mm: f64,
}

impl Default for PlacementSpec {
    fn default() -> Self {
        PlacementSpec {
            rotate_deg: 0.0,
            shift_mm: [0.0, 0.0],
            prestretch: 0.0,
            donning: 0,
            donning_rotate_deg: 5.0,
            donning_shift_mm: 5.0,
            donning_prestretch: 0.02,
            slide_mm: 3.0,
        }
    }
}

/// The tissue under a sheet on a limb moving on its own (muscles under grip and
/// co-contraction, tendons, skin shearing over fascia; a balloon's holding hands): the motion
/// of the surface that the deformation's drive does not set. See [`crate::scenario::tissue`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TissueSpec {
    /// The most a patch moves the skin under its centre, mm (0 turns the field off).
    pub motion_mm: f64,
    /// How many patches lie under the sheet.
    pub patches: usize,
    /// A patch's size (σ of its footprint on the skin), mm.
    pub scale_mm: f64,
    /// Mean time between a patch's turning points (and the cross-section's), s.
    pub mean_interval_s: f64,
    /// The most the limb's cross-section flattens at constant perimeter, relative to its
    /// radius (two oval modes, 45° apart, each on its own signal): the isometric part of
    /// the tissue's motion, which changes no cell's area. 0 turns it off.
    pub ovalization: f64,
}

impl Default for TissueSpec {
    fn default() -> Self {
        TissueSpec { motion_mm: 3.0, patches: 6, scale_mm: 25.0, mean_interval_s: 1.5, ovalization: 0.05 }
    }
}

/// The electrode-resistance loss of a cell at the far end of both its strips, at rest: the
/// paper's longest strip has about 50 kΩ against the timer's R1 + 2·R2 = 564 kΩ, and the
/// charge and the discharge both pass it: 2 · 50 / 564.
pub const PAPER_RESISTANCE_BIAS: f64 = 2.0 * 50.0 / (470.0 + 2.0 * 47.0);

/// The sensor's physics: eq. 7 and the ways a real sensor departs from it. Sources are in
/// `docs/simulator.md`; each departure has a value that turns it off (0 or `false`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSpec {
    /// Relative permittivity of the silicone dielectric.
    pub epsilon_r: f64,
    /// Dielectric thickness between the electrode layers at rest, mm.
    pub dielectric_mm: f64,
    /// Spread (σ, relative) of each cell's rest capacitance from fabrication: the cast
    /// dielectric's thickness varies over the sheet. 0 turns it off.
    pub c0_spread: f64,
    /// Fringe fields at the electrodes' edges (Palmer's correction for a square plate of the
    /// cell's area): they add capacitance that grows with the edge, not the area, so the cell
    /// departs from eq. 7 as it stretches.
    pub fringing: bool,
    /// Electrode-resistance bias: the relative capacitance lost by a cell at the far end of
    /// both its strips at rest, growing with the strips' resistance (∝ their stretch²). 0
    /// turns it off.
    pub resistance_bias: f64,
    /// Slow baseline drift over a session (the sheet warming on the skin), relative: a drift
    /// common to every cell within ±`drift`, and each cell's own within ±`drift`/2.
    pub drift: f64,
    /// Mean time between the drift's turning points, s.
    pub drift_interval_s: f64,
    /// Body-contact spikes per minute (0: none).
    pub spikes_per_min: f64,
    /// Size of a spike on the touched cells, pF.
    pub spike_pf: f64,
    /// Mean duration of a spike, ms.
    pub spike_ms: f64,
}

impl SensorSpec {
    /// A sensor that is exactly eq. 7: no spread, fringing, resistance, drift or spikes.
    pub fn ideal() -> SensorSpec {
        SensorSpec {
            c0_spread: 0.0,
            fringing: false,
            resistance_bias: 0.0,
            drift: 0.0,
            spikes_per_min: 0.0,
            ..SensorSpec::default()
        }
    }
}

impl Default for SensorSpec {
    fn default() -> Self {
        SensorSpec {
            epsilon_r: 2.8,
            dielectric_mm: 0.2,
            c0_spread: 0.05,
            fringing: true,
            resistance_bias: PAPER_RESISTANCE_BIAS,
            drift: 0.01,
            drift_interval_s: 60.0,
            spikes_per_min: 1.0,
            spike_pf: 20.0,
            spike_ms: 150.0,
        }
    }
}

/// A 9.5 mm OptiTrack marker (the size the NatNet frames report) on a 1.5 mm base:
/// 4.75 + 1.5 mm.
pub const MARKER_HEIGHT_MM: f64 = 9.5 / 2.0 + 1.5;

/// The optical mocap system.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MocapSpec {
    /// Frame rate, Hz. The default is the paper's: 17000 frames in 3 minutes is 94 frames/s,
    /// which OptiTrack cameras run as 100 Hz.
    pub rate_hz: f64,
    /// Position noise per axis (σ), mm.
    pub noise_mm: f64,
    /// Height of a marker's centre above the sensor's surface (its radius plus its base),
    /// mm: what the cameras see sits out along the surface's normal.
    pub marker_height_mm: f64,
    /// Cameras needed to reconstruct a marker.
    pub min_cameras: usize,
    /// Largest angle between a marker's surface normal and a camera's direction at which
    /// the camera still sees it, degrees.
    pub max_view_deg: f64,
    /// Random dropouts per marker per minute (occlusions the geometry does not model).
    pub dropouts_per_min: f64,
    /// Mean length of a random dropout, s.
    pub dropout_s: f64,
    /// Ghost or reflection markers per second.
    pub ghosts_per_s: f64,
    /// Mean life of a ghost, s.
    pub ghost_s: f64,
    /// Track-id swaps between two close markers per minute.
    pub swaps_per_min: f64,
    /// The mocap system's clock against the host.
    pub clock_offset_s: f64,
    /// The mocap system's clock drift, ppm.
    pub clock_drift_ppm: f64,
    /// Network delay from the server's transmit to the host, ms (mean; the server transmits
    /// [`crate::mocap::PROCESSING_NS`] after the mid-exposure).
    pub latency_ms: f64,
}

impl Default for MocapSpec {
    fn default() -> Self {
        MocapSpec {
            rate_hz: 100.0,
            noise_mm: 0.2,
            marker_height_mm: MARKER_HEIGHT_MM,
            min_cameras: 2,
            max_view_deg: 80.0,
            dropouts_per_min: 8.0,
            dropout_s: 0.05,
            ghosts_per_s: 0.2,
            ghost_s: 0.3,
            swaps_per_min: 0.2,
            clock_offset_s: 125.0,
            clock_drift_ppm: -15.0,
            latency_ms: 0.5,
        }
    }
}
