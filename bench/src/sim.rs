//! `stretchcap bench sim`: simulated seconds per wall second for each scenario, for the
//! world alone and for the world recorded into a session.

use std::time::Instant;

use stretchcap_emulators::record::record_world;
use stretchcap_emulators::shipped::{SCENARIOS, load_scenario};
use stretchcap_sessions::{Anchors, FlushPolicy, Session};
use stretchcap_sim::{Scenario, World, WorldParams};
use stretchcap_workflows::Context;

fn world(name: &str, seconds: f64, seed: u64) -> stretchcap_workflows::Result<World> {
    let l = load_scenario(name, None)?;
    let scenario = Scenario::new(l.spec, &l.layout, l.mesh, seed, seconds)?;
    Ok(World::new(scenario, &l.layout, WorldParams::default(), seed))
}

/// Runs the benchmark over `scenarios` (all shipped ones if empty), `seconds` each.
pub fn run(
    scenarios: &[String],
    seconds: f64,
    seed: u64,
    out: &mut dyn std::io::Write,
) -> stretchcap_workflows::Result<()> {
    let names: Vec<String> =
        if scenarios.is_empty() { SCENARIOS.iter().map(|s| s.0.to_string()).collect() } else { scenarios.to_vec() };
    row!(
        out,
        "| scenario | layout | mesh vertices | events | world only (sim s / wall s) | recorded to a session (sim s / wall s) |"
    );
    row!(out, "|---|---|---|---|---|---|");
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
        row!(out, "| {name} | {layout} | {vertices} | {events} | {bare:.1} | {recorded:.1} |");
    }
    Ok(())
}
