//! Which simulated world to run, as typed values: `simulate`, `sim board`, `sim mocap`,
//! the demo and the capture service's emulators all build their world from a
//! [`WorldSpec`], so the same spec gives the same world in each.

use std::path::PathBuf;

use stretchcap_protocol::natnet::NatNetVersion;
use stretchcap_sensor::Layout;
use stretchcap_sim::{ByteFaults, FaultPlan, Scenario, World, WorldParams};

use crate::shipped::{LoadError, LoadedScenario, load_scenario};

/// Why a world spec cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The scenario or its layout could not be loaded.
    #[error("loading the scenario: {0}")]
    Load(#[from] LoadError),
    /// A fault probability is out of range (`name` is the command-line flag).
    #[error("{name} is a probability between 0 and 1, got {value}")]
    Probability {
        /// The flag.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// Rest pauses that do not fit (`--rest-pauses`).
    #[error(
        "--rest-pauses {every_s},{hold_s}: a pause must hold a positive time, shorter than the time between pauses"
    )]
    RestPauses {
        /// Time between the pauses' starts, s.
        every_s: f64,
        /// How long each holds, s.
        hold_s: f64,
    },
    /// The scenario does not fit its layout.
    #[error(transparent)]
    Scenario(#[from] stretchcap_sim::ScenarioError),
}

/// Which world to simulate.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct WorldSpec {
    /// A shipped scenario (balloon, elbow, wrist, forearm, biceps, poke, strings) or a
    /// scenario file.
    #[cfg_attr(feature = "clap", arg(long, default_value = "elbow"))]
    pub scenario: String,
    /// A layout file instead of the scenario's.
    #[cfg_attr(feature = "clap", arg(long))]
    pub layout: Option<PathBuf>,
    /// The seed: the same seed gives the same take, byte for byte.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 1))]
    pub seed: u64,
    /// Length of the take, s (default: the scenario's).
    #[cfg_attr(feature = "clap", arg(long))]
    pub duration: Option<f64>,
    /// The part of the range of motion used, `LO,HI` as fractions (default: the scenario's).
    #[cfg_attr(feature = "clap", arg(long, value_parser = pair))]
    pub range: Option<[f64; 2]>,
    /// Put the sensor on rotated by this much about the limb axis, degrees.
    #[cfg_attr(feature = "clap", arg(long))]
    pub rotate: Option<f64>,
    /// Put the sensor on shifted along the limb axis by this much, mm.
    #[cfg_attr(feature = "clap", arg(long))]
    pub shift: Option<f64>,
    /// Which donning the take is of: 0 puts the sheet on as the scenario writes; any other
    /// number puts it on anew, drawn around that with the scenario's `[placement]` spreads
    /// (the same number, the same donning).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0))]
    pub donning: u64,
    /// The subject holds the rest pose all take (every driving value at rest): the take a
    /// rest calibration (`calibrate --rest`) reads.
    #[cfg_attr(feature = "clap", arg(long))]
    pub still: bool,
    /// The subject comes back to the rest pose every `EVERY` seconds and holds it for `HOLD`
    /// seconds, `EVERY,HOLD` (a long session's breaks; what drift tracking follows).
    #[cfg_attr(feature = "clap", arg(long, value_parser = pair))]
    pub rest_pauses: Option<[f64; 2]>,
    /// Probability that a serial byte is corrupted.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.0))]
    pub corrupt: f64,
    /// Probability that a serial byte is dropped.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.0))]
    pub drop: f64,
    /// Reset the board at these times, s (repeatable).
    #[cfg_attr(feature = "clap", arg(long = "reset-at"))]
    pub reset_at: Vec<f64>,
    /// Take the serial link down over `FROM,TO` seconds (repeatable).
    #[cfg_attr(feature = "clap", arg(long = "disconnect", value_parser = pair))]
    pub disconnect: Vec<[f64; 2]>,
    /// Probability that a NatNet packet is lost.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.0))]
    pub udp_loss: f64,
    /// Probability that a NatNet packet arrives twice.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.0))]
    pub udp_duplicate: f64,
    /// Probability that a NatNet packet arrives after the next one.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.0))]
    pub udp_reorder: f64,
    /// Leave out the parasitic-pad reading at the end of each round.
    #[cfg_attr(feature = "clap", arg(long))]
    pub no_parasitic: bool,
    /// The NatNet version the mocap server speaks, `MAJOR.MINOR`.
    #[cfg_attr(feature = "clap", arg(long, default_value = "4.1", value_parser = natnet_version))]
    pub natnet: NatNetVersion,
}

#[cfg(feature = "clap")]
fn pair(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').collect();
    match parts.as_slice() {
        [a, b] => {
            Ok([a.trim().parse().map_err(|e| format!("{a}: {e}"))?, b.trim().parse().map_err(|e| format!("{b}: {e}"))?])
        }
        _ => Err(format!("expected two numbers as A,B, got {s:?}")),
    }
}

#[cfg(feature = "clap")]
fn natnet_version(s: &str) -> Result<NatNetVersion, String> {
    let (a, b) = s.split_once('.').ok_or_else(|| format!("expected MAJOR.MINOR, got {s:?}"))?;
    let v = NatNetVersion {
        major: a.parse().map_err(|e| format!("{a}: {e}"))?,
        minor: b.parse().map_err(|e| format!("{b}: {e}"))?,
    };
    if !(3..=4).contains(&v.major) || (v.major == 4 && v.minor > 1) {
        return Err(format!("NatNet {}.{} is not spoken; 3.0 to 4.1 are", v.major, v.minor));
    }
    Ok(v)
}

