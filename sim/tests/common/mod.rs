//! Loading the shipped scenarios for tests.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use stretchcap_sensor::mesh::{MeshParams, build_mesh};
use stretchcap_sensor::{Layout, SensorMesh};
use stretchcap_sim::scenario::spec::ScenarioSpec;
use stretchcap_sim::{Scenario, World, WorldParams};

/// The repository's `config/scenarios`.
pub fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenarios")
}

/// Every shipped scenario's name.
pub const NAMES: [&str; 7] = ["balloon", "elbow", "wrist", "forearm", "biceps", "poke", "strings"];

/// A shipped scenario's spec, layout and mesh.
pub fn load(name: &str) -> (ScenarioSpec, Layout, SensorMesh) {
    let path = scenarios_dir().join(format!("{name}.toml"));
    let spec: ScenarioSpec = stretchcap_settings::load_toml(&path).unwrap();
    let layout_path = scenarios_dir().join(&spec.layout);
    let text = std::fs::read_to_string(&layout_path).unwrap();
    let layout = Layout::from_toml(&text, &layout_path.display().to_string()).unwrap();
    let mesh = build_mesh(&layout, MeshParams::default()).unwrap();
    (spec, layout, mesh)
}

/// A shipped scenario bound to its layout.
pub fn scenario(name: &str, seed: u64, duration_s: f64) -> (Scenario, Layout) {
    let (spec, layout, mesh) = load(name);
    (Scenario::new(spec, &layout, mesh, seed, duration_s).unwrap(), layout)
}

/// A world for a shipped scenario with default parameters.
pub fn world(name: &str, seed: u64, duration_s: f64, params: WorldParams) -> World {
    let (s, layout) = scenario(name, seed, duration_s);
    World::new(s, &layout, params, seed)
}
