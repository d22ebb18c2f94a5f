//! `stretchcap demo`: the whole job on simulated hardware, in one command. A training take
//! and a test take of a scenario go through the real capture path (board emulator on a pty,
//! mocap emulator on UDP loopback, `record`); the training take is labeled and the MLP,
//! linear regression and the SVR are trained on it; the test take is reconstructed live by
//! the MLP while it is recorded, then labeled so every model can be scored on it. The
//! demo replays the test take through the graph to check that the live reconstruction is
//! reproduced exactly, and writes an accuracy table, plots and an HTML report.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use stretchcap_actors::emulators::shipped::load_scenario;
use stretchcap_actors::model_files::load_model;
use stretchcap_actors::stages::training_data::load_training_set;
use stretchcap_learn::ModelKind;
use stretchcap_schemas::streams::{ModelPrediction, ReconstructedMesh, ReconstructionLatency};
use stretchcap_sessions::StreamReader;

use crate::commands::demo_report::{Latency, Report, ReportRow};
use crate::commands::demo_take::{TakeSpec, record_take};
use crate::commands::eval::{error_plot, evaluate};
use crate::commands::pipeline::parse;
use crate::commands::{label, replay, train};

/// Arguments of `demo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scenario (a shipped name or a scenario file); the default is the paper's
    /// cylinder sensor over a flexing elbow.
    #[arg(long, default_value = "elbow")]
    scenario: String,
    /// Seconds of the training take.
    #[arg(long, default_value_t = 150.0)]
    train_s: f64,
    /// Seconds of the test take.
    #[arg(long, default_value_t = 45.0)]
    test_s: f64,
    /// The world's seed (the test take uses seed + 1000).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Where everything goes.
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
    /// The paper-size MLP (3 × 2048 + 1024, up to 300 epochs) instead of the demo-sized one.
    #[arg(long)]
    full: bool,
    /// MLP epochs at most (default: 150, or 300 with `--full`).
    #[arg(long)]
    epochs: Option<usize>,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
}

/// One step's progress bar: a spinner (or a bar over `seconds` of recording).
fn step(quiet: bool, what: &str, seconds: Option<f64>) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = match seconds {
        Some(s) => {
            let b = ProgressBar::new(s.ceil() as u64);
            b.set_style(
                ProgressStyle::with_template("{spinner} {msg} [{bar:30}] {pos}/{len} s")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            b
        }
        None => {
            let b = ProgressBar::new_spinner();
            b.set_style(
                ProgressStyle::with_template("{spinner} {msg} ({elapsed})")
                    .unwrap_or_else(|_| ProgressStyle::default_spinner()),
            );
            b
        }
    };
    bar.set_message(what.to_string());
    bar.enable_steady_tick(Duration::from_millis(120));
    bar
}

/// Runs `f` under a progress bar for `what`; a recording's bar advances with the wall clock.
fn timed<T>(quiet: bool, what: &str, seconds: Option<f64>, f: impl FnOnce() -> anyhow::Result<T>) -> anyhow::Result<T> {
    let bar = step(quiet, what, seconds);
    let started = Instant::now();
    let ticker = seconds.map(|s| {
        let b = bar.clone();
        std::thread::spawn(move || {
            while !b.is_finished() {
                b.set_position((started.elapsed().as_secs_f64().min(s)) as u64);
                std::thread::sleep(Duration::from_millis(200));
            }
        })
    });
    let out = f();
    let took = started.elapsed().as_secs_f64();
    if out.is_ok() {
        bar.finish_with_message(format!("{what}: done in {took:.0} s"));
    } else {
        bar.abandon_with_message(format!("{what}: failed after {took:.0} s"));
    }
    if let Some(t) = ticker {
        let _ = t.join();
    }
    out
}

fn label_session(dir: &Path) -> anyhow::Result<()> {
    let args: label::Args = parse("label", &[dir.display().to_string(), "--fill".into(), "--quiet".into()])?;
    label::run(args).with_context(|| format!("labeling {}", dir.display()))
}

