//! The arguments that pick a simulated world, shared by `simulate`, `sim board` and
//! `sim mocap` (the same arguments give the same world in each).

use std::path::PathBuf;

use anyhow::{Context, bail};
use stretchcap_actors::emulators::shipped::{LoadedScenario, load_scenario};
use stretchcap_protocol::natnet::NatNetVersion;
use stretchcap_sensor::Layout;
use stretchcap_sim::{ByteFaults, FaultPlan, Scenario, World, WorldParams};

/// Which world to simulate.
#[derive(clap::Args, Debug, Clone)]
pub struct WorldArgs {
    /// A shipped scenario (balloon, elbow, wrist, forearm, biceps, poke, strings) or a
    /// scenario file.
    #[arg(long, default_value = "elbow")]
    pub scenario: String,
    /// A layout file instead of the scenario's.
    #[arg(long)]
    pub layout: Option<PathBuf>,
    /// The seed: the same seed gives the same take, byte for byte.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Length of the take, s (default: the scenario's).
    #[arg(long)]
    pub duration: Option<f64>,
    /// The part of the range of motion used, `LO,HI` as fractions (default: the scenario's).
    #[arg(long, value_parser = pair)]
    pub range: Option<[f64; 2]>,
    /// Put the sensor on rotated by this much about the limb axis, degrees.
    #[arg(long)]
    pub rotate: Option<f64>,
    /// Put the sensor on shifted along the limb axis by this much, mm.
    #[arg(long)]
    pub shift: Option<f64>,
    /// Probability that a serial byte is corrupted.
    #[arg(long, default_value_t = 0.0)]
    pub corrupt: f64,
    /// Probability that a serial byte is dropped.
    #[arg(long, default_value_t = 0.0)]
    pub drop: f64,
    /// Reset the board at these times, s (repeatable).
    #[arg(long = "reset-at")]
    pub reset_at: Vec<f64>,
    /// Take the serial link down over `FROM,TO` seconds (repeatable).
    #[arg(long = "disconnect", value_parser = pair)]
    pub disconnect: Vec<[f64; 2]>,
    /// Probability that a NatNet packet is lost.
    #[arg(long, default_value_t = 0.0)]
    pub udp_loss: f64,
    /// Probability that a NatNet packet arrives twice.
    #[arg(long, default_value_t = 0.0)]
    pub udp_duplicate: f64,
    /// Probability that a NatNet packet arrives after the next one.
    #[arg(long, default_value_t = 0.0)]
    pub udp_reorder: f64,
    /// Leave out the parasitic-pad reading at the end of each round.
    #[arg(long)]
    pub no_parasitic: bool,
    /// The NatNet version the mocap server speaks, `MAJOR.MINOR`.
    #[arg(long, default_value = "4.1", value_parser = natnet_version)]
    pub natnet: NatNetVersion,
}

fn pair(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').collect();
    match parts.as_slice() {
        [a, b] => {
            Ok([a.trim().parse().map_err(|e| format!("{a}: {e}"))?, b.trim().parse().map_err(|e| format!("{b}: {e}"))?])
        }
        _ => Err(format!("expected two numbers as A,B, got {s:?}")),
    }
}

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

impl WorldArgs {
    /// Loads and checks everything the arguments name.
    pub fn build(&self) -> anyhow::Result<BuiltWorld> {
        let LoadedScenario { mut spec, layout, layout_toml, mesh } =
            load_scenario(&self.scenario, self.layout.as_deref()).context("loading the scenario")?;
        if let Some(r) = self.range {
            spec.motion.range = r;
        }
        if let Some(r) = self.rotate {
            spec.placement.rotate_deg = r;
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
                bail!("{name} is a probability between 0 and 1, got {p}");
            }
        }
        let duration = self.duration.unwrap_or(spec.duration_s);
        let name = spec.name.clone();
        let scenario = Scenario::new(spec, &layout, mesh, self.seed, duration)?;
        let mut params = WorldParams::default();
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
    pub fn world(&self) -> anyhow::Result<World> {
        Ok(World::new(self.scenario.clone(), &self.layout, self.params.clone(), self.seed))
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
