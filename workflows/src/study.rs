//! `stretchcap study predictors|interpolation`: the paper's predictor comparison (Table 2)
//! and interpolation table (Table 3), regenerated on simulated sessions with the same
//! simulate → label → train → eval steps a user runs by hand.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::{Context, bail};
use stretchcap_learn::{ErrorStats, ModelKind};
use stretchcap_models::load_model;
use stretchcap_schemas::streams::TruthMocapFrame;
use stretchcap_sessions::StreamReader;
use stretchcap_stages::training_data::{TrainingSet, load_training_set};

use crate::eval::evaluate;
use crate::pipeline::prepare_session;
use crate::train::{TrainSpec, train};
use crate::{Observer, Quiet};

/// Settings both studies share.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct Common {
    /// Simulated seconds of each training session.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 300.0))]
    pub train_s: f64,
    /// Simulated seconds of each test session.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 100.0))]
    pub test_s: f64,
    /// Seed of the training sessions (test sessions use seed + 1000).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 1))]
    pub seed: u64,
    /// Where sessions and models go.
    #[cfg_attr(feature = "clap", arg(long, default_value = "out/study"))]
    pub work: PathBuf,
    /// Re-simulate and re-label even when matching sessions are there.
    #[cfg_attr(feature = "clap", arg(long))]
    pub fresh: bool,
    /// Upper bound on MLP epochs.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 200))]
    pub epochs: usize,
    /// MLP early-stopping patience, epochs.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 30))]
    pub patience: usize,
    /// MLP hidden widths.
    #[cfg_attr(feature = "clap", arg(long, value_delimiter = ',', default_value = "2048,2048,2048,1024"))]
    pub hidden: Vec<usize>,
    /// The Markdown file the table is written to (default: WORK/NAME.md).
    #[cfg_attr(feature = "clap", arg(long))]
    pub out: Option<PathBuf>,
    /// The command line that runs the study, written at the table's head.
    #[cfg_attr(feature = "clap", arg(skip))]
    pub command: String,
}

/// Arguments of `study predictors`.
#[derive(Debug)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct PredictorArgs {
    /// The scenarios, in table order.
    #[cfg_attr(
        feature = "clap",
        arg(long, value_delimiter = ',', default_value = "balloon,biceps,elbow,wrist,forearm")
    )]
    pub scenarios: Vec<String>,
    /// The models, in table order.
    #[cfg_attr(feature = "clap", arg(long, value_delimiter = ',', default_value = "linear,svr,mlp"))]
    pub models: Vec<ModelKind>,
    /// Settings both studies share.
    #[cfg_attr(feature = "clap", command(flatten))]
    pub common: Common,
}

/// Arguments of `study interpolation`.
#[derive(Debug)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct InterpolationArgs {
    /// The scenario (its first drive values must be the bend's flexion and deviation).
    #[cfg_attr(feature = "clap", arg(long, default_value = "wrist"))]
    pub scenario: String,
    /// The (γ, β) limits as `G:B` (`min`/`max` for none), in table order.
    #[cfg_attr(
        feature = "clap",
        arg(
            long,
            value_delimiter = ',',
            default_value = "min:max,60:max,40:max,30:max,20:max,20:30,20:40,min:20,min:30,min:40"
        )
    )]
    pub limits: Vec<String>,
    /// Settings both studies share.
    #[cfg_attr(feature = "clap", command(flatten))]
    pub common: Common,
}

/// A study's table, as written.
#[derive(Debug)]
pub struct Studied {
    /// The Markdown table.
    pub markdown: String,
    /// Where it was written.
    pub path: PathBuf,
}

fn sessions(c: &Common, scenario: &str, observer: &dyn Observer) -> crate::Result<(PathBuf, PathBuf)> {
    let train_dir = c.work.join(format!("{scenario}-train"));
    let test_dir = c.work.join(format!("{scenario}-test"));
    observer.note(&format!(
        "{scenario}: simulating and labeling {:.0} s to train on, {:.0} s to test on",
        c.train_s, c.test_s
    ));
    prepare_session(scenario, c.seed, c.train_s, &train_dir, c.fresh, observer)?;
    prepare_session(scenario, c.seed + 1000, c.test_s, &test_dir, c.fresh, observer)?;
    Ok((train_dir, test_dir))
}