/// Runs `demo`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let loaded = load_scenario(&args.scenario, None)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let layout_file = args.out.join("layout.toml");
    std::fs::write(&layout_file, &loaded.layout_toml).with_context(|| format!("writing {}", layout_file.display()))?;
    let (train_dir, test_dir) = (args.out.join("train"), args.out.join("test"));
    let models = args.out.join("models");
    let q = args.quiet;
    let started = Instant::now();

    let take = |dir: &Path, seed: u64, seconds: f64, model: Option<&Path>| {
        record_take(&TakeSpec { scenario: &args.scenario, seed, seconds, out: dir, model, layout: &layout_file })
    };
    timed(q, "recording the training take (board on a pty, mocap on UDP)", Some(args.train_s), || {
        take(&train_dir, args.seed, args.train_s, None)
    })?;
    timed(q, "labeling the training take's marker tracks", None, || label_session(&train_dir))?;
    let set = load_training_set(std::slice::from_ref(&train_dir))?;
    if set.rows.len() < 50 {
        bail!("the training take gave {} usable rows; record longer (--train-s)", set.rows.len());
    }
    let (hidden, epochs) = if args.full {
        ("2048,2048,2048,1024", args.epochs.unwrap_or(300))
    } else {
        ("256,256,256,128", args.epochs.unwrap_or(150))
    };
    let mut fitted = Vec::new();
    for kind in [ModelKind::Mlp, ModelKind::Linear, ModelKind::Svr] {
        let dir = models.join(kind.as_str());
        let argv: Vec<String> = [
            train_dir.display().to_string(),
            "--model".into(),
            kind.as_str().into(),
            "--out".into(),
            dir.display().to_string(),
            "--hidden".into(),
            hidden.into(),
            "--epochs".into(),
            epochs.to_string(),
            "--patience".into(),
            "25".into(),
            "--fresh".into(),
            "--quiet".into(),
        ]
        .into();
        let a: train::Args = parse("train", &argv)?;
        let what = format!("training the {} on {} rows", kind.as_str(), set.rows.len());
        let t = timed(q, &what, None, || train::train(&a, &set))?;
        fitted.push((kind, t.dir, t.card.fit.seconds));
    }
    let mlp = models.join(ModelKind::Mlp.as_str());
    timed(q, "recording the test take, reconstructed live by the MLP", Some(args.test_s), || {
        take(&test_dir, args.seed + 1000, args.test_s, Some(&mlp))
    })?;
    timed(q, "labeling the test take (the mocap is only the yardstick)", None, || label_session(&test_dir))?;

    let plots = args.out.join("plots");
    std::fs::create_dir_all(&plots).with_context(|| format!("creating {}", plots.display()))?;
    let mut rows = Vec::new();
    for (kind, dir, seconds) in &fitted {
        let model = load_model(dir)?;
        let e = evaluate(&model, &test_dir)?;
        let plot = plots.join(format!("{}-error.svg", kind.as_str()));
        std::fs::write(&plot, error_plot(&e, kind.as_str())).with_context(|| format!("writing {}", plot.display()))?;
        rows.push(ReportRow { model: kind.as_str().into(), stats: e.stats, fit_s: *seconds, plot, dir: dir.clone() });
    }
    let replayed = args.out.join("test-replay");
    let same = timed(q, "replaying the test take through the graph with the MLP", None, || {
        if replayed.exists() {
            std::fs::remove_dir_all(&replayed)?;
        }
        let argv = [
            test_dir.display().to_string(),
            "--out".into(),
            replayed.display().to_string(),
            "--model".into(),
            mlp.display().to_string(),
            "--quiet".into(),
        ];
        let a: replay::Args = parse("replay", &argv)?;
        replay::run(a)?;
        same_reconstruction(&test_dir, &replayed)
    })?;
    let latency = Latency::of(&StreamReader::<ReconstructionLatency>::open(&test_dir)?.read_all()?);
    let report = Report {
        scenario: args.scenario.clone(),
        train_s: args.train_s,
        test_s: args.test_s,
        train_rows: set.rows.len(),
        hidden: hidden.into(),
        rows,
        latency,
        replay_identical: same,
        out: args.out.clone(),
        wall_s: started.elapsed().as_secs_f64(),
    };
    let html = args.out.join("report.html");
    std::fs::write(&html, report.html()).with_context(|| format!("writing {}", html.display()))?;
    let md = args.out.join("accuracy.md");
    std::fs::write(&md, report.markdown()).with_context(|| format!("writing {}", md.display()))?;
    println!("{}", report.text(&train_dir, &test_dir, &models, &html));
    if same.0 != same.1 {
        bail!("the replay did not reproduce the live reconstruction: {} of {} meshes identical", same.0, same.1);
    }
    Ok(())
}

/// How many of the live session's meshes (and predictions) the replay reproduced bit for
/// bit, of how many.
fn same_reconstruction(live: &Path, replayed: &Path) -> anyhow::Result<(usize, usize)> {
    let a = StreamReader::<ReconstructedMesh>::open(live)?.read_all()?;
    let b = StreamReader::<ReconstructedMesh>::open(replayed)?.read_all()?;
    let pa = StreamReader::<ModelPrediction>::open(live)?.read_all()?;
    let pb = StreamReader::<ModelPrediction>::open(replayed)?.read_all()?;
    let bits = |v: &[[f32; 3]]| v.iter().flat_map(|p| p.map(f32::to_bits)).collect::<Vec<u32>>();
    let same = a
        .iter()
        .zip(&b)
        .zip(pa.iter().zip(&pb))
        .filter(|((x, y), (p, r))| {
            x.round_seq == y.round_seq
                && x.host_time_ns == y.host_time_ns
                && bits(&x.vertices_mm) == bits(&y.vertices_mm)
                && bits(&p.markers_mm) == bits(&r.markers_mm)
        })
        .count();
    let total = a.len().max(b.len()).max(pa.len()).max(pb.len());
    Ok((same, total))
}
