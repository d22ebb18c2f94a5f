//! The steps `study` and `demo` chain, each the same code path as its own command:
//! simulate a session, label it, train on it, evaluate.

use std::path::{Path, PathBuf};

use stretchcap_emulators::world::WorldSpec;

use crate::label::{LabelSpec, Labeled, label};
use crate::simulate::{SimulateSpec, simulate};
use crate::{Context, Observer, Quiet};
use stretchcap_schemas::StreamRecord;
use stretchcap_schemas::streams::{LabeledFrame, TruthTrack};
use stretchcap_sessions::{Manifest, StreamReader, stream_names};

/// One simulated, labeled take a study trains or tests on.
#[derive(Clone, Debug, PartialEq)]
pub struct TakeSpec {
    /// The shipped scenario (or scenario file).
    pub scenario: String,
    /// The take's seed.
    pub seed: u64,
    /// Its length, s.
    pub duration_s: f64,
    /// Which donning of the sheet it is (0: as the scenario writes).
    pub donning: u64,
    /// Whether the labeler fills missing markers from its proxy.
    pub fill: bool,
    /// The subject holds the rest pose all take.
    pub still: bool,
    /// The subject comes back to rest every `[0]` s and holds it `[1]` s.
    pub rest_pauses: Option<[f64; 2]>,
}

impl TakeSpec {
    /// Take `seed` of `scenario`, `duration_s` long, of the written donning, filled.
    pub fn new(scenario: &str, seed: u64, duration_s: f64) -> TakeSpec {
        TakeSpec {
            scenario: scenario.to_string(),
            seed,
            duration_s,
            donning: 0,
            fill: true,
            still: false,
            rest_pauses: None,
        }
    }
}

/// Whether `dir` holds a labeled simulation of the world `world` describes (the same
/// scenario file content, layout, seed, duration, board and faults), labeled with `fill`.
fn is_prepared(dir: &Path, world: &serde_json::Value, fill: bool) -> bool {
    let Ok(m) = Manifest::read(dir) else { return false };
    let c = &m.config;
    ["kind", "scenario", "seed", "duration_s", "layout_toml", "board", "faults"].iter().all(|k| c[k] == world[k])
        && m.derived.get("label").is_some_and(|l| l["settings"]["fill"].as_bool() == Some(fill))
        && stream_names(dir).is_ok_and(|s| s.contains(LabeledFrame::STREAM))
}

/// A labeled simulated session of `take` in `dir`: reused when one of the same world
/// (scenario file, donning, seed, duration, board) labeled the same way is there (unless
/// `fresh`), otherwise simulated and labeled anew.
pub fn prepare_session(take: &TakeSpec, dir: &Path, fresh: bool, observer: &dyn Observer) -> crate::Result<PathBuf> {
    let d = dir.display().to_string();
    let scenario = &take.scenario;
    let world = WorldSpec {
        seed: take.seed,
        duration: Some(take.duration_s),
        donning: take.donning,
        still: take.still,
        rest_pauses: take.rest_pauses,
        ..WorldSpec::shipped(scenario)
    };
    if !fresh && is_prepared(dir, &world.build()?.config_json(), take.fill) {
        return Ok(dir.to_path_buf());
    }
    let sim = SimulateSpec { world, out: dir.to_path_buf(), overwrite: true, no_c3d: true, json: false, quiet: true };
    simulate(&sim, &Quiet).with_context(|| format!("simulating {scenario} into {d}"))?;
    let spec = LabelSpec { session: dir.to_path_buf(), fill: take.fill, quiet: true, ..LabelSpec::default() };
    if let Some(why) = failed_start(&label(&spec)) {
        // The paper's own start: an operator matches the three frame markers' tracks by
        // hand. Here the simulator's truth plays the operator.
        let pins = dir.join("frame-marker-pins.toml");
        std::fs::write(&pins, frame_marker_pins(dir)?).with_context(|| format!("writing {}", pins.display()))?;
        observer.note(&format!(
            "{d}: no automatic start ({why}); labeling from the three frame markers pinned by hand (from the truth: {})",
            pins.display()
        ));
        let spec = LabelSpec { corrections: Some(pins), ..spec };
        label(&spec).with_context(|| format!("labeling {d}"))?;
    }
    Ok(dir.to_path_buf())
}

/// Why the automatic start failed, if it did: outright, or from a wrong match that left a
/// marker unlabeled all through the take, so that no frame is kept (an operator sees that
/// at once).
fn failed_start(automatic: &crate::Result<Labeled>) -> Option<String> {
    match automatic {
        Err(e) => Some(crate::error::chain(e)),
        Ok(l) if l.summary.frames_kept == 0 => Some(format!("it kept none of {} frames", l.summary.frames)),
        Ok(_) => None,
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use stretchcap_stages::label_take::LabelSummary;

    fn labeled(frames: usize, frames_kept: usize) -> crate::Result<Labeled> {
        let summary = LabelSummary { frames, frames_kept, ..LabelSummary::default() };
        Ok(Labeled { summary, seconds: 0.0, marker_names: None })
    }

    #[test]
    fn a_start_that_keeps_no_frame_has_failed_and_one_that_keeps_any_has_not() {
        assert_eq!(failed_start(&labeled(1325, 0)).as_deref(), Some("it kept none of 1325 frames"));
        assert_eq!(failed_start(&labeled(1325, 1)), None);
        let refused: crate::Result<Labeled> = Err(crate::Error::Refused("no anchor".into()));
        assert_eq!(failed_start(&refused).as_deref(), Some("no anchor"));
    }
}
