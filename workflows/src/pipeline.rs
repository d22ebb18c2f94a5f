//! The steps `study` and `demo` chain, each the same code path as its own command:
//! simulate a session, label it, train on it, evaluate.

use std::path::{Path, PathBuf};

use stretchcap_emulators::world::WorldSpec;

use crate::label::{LabelSpec, label};
use crate::simulate::{SimulateSpec, simulate};
use crate::{Context, Observer, Quiet};
use stretchcap_schemas::StreamRecord;
use stretchcap_schemas::streams::{LabeledFrame, TruthTrack};
use stretchcap_sessions::{Manifest, StreamReader, stream_names};

/// Whether `dir` holds a labeled simulation of the world `world` describes (the same
/// scenario file content, layout, seed, duration, board and faults).
fn is_prepared(dir: &Path, world: &serde_json::Value) -> bool {
    let Ok(m) = Manifest::read(dir) else { return false };
    let c = &m.config;
    ["kind", "scenario", "seed", "duration_s", "layout_toml", "board", "faults"].iter().all(|k| c[k] == world[k])
        && m.derived.contains_key("label")
        && stream_names(dir).is_ok_and(|s| s.contains(LabeledFrame::STREAM))
}

/// A labeled simulated session of `scenario` in `dir`: reused when one of the same world
/// (scenario file, seed, duration, board) is there (unless `fresh`), otherwise simulated and
/// labeled (with filling) anew.
pub fn prepare_session(
    scenario: &str,
    seed: u64,
    duration_s: f64,
    dir: &Path,
    fresh: bool,
    observer: &dyn Observer,
) -> crate::Result<PathBuf> {
    let d = dir.display().to_string();
    let world = WorldSpec { seed, duration: Some(duration_s), ..WorldSpec::shipped(scenario) };
    if !fresh && is_prepared(dir, &world.build()?.config_json()) {
        return Ok(dir.to_path_buf());
    }
    let sim = SimulateSpec { world, out: dir.to_path_buf(), overwrite: true, no_c3d: true, json: false, quiet: true };
    simulate(&sim, &Quiet).with_context(|| format!("simulating {scenario} into {d}"))?;
    let spec = LabelSpec { session: dir.to_path_buf(), fill: true, quiet: true, ..LabelSpec::default() };
    if let Err(automatic) = label(&spec) {
        // The paper's own start: an operator matches the three frame markers' tracks by
        // hand. Here the simulator's truth plays the operator.
        let pins = dir.join("frame-marker-pins.toml");
        std::fs::write(&pins, frame_marker_pins(dir)?).with_context(|| format!("writing {}", pins.display()))?;
        observer.note(&format!(
            "{d}: no automatic start ({}); labeling from the three frame markers pinned by hand (from the truth: {})",
            crate::error::chain(&automatic),
            pins.display()
        ));
        let spec = LabelSpec { corrections: Some(pins), ..spec };
        label(&spec).with_context(|| format!("labeling {d}"))?;
    }
    Ok(dir.to_path_buf())
}

/// Corrections pinning the first true track of each frame marker, as an operator would
/// match them by hand in the first frames (the paper's initialization).
fn frame_marker_pins(dir: &Path) -> crate::Result<String> {
    let m = Manifest::read(dir)?;
    let frame: Vec<u64> = m.config["frame_markers"]
        .as_array()
        .map(|a| a.iter().filter_map(serde_json::Value::as_u64).collect())
        .unwrap_or_default();
    let tracks = StreamReader::<TruthTrack>::open(dir)?.read_all()?;
    let mut out =
        String::from("# The three frame markers' first tracks, matched by hand (taken from the simulator's truth).\n");
    for &k in &frame {
        let t = tracks
            .iter()
            .filter(|t| t.marker == Some(k as u32))
            .min_by_key(|t| t.first_frame.0)
            .with_context(|| format!("{}: no true track of frame marker {k}", dir.display()))?;
        out.push_str(&format!("\n[[pin]]\ntrack = {}\nmarker = {k}\nframe = {}\n", t.track_id, t.first_frame.0));
    }
    Ok(out)
}