fn train_args(c: &Common, session: &Path, kind: ModelKind, out: &Path) -> TrainSpec {
    TrainSpec {
        model: kind,
        out: Some(out.to_path_buf()),
        epochs: c.epochs,
        patience: c.patience,
        hidden: c.hidden.clone(),
        fresh: true,
        ..TrainSpec::new(vec![session.to_path_buf()])
    }
}

/// One line of a table.
struct Row {
    label: Vec<String>,
    train_rows: usize,
    stats: ErrorStats,
    seconds: f64,
}

fn fit_and_eval(
    c: &Common,
    set: &TrainingSet,
    session: &Path,
    test: &Path,
    kind: ModelKind,
    out: &Path,
) -> crate::Result<(ErrorStats, usize, f64)> {
    let args = train_args(c, session, kind, out);
    let t = train(&args, set, &Quiet)?;
    let model = load_model(&t.dir)?;
    let e = evaluate(&model, test)?;
    Ok((e.stats, t.card.fit.train_rows, t.card.fit.seconds))
}

/// The predictor table (the paper's Table 2).
pub fn predictors(a: &PredictorArgs, observer: &dyn Observer) -> crate::Result<Studied> {
    let c = &a.common;
    let mut rows = Vec::new();
    for scenario in &a.scenarios {
        let (train_dir, test_dir) = sessions(c, scenario, observer)?;
        let set = load_training_set(std::slice::from_ref(&train_dir))?;
        for &kind in &a.models {
            observer.note(&format!("{scenario}: training {} on {} rows", kind.as_str(), set.rows.len()));
            let out = train_dir.join("models").join(kind.as_str());
            let (stats, train_rows, seconds) = fit_and_eval(c, &set, &train_dir, &test_dir, kind, &out)?;
            observer.note(&format!(
                "{scenario}: {}: mean {:.2} mm, std {:.2}, max {:.2} ({seconds:.0} s)",
                kind.as_str(),
                stats.mean_mm,
                stats.std_mm,
                stats.max_mm
            ));
            rows.push(Row { label: vec![scenario.clone(), kind.as_str().into()], train_rows, stats, seconds });
        }
    }
    let mut md = preamble(
        c,
        "Predictor comparison (the paper's Table 2, on simulated sessions)",
        &format!(
            "Each scenario: a {:.0} s training session (seed {}) and a {:.0} s test session (seed {}), simulated, labeled with filling; models fitted on the training session (the last 15 % of it held out for validation), errors over the test session's measured markers.",
            c.train_s,
            c.seed,
            c.test_s,
            c.seed + 1000
        ),
    );
    let _ =
        writeln!(md, "| scenario | model | mean (mm) | std (mm) | max (mm) | training rows | test frames | fit (s) |");
    let _ = writeln!(md, "|---|---|---:|---:|---:|---:|---:|---:|");
    for r in &rows {
        let _ = writeln!(
            md,
            "| {} | {} | {:.2} | {:.2} | {:.2} | {} | {} | {:.0} |",
            r.label[0],
            r.label[1],
            r.stats.mean_mm,
            r.stats.std_mm,
            r.stats.max_mm,
            r.train_rows,
            r.stats.frames,
            r.seconds
        );
    }
    finish(c, "predictors", &md)
}

/// A table's title, the command that made it, what it measured and the MLP's settings.
fn preamble(c: &Common, title: &str, what: &str) -> String {
    format!(
        "# {title}\n\nMade by `{}`.\n\n{what} MLP hidden widths {:?}, at most {} epochs, patience {}.\n\n",
        c.command, c.hidden, c.epochs, c.patience
    )
}

fn finish(c: &Common, name: &str, md: &str) -> crate::Result<Studied> {
    let out = c.out.clone().unwrap_or_else(|| c.work.join(format!("{name}.md")));
    if let Some(p) = out.parent() {
        std::fs::create_dir_all(p).with_context(|| format!("creating {}", p.display()))?;
    }
    std::fs::write(&out, md).with_context(|| format!("writing {}", out.display()))?;
    Ok(Studied { markdown: md.to_string(), path: out })
}

