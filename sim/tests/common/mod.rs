//! Loading the shipped scenarios for tests.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use stretchcap_protocol::board::{BoardDecoder, Decoded, FrameKind};
use stretchcap_sensor::CellSolver;
use stretchcap_sensor::mesh::{MeshParams, build_mesh};
use stretchcap_sensor::physics::subtract_parasitic;
use stretchcap_sensor::{Layout, SensorMesh};
use stretchcap_sim::scenario::spec::ScenarioSpec;
use stretchcap_sim::{RoundTruth, Scenario, World, WorldEvent, WorldParams};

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

/// Each solved round's counter and cells (pF), and the world's round truths.
pub type Solved = (Vec<(u32, Vec<f64>)>, Vec<Box<RoundTruth>>);

/// Runs `world` as the host would read its board: decodes every frame, subtracts the
/// parasitic reading and solves each round by least squares. Returns each round's counter and
/// cells (pF), and the world's round truths, in order.
pub fn solved_rounds(world: World, layout: &Layout) -> Solved {
    let ne555 = world.params().board.ne555;
    let readout = stretchcap_sensor::Readout::for_layout(layout);
    let solver = CellSolver::new(&readout).unwrap();
    let steps = readout.steps();
    let mut decoder = BoardDecoder::default();
    let mut rows = vec![f64::NAN; readout.rows.len()];
    let (mut solved, mut truths) = (vec![], vec![]);
    for e in world {
        match e {
            WorldEvent::Serial { bytes, .. } => {
                for d in decoder.push(&bytes) {
                    let Decoded::Frame(f) = d else { panic!("a clean line rejected a frame: {d:?}") };
                    match f.kind {
                        FrameKind::Reading => {
                            for (ch, &row) in steps[f.step as usize].iter().enumerate() {
                                rows[row] = ne555.capacitance_pf(f.frequency_hz(ch).unwrap());
                            }
                        }
                        FrameKind::Parasitic => {
                            let parasitic = ne555.capacitance_pf(f.frequency_hz(0).unwrap());
                            let measured: Vec<f64> = rows.iter().map(|&m| subtract_parasitic(m, parasitic)).collect();
                            solved.push((f.round, solver.solve(&measured).unwrap()));
                        }
                        FrameKind::Boot => {}
                    }
                }
            }
            WorldEvent::Round(r) => truths.push(r),
            _ => {}
        }
    }
    (solved, truths)
}
