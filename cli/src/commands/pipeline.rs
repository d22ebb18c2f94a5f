//! The steps `study` and `demo` chain, each the same code path as its own command:
//! simulate a session, label it, train on it, evaluate.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Parser;
use stretchcap_schemas::StreamRecord;
use stretchcap_schemas::streams::{LabeledFrame, TruthTrack};
use stretchcap_sessions::{Manifest, StreamReader, stream_names};

/// Parses `argv` as the arguments of one subcommand (defaults and checks as on the command
/// line).
#[derive(Parser, Debug)]
struct Wrap<T: clap::Args> {
    #[command(flatten)]
    inner: T,
}

/// The subcommand arguments `argv` (without the program name) stand for.
pub fn parse<T: clap::Args>(name: &str, argv: &[String]) -> anyhow::Result<T> {
    let all = std::iter::once(name.to_string()).chain(argv.iter().cloned());
    Ok(Wrap::<T>::try_parse_from(all).with_context(|| format!("arguments of {name}: {argv:?}"))?.inner)
}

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
pub fn prepare_session(scenario: &str, seed: u64, duration_s: f64, dir: &Path, fresh: bool) -> anyhow::Result<PathBuf> {
    let d = dir.display().to_string();
    let world_args =
        ["--scenario", scenario, "--seed", &seed.to_string(), "--duration", &duration_s.to_string()].map(String::from);
    let world: crate::commands::sim_args::WorldArgs = parse("world", &world_args)?;
    if !fresh && is_prepared(dir, &world.build()?.config_json()) {
        return Ok(dir.to_path_buf());
    }
    let mut argv = world_args.to_vec();
    argv.extend(["--out", &d, "--overwrite", "--no-c3d", "--quiet"].map(String::from));
    let sim: crate::commands::simulate::Args = parse("simulate", &argv)?;
    crate::commands::simulate::run(sim).with_context(|| format!("simulating {scenario} into {d}"))?;
    let label: crate::commands::label::Args = parse("label", &[d.clone(), "--fill".into(), "--quiet".into()])?;
    if let Err(automatic) = crate::commands::label::run(label) {
        // The paper's own start: an operator matches the three frame markers' tracks by
        // hand. Here the simulator's truth plays the operator.
        let pins = dir.join("frame-marker-pins.toml");
        std::fs::write(&pins, frame_marker_pins(dir)?).with_context(|| format!("writing {}", pins.display()))?;
        eprintln!(
            "{d}: no automatic start ({automatic:#}); labeling from the three frame markers pinned by hand (from the truth: {})",
            pins.display()
        );
        let label: crate::commands::label::Args = parse(
            "label",
            &[d.clone(), "--fill".into(), "--quiet".into(), "--corrections".into(), pins.display().to_string()],
        )?;
        crate::commands::label::run(label).with_context(|| format!("labeling {d}"))?;
    }
    Ok(dir.to_path_buf())
}

/// Corrections pinning the first true track of each frame marker, as an operator would
/// match them by hand in the first frames (the paper's initialization).
fn frame_marker_pins(dir: &Path) -> anyhow::Result<String> {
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
