//! The steps `study` and `demo` chain, each the same code path as its own command:
//! simulate a session, label it, train on it, evaluate.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Parser;
use stretchcap_schemas::StreamRecord;
use stretchcap_schemas::streams::LabeledFrame;
use stretchcap_sessions::{Manifest, stream_names};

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

/// Whether `dir` holds a labeled simulation of `scenario` with `seed` and `duration_s`.
fn is_prepared(dir: &Path, scenario: &str, seed: u64, duration_s: f64) -> bool {
    let Ok(m) = Manifest::read(dir) else { return false };
    let c = &m.config;
    c["kind"] == "simulation"
        && c["scenario"]["name"] == scenario
        && c["seed"] == seed
        && c["duration_s"].as_f64() == Some(duration_s)
        && m.derived.contains_key("label")
        && stream_names(dir).is_ok_and(|s| s.contains(LabeledFrame::STREAM))
}

/// A labeled simulated session of `scenario` in `dir`: reused when one with the same
/// scenario, seed and duration is there (unless `fresh`), otherwise simulated and labeled
/// (with filling) anew.
pub fn prepare_session(scenario: &str, seed: u64, duration_s: f64, dir: &Path, fresh: bool) -> anyhow::Result<PathBuf> {
    if !fresh && is_prepared(dir, scenario, seed, duration_s) {
        return Ok(dir.to_path_buf());
    }
    let d = dir.display().to_string();
    let sim: crate::commands::simulate::Args = parse(
        "simulate",
        &[
            "--scenario",
            scenario,
            "--seed",
            &seed.to_string(),
            "--duration",
            &duration_s.to_string(),
            "--out",
            &d,
            "--overwrite",
            "--no-c3d",
            "--quiet",
        ]
        .map(String::from),
    )?;
    crate::commands::simulate::run(sim).with_context(|| format!("simulating {scenario} into {d}"))?;
    let label: crate::commands::label::Args = parse("label", &[d.clone(), "--fill".into(), "--quiet".into()])?;
    crate::commands::label::run(label).with_context(|| format!("labeling {d}"))?;
    Ok(dir.to_path_buf())
}