impl WorldSpec {
    /// The shipped scenario `name` with its own duration, seed 1, no faults.
    pub fn shipped(name: &str) -> WorldSpec {
        WorldSpec {
            scenario: name.to_string(),
            layout: None,
            seed: 1,
            duration: None,
            range: None,
            rotate: None,
            shift: None,
            donning: 0,
            still: false,
            rest_pauses: None,
            corrupt: 0.0,
            drop: 0.0,
            reset_at: Vec::new(),
            disconnect: Vec::new(),
            udp_loss: 0.0,
            udp_duplicate: 0.0,
            udp_reorder: 0.0,
            no_parasitic: false,
            natnet: NatNetVersion { major: 4, minor: 1 },
        }
    }
}

/// A world ready to run (and to run again, identically).
pub struct BuiltWorld {
    /// The scenario's name.
    pub name: String,
    /// The scenario bound to its layout and seed.
    pub scenario: Scenario,
    /// The layout.
    pub layout: Layout,
    /// The layout's TOML, stored in the session.
    pub layout_toml: String,
    /// World settings.
    pub params: WorldParams,
    /// The seed.
    pub seed: u64,
}

impl WorldSpec {
    /// Loads and checks everything the arguments name.
    pub fn build(&self) -> Result<BuiltWorld, WorldError> {
        let LoadedScenario { mut spec, layout, layout_toml, mesh } =
            load_scenario(&self.scenario, self.layout.as_deref())?;
        if let Some(r) = self.range {
            spec.motion.range = r;
        }
        if let Some(r) = self.rotate {
            spec.placement.rotate_deg = r;
        }
        if self.donning != 0 {
            spec.placement.donning = self.donning;
        }
        if self.still {
            spec.motion.hold_rest = true;
        }
        if let Some([every_s, hold_s]) = self.rest_pauses {
            if !(every_s > hold_s && hold_s > 0.0 && every_s.is_finite()) {
                return Err(WorldError::RestPauses { every_s, hold_s });
            }
            spec.motion.rest_pauses = Some(stretchcap_sim::scenario::spec::RestPauses { every_s, hold_s });
        }
        if let Some(s) = self.shift {
            spec.placement.shift_mm[0] = s;
        }
        for (name, p) in [
            ("--corrupt", self.corrupt),
            ("--drop", self.drop),
            ("--udp-loss", self.udp_loss),
            ("--udp-duplicate", self.udp_duplicate),
            ("--udp-reorder", self.udp_reorder),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(WorldError::Probability { name, value: p });
            }
        }
        let duration = self.duration.unwrap_or(spec.duration_s);
        let name = spec.name.clone();
        let mut params = WorldParams::default();
        params.board.parallel_channels = spec.board.parallel_groups;
        let scenario = Scenario::new(spec, &layout, mesh, self.seed, duration)?;
        params.board.parasitic_reading = !self.no_parasitic;
        params.natnet = self.natnet;
        params.faults = FaultPlan {
            bytes: ByteFaults { corrupt: self.corrupt, drop: self.drop },
            resets_s: self.reset_at.clone(),
            disconnects_s: self.disconnect.clone(),
            udp_loss: self.udp_loss,
            udp_duplicate: self.udp_duplicate,
            udp_reorder: self.udp_reorder,
        };
        Ok(BuiltWorld { name, scenario, layout, layout_toml, params, seed: self.seed })
    }
}

impl BuiltWorld {
    /// A fresh world (the same every time).
    pub fn world(&self) -> World {
        World::new(self.scenario.clone(), &self.layout, self.params.clone(), self.seed)
    }

    /// Everything that decides the take, for the session's manifest.
    pub fn config_json(&self) -> serde_json::Value {
        let b = &self.params.board;
        let f = &self.params.faults;
        serde_json::json!({
            "kind": "simulation",
            "scenario": self.scenario.spec,
            "seed": self.seed,
            "duration_s": self.scenario.duration_s,
            "drive_names": self.scenario.drive_names(),
            "marker_vertices": self.scenario.marker_vertices,
            "frame_markers": self.scenario.frame_markers,
            "layout_toml": self.layout_toml,
            "board": {
                "r1_ohm": b.ne555.r1_ohm, "r2_ohm": b.ne555.r2_ohm, "timer_hz": b.timer_hz,
                "periods": b.periods, "settle_us": b.settle_us, "parasitic_pf": b.parasitic_pf,
                "noise_pf": b.noise_pf, "boot_us": b.boot_us,
                "clock_offset_us": b.clock.offset_us, "clock_drift_ppm": b.clock.drift_ppm,
                "parasitic_reading": b.parasitic_reading,
            },
            "natnet_version": format!("{}.{}", self.params.natnet.major, self.params.natnet.minor),
            "faults": {
                "corrupt": f.bytes.corrupt, "drop": f.bytes.drop, "resets_s": f.resets_s,
                "disconnects_s": f.disconnects_s, "udp_loss": f.udp_loss,
                "udp_duplicate": f.udp_duplicate, "udp_reorder": f.udp_reorder,
            },
        })
    }
}
