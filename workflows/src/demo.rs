//! `stretchcap demo`: the whole job on simulated hardware, in one command. A training take
//! and a test take of a scenario go through the real capture path (board emulator on a pty,
//! mocap emulator on UDP loopback, `record`); the training take is labeled and the MLP,
//! linear regression and the SVR are trained on it; the test take is reconstructed live by
//! the MLP while it is recorded, then labeled so every model can be scored on it. The
//! demo replays the test take through the graph to check that the live reconstruction is
//! reproduced exactly, and writes an accuracy table, plots and an HTML report.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::{Context, bail};
use stretchcap_emulators::shipped::load_scenario;
use stretchcap_learn::{ModelKind, Precision};
use stretchcap_models::load_model;
use stretchcap_schemas::streams::{ModelPrediction, ReconstructedMesh, ReconstructionLatency};
use stretchcap_sessions::StreamReader;
use stretchcap_stages::training_data::load_training_set;

use crate::demo_figures::{cell_traces, marker_error_map};
use crate::demo_report::{Latency, Report, ReportRow};
use crate::demo_surface::surface_figure;
use crate::demo_take::{TakeSpec, record_take};
use crate::eval::{error_plot, evaluate};
use crate::label::{LabelSpec, label};
use crate::observe::step;
use crate::replay::{ReplaySpec, replay};
use crate::train::{TrainSpec, train};
use crate::{Observer, Quiet};

/// What `demo` runs.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct DemoSpec {
    /// The scenario (a shipped name or a scenario file); the default is the paper's
    /// cylinder sensor over a flexing elbow.
    #[cfg_attr(feature = "clap", arg(long, default_value = "elbow"))]
    pub scenario: String,
    /// Seconds of the training take.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 150.0))]
    pub train_s: f64,
    /// Seconds of the test take.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 45.0))]
    pub test_s: f64,
    /// The world's seed (the test take uses seed + 1000).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 1))]
    pub seed: u64,
    /// Where everything goes.
    #[cfg_attr(feature = "clap", arg(long, default_value = "out/demo"))]
    pub out: PathBuf,
    /// The paper-size MLP (3 × 2048 + 1024, up to 300 epochs) instead of the demo-sized one.
    #[cfg_attr(feature = "clap", arg(long))]
    pub full: bool,
    /// MLP epochs at most (default: 150, or 300 with `--full`).
    #[cfg_attr(feature = "clap", arg(long))]
    pub epochs: Option<usize>,
    /// The precision the MLP predicts in, live and in the scores (`q8`: 8-bit weights,
    /// `docs/learning.md`).
    #[cfg_attr(feature = "clap", arg(long, default_value = "f32"))]
    pub precision: Precision,
    /// No progress bars.
    #[cfg_attr(feature = "clap", arg(long))]
    pub quiet: bool,
}

fn label_session(dir: &Path) -> crate::Result<()> {
    let spec = LabelSpec { session: dir.to_path_buf(), fill: true, quiet: true, ..LabelSpec::default() };
    label(&spec).map(|_| ()).with_context(|| format!("labeling {}", dir.display()))
}