/// The angle between the limb's near and far parts at each row of a simulated bend session:
/// `hypot(flexion, deviation)` of the true pose nearest the row's time.
fn bend_angles(dir: &Path, set: &TrainingSet) -> crate::Result<Vec<f64>> {
    let truth = StreamReader::<TruthMocapFrame>::open(dir)?.read_all()?;
    if truth.first().is_none_or(|t| t.drive.len() < 2) {
        bail!(
            "{}: no true pose with flexion and deviation; the interpolation study needs a bend scenario",
            dir.display()
        );
    }
    Ok(set
        .host_time_ns
        .iter()
        .map(|&t| {
            let i = truth.partition_point(|p| p.host_time_ns.0 < t).min(truth.len() - 1);
            let j = if i > 0 && t - truth[i - 1].host_time_ns.0 < truth[i].host_time_ns.0.saturating_sub(t) {
                i - 1
            } else {
                i
            };
            truth[j].drive[0].hypot(truth[j].drive[1])
        })
        .collect())
}

fn limit(s: &str) -> crate::Result<Option<f64>> {
    match s {
        "min" | "max" => Ok(None),
        v => Ok(Some(v.parse().with_context(|| format!("limit {v:?}"))?)),
    }
}

/// The interpolation table (the paper's Table 3).
pub fn interpolation(a: &InterpolationArgs, observer: &dyn Observer) -> crate::Result<Studied> {
    let c = &a.common;
    let (train_dir, test_dir) = sessions(c, &a.scenario, observer)?;
    let full = load_training_set(std::slice::from_ref(&train_dir))?;
    let alpha = bend_angles(&train_dir, &full)?;
    let mut rows = Vec::new();
    for (i, l) in a.limits.iter().enumerate() {
        let (g, b) = l.split_once(':').with_context(|| format!("limit {l:?} is not G:B"))?;
        let (gamma, beta) = (limit(g)?, limit(b)?);
        let keep: Vec<usize> = (0..full.rows.len())
            .filter(|&r| {
                let a = alpha[r];
                match (gamma, beta) {
                    (None, None) => true,
                    (Some(g), None) => a < g,
                    (None, Some(b)) => a > b,
                    (Some(g), Some(b)) => a < g || a > b,
                }
            })
            .collect();
        let set = TrainingSet {
            rows: full.rows.subset(&keep),
            sensor: full.sensor.clone(),
            layout: full.layout.clone(),
            sessions: full.sessions.clone(),
            counts: full.counts.clone(),
            host_time_ns: keep.iter().map(|&r| full.host_time_ns[r]).collect(),
        };
        observer.note(&format!(
            "{}: γ {g}, β {b}: training the MLP on {} of {} rows",
            a.scenario,
            keep.len(),
            full.rows.len()
        ));
        let out = train_dir.join("models").join(format!("interpolation-{i}"));
        let (stats, train_rows, seconds) = fit_and_eval(c, &set, &train_dir, &test_dir, ModelKind::Mlp, &out)?;
        observer.note(&format!("  mean {:.2} mm, max {:.2} mm", stats.mean_mm, stats.max_mm));
        rows.push(Row { label: vec![g.to_string(), b.to_string()], train_rows, stats, seconds });
    }
    let mut md = preamble(
        c,
        "Interpolation (the paper's Table 3, on simulated sessions)",
        &format!(
            "The {} training session ({:.0} s, seed {}) keeps only rounds whose bend angle α (between the limb's near and far parts, `hypot(flexion, deviation)` of the true pose) is below γ or above β; the test session ({:.0} s, seed {}) is fixed.",
            a.scenario,
            c.train_s,
            c.seed,
            c.test_s,
            c.seed + 1000
        ),
    );
    let _ = writeln!(md, "| γ | β | training rows | mean (mm) | max (mm) | fit (s) |");
    let _ = writeln!(md, "|---:|---:|---:|---:|---:|---:|");
    for r in &rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.2} | {:.2} | {:.0} |",
            r.label[0], r.label[1], r.train_rows, r.stats.mean_mm, r.stats.max_mm, r.seconds
        );
    }
    finish(c, "interpolation", &md)
}
