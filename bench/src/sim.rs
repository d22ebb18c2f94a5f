//! `stretchcap bench sim`: simulated seconds per wall second for each scenario, for the
//! world alone and for the world recorded into a session.

use std::time::Instant;

use serde::Serialize;
use stretchcap_emulators::record::record_world;
use stretchcap_emulators::shipped::{SCENARIOS, load_scenario};
use stretchcap_sessions::{Anchors, FlushPolicy, Session};
use stretchcap_sim::{Scenario, World, WorldParams};
use stretchcap_workflows::Context;

use crate::Table;

/// `bench sim`'s figures.
#[derive(Debug, Clone, Serialize)]
pub struct SimFigures {
    /// Simulated seconds per scenario.
    pub seconds: f64,
    /// Seed.
    pub seed: u64,
    /// One row per scenario.
    pub scenarios: Vec<SimScenario>,
}

/// One scenario of `bench sim`.
#[derive(Debug, Clone, Serialize)]
pub struct SimScenario {
    /// The scenario.
    pub scenario: String,
    /// Its layout's file stem.
    pub layout: String,
    /// Vertices of its mesh.
    pub mesh_vertices: usize,
    /// Events of the world over the take.
    pub events: usize,
    /// Simulated seconds per wall second, the world alone.
    pub world_x_real_time: f64,
    /// Simulated seconds per wall second, recorded into a session.
    pub recorded_x_real_time: f64,
}

fn world(name: &str, seconds: f64, seed: u64) -> stretchcap_workflows::Result<World> {
    let l = load_scenario(name, None)?;
    let scenario = Scenario::new(l.spec, &l.layout, l.mesh, seed, seconds)?;
    Ok(World::new(scenario, &l.layout, WorldParams::default(), seed))
}

/// Runs the benchmark over `scenarios` (all shipped ones if empty), `seconds` each.
pub fn run(scenarios: &[String], seconds: f64, seed: u64) -> stretchcap_workflows::Result<SimFigures> {
    let names: Vec<String> =
        if scenarios.is_empty() { SCENARIOS.iter().map(|s| s.0.to_string()).collect() } else { scenarios.to_vec() };
    let mut rows = Vec::new();
    for name in &names {
        let w = world(name, seconds, seed)?;
        let (layout, vertices) = (w.scenario().spec.layout.clone(), w.scenario().mesh.rest.len());
        let t0 = Instant::now();
        let events = w.count();
        let bare = seconds / t0.elapsed().as_secs_f64();
        let dir = tempfile::tempdir()?;
        let session = Session::create(
            &dir.path().join("s"),
            serde_json::json!({}),
            Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 },
            FlushPolicy { rows: 65_536, interval_ms: 5_000, segment_rows: 200_000, ..FlushPolicy::default() },
        )?;
        let w = world(name, seconds, seed)?;
        let t1 = Instant::now();
        record_world(w, &session, "127.0.0.1:1511", |_| {}).with_context(|| format!("recording {name}"))?;
        session.close(serde_json::json!({}))?;
        let recorded = seconds / t1.elapsed().as_secs_f64();
        let layout =
            std::path::Path::new(&layout).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or(layout);
        rows.push(SimScenario {
            scenario: name.clone(),
            layout,
            mesh_vertices: vertices,
            events,
            world_x_real_time: bare,
            recorded_x_real_time: recorded,
        });
    }
    Ok(SimFigures { seconds, seed, scenarios: rows })
}

impl Table for SimFigures {
    fn write_table(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        row!(
            out,
            "| scenario | layout | mesh vertices | events | world only (sim s / wall s) | recorded to a session (sim s / wall s) |"
        );
        row!(out, "|---|---|---|---|---|---|");
        for r in &self.scenarios {
            row!(
                out,
                "| {} | {} | {} | {} | {:.1} | {:.1} |",
                r.scenario,
                r.layout,
                r.mesh_vertices,
                r.events,
                r.world_x_real_time,
                r.recorded_x_real_time
            );
        }
        Ok(())
    }
}