/// Runs the demo, each step told to `observer`; returns the report it wrote, whose
/// `replay_identical` says whether the replay reproduced the live reconstruction.
pub fn demo(args: &DemoSpec, observer: &dyn Observer) -> crate::Result<Report> {
    let loaded = load_scenario(&args.scenario, None)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let layout_file = args.out.join("layout.toml");
    std::fs::write(&layout_file, &loaded.layout_toml).with_context(|| format!("writing {}", layout_file.display()))?;
    let (train_dir, test_dir) = (args.out.join("train"), args.out.join("test"));
    let models = args.out.join("models");
    let started = Instant::now();

    let take = |dir: &Path, seed: u64, seconds: f64, model: Option<&Path>| {
        record_take(&TakeSpec { scenario: &args.scenario, seed, seconds, out: dir, model, layout: &layout_file })
    };
    step(observer, "recording the training take (board on a pty, mocap on UDP)", Some(args.train_s), || {
        take(&train_dir, args.seed, args.train_s, None)
    })?;
    step(observer, "labeling the training take's marker tracks", None, || label_session(&train_dir))?;
    let set = load_training_set(std::slice::from_ref(&train_dir))?;
    if set.rows.len() < 50 {
        bail!("the training take gave {} usable rows; record longer (--train-s)", set.rows.len());
    }
    let (hidden, epochs) = if args.full {
        (vec![2048, 2048, 2048, 1024], args.epochs.unwrap_or(300))
    } else {
        (vec![256, 256, 256, 128], args.epochs.unwrap_or(150))
    };
    let mut fitted = Vec::new();
    for kind in [ModelKind::Mlp, ModelKind::Linear, ModelKind::Svr] {
        let dir = models.join(kind.as_str());
        let a = TrainSpec {
            model: kind,
            out: Some(dir.clone()),
            hidden: hidden.clone(),
            epochs,
            patience: 25,
            fresh: true,
            quiet: true,
            precision: if kind == ModelKind::Mlp { args.precision } else { Precision::F32 },
            ..TrainSpec::new(vec![train_dir.clone()])
        };
        let what = format!("training the {} on {} rows", kind.as_str(), set.rows.len());
        let t = step(observer, &what, None, || train(&a, &set, &Quiet))?;
        fitted.push((kind, t.dir, t.card.fit.seconds));
    }
    let mlp = models.join(ModelKind::Mlp.as_str());
    step(observer, "recording the test take, reconstructed live by the MLP", Some(args.test_s), || {
        take(&test_dir, args.seed + 1000, args.test_s, Some(&mlp))
    })?;
    step(observer, "labeling the test take (the mocap is only the yardstick)", None, || label_session(&test_dir))?;

    let plots = args.out.join("plots");
    std::fs::create_dir_all(&plots).with_context(|| format!("creating {}", plots.display()))?;
    let mut rows = Vec::new();
    for (kind, dir, seconds) in &fitted {
        let model = load_model(dir)?;
        let e = evaluate(&model, &test_dir)?;
        let plot = plots.join(format!("{}-error.svg", kind.as_str()));
        std::fs::write(&plot, error_plot(&e, kind.as_str())?).with_context(|| format!("writing {}", plot.display()))?;
        rows.push(ReportRow { model: kind.as_str().into(), stats: e.stats, fit_s: *seconds, plot, dir: dir.clone() });
    }
    let replayed = args.out.join("test-replay");
    let same = step(observer, "replaying the test take through the graph with the MLP", None, || {
        if replayed.exists() {
            std::fs::remove_dir_all(&replayed)?;
        }
        let a = ReplaySpec {
            session: test_dir.clone(),
            out: replayed.clone(),
            speed: "max".into(),
            layout: None,
            model: Some(mlp.clone()),
            view: None,
            json: false,
            quiet: true,
        };
        replay(&a, &Quiet)?;
        same_reconstruction(&test_dir, &replayed)
    })?;
    let surface = step(observer, "drawing the reconstructed surface", None, || surface_figure(&test_dir, &mlp))?;
    std::fs::write(plots.join("surface.svg"), &surface.svg)
        .with_context(|| format!("writing {}", plots.join("surface.svg").display()))?;
    let mlp_stats =
        &rows.iter().find(|r| r.model == ModelKind::Mlp.as_str()).context("the MLP was not evaluated")?.stats;
    let marker_map_svg = marker_error_map(&test_dir, ModelKind::Mlp.as_str(), mlp_stats)?;
    let cell_traces_svg = cell_traces(&test_dir)?;
    for (name, svg) in [("marker-errors.svg", &marker_map_svg), ("cell-traces.svg", &cell_traces_svg)] {
        std::fs::write(plots.join(name), svg).with_context(|| format!("writing {}", plots.join(name).display()))?;
    }
    let latency = Latency::of(&StreamReader::<ReconstructionLatency>::open(&test_dir)?.read_all()?);
    let report = Report {
        scenario: args.scenario.clone(),
        train_s: args.train_s,
        test_s: args.test_s,
        train_rows: set.rows.len(),
        hidden: {
            let widths = hidden.iter().map(usize::to_string).collect::<Vec<_>>().join(",");
            match args.precision {
                Precision::F32 => widths,
                p => format!("{widths} (predicting in {p})"),
            }
        },
        rows,
        latency,
        replay_identical: same,
        surface,
        marker_map_svg,
        cell_traces_svg,
        out: args.out.clone(),
        wall_s: started.elapsed().as_secs_f64(),
    };
    let html = args.out.join("report.html");
    std::fs::write(&html, report.html()).with_context(|| format!("writing {}", html.display()))?;
    let md = args.out.join("accuracy.md");
    std::fs::write(&md, report.markdown()).with_context(|| format!("writing {}", md.display()))?;
    Ok(report)
}

/// How many of the live session's meshes (and predictions) the replay reproduced bit for
/// bit, of how many.
fn same_reconstruction(live: &Path, replayed: &Path) -> crate::Result<(usize, usize)> {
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
