//! `stretchcap study predictors|sessions|interpolation|calibration|drift`: the paper's
//! predictor comparison (Table 2), its in- and out-of-session comparison, its interpolation
//! table (Table 3), the out-of-session takes calibrated and a long take's drift (issue 21),
//! regenerated on simulated sessions with the same simulate → label → train → eval steps a
//! user runs by hand. Each writes its table as Markdown, the command first, and as JSON
//! beside it (`command` and `rows`).

mod calibration;
mod drift;
mod interpolation;
pub mod paper;
mod predictors;
mod sessions;

pub use calibration::{CalibrationArgs, calibration_study};
pub use drift::{DriftArgs, drift_study};
pub use interpolation::{InterpolationArgs, interpolation};
pub use predictors::{PredictorArgs, predictors};
pub use sessions::{SessionsArgs, pooled, sessions_study};

use std::path::{Path, PathBuf};

use crate::Context;
use stretchcap_learn::{ErrorStats, ModelKind};
use stretchcap_models::{LoadedModel, load_model};
use stretchcap_stages::training_data::TrainingSet;

use crate::eval::evaluate;
use crate::pipeline::{TakeSpec, prepare_session};
use crate::train::{TrainSpec, train};
use crate::{Observer, Quiet};

/// Which takes the labeler fills from its proxy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Fill {
    /// As the paper: only the elbow, whose fold hid too many markers.
    Paper,
    /// Every take.
    Always,
    /// No take.
    Never,
}

impl Fill {
    /// Whether takes of `scenario` are filled.
    pub fn fills(self, scenario: &str) -> bool {
        match self {
            Fill::Paper => scenario == "elbow",
            Fill::Always => true,
            Fill::Never => false,
        }
    }
}

/// Settings both studies share.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct Common {
    /// Simulated seconds of each training session (default: the paper's session for the
    /// scenario, else 300).
    #[cfg_attr(feature = "clap", arg(long))]
    pub train_s: Option<f64>,
    /// Simulated seconds of each test session (default: the paper's, else 100).
    #[cfg_attr(feature = "clap", arg(long))]
    pub test_s: Option<f64>,
    /// Which takes the labeler fills from its proxy.
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value_t = Fill::Paper))]
    pub fill: Fill,
    /// Seed of the training sessions (test sessions use seed + 1000).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 1))]
    pub seed: u64,
    /// Where sessions and models go.
    #[cfg_attr(feature = "clap", arg(long, default_value = "out/study"))]
    pub work: PathBuf,
    /// Re-simulate, re-label and re-train even when matching sessions and models are there
    /// (without it, a run again keeps finished models and resumes MLP checkpoints).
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

/// A study's table, as written.
#[derive(Debug)]
pub struct Studied {
    /// The Markdown table.
    pub markdown: String,
    /// Where it was written.
    pub path: PathBuf,
    /// Where its JSON went.
    pub json: PathBuf,
}

impl Common {
    /// The training and test lengths for `scenario`, s.
    pub fn lengths(&self, scenario: &str) -> (f64, f64) {
        let paper = paper::capture(scenario);
        (
            self.train_s.unwrap_or(paper.map_or(300.0, |p| p.train_s)),
            self.test_s.unwrap_or(paper.map_or(100.0, |p| p.test_s)),
        )
    }

    /// A take of `scenario` for this study.
    fn take(&self, scenario: &str, seed: u64, duration_s: f64, donning: u64) -> TakeSpec {
        TakeSpec { donning, fill: self.fill.fills(scenario), ..TakeSpec::new(scenario, seed, duration_s) }
    }
}

/// The training session (seed `c.seed`) and the test session (seed `c.seed + 1000`) of
/// `scenario`, both of donning `donning`, prepared under `c.work`.
fn train_and_test(
    c: &Common,
    scenario: &str,
    donning: u64,
    observer: &dyn Observer,
) -> crate::Result<(PathBuf, PathBuf)> {
    let (train_s, test_s) = c.lengths(scenario);
    let tag = if donning == 0 { String::new() } else { format!("-d{donning}") };
    let train_dir = c.work.join(format!("{scenario}{tag}-train"));
    let test_dir = c.work.join(format!("{scenario}{tag}-test"));
    observer.note(&format!("{scenario}: simulating and labeling {train_s:.0} s to train on, {test_s:.0} s to test on"));
    prepare_session(&c.take(scenario, c.seed, train_s, donning), &train_dir, c.fresh, observer)?;
    prepare_session(&c.take(scenario, c.seed + 1000, test_s, donning), &test_dir, c.fresh, observer)?;
    Ok((train_dir, test_dir))
}

fn train_args(c: &Common, session: &Path, kind: ModelKind, out: &Path) -> TrainSpec {
    TrainSpec {
        model: kind,
        out: Some(out.to_path_buf()),
        epochs: c.epochs,
        patience: c.patience,
        hidden: c.hidden.clone(),
        // A study run again keeps what an earlier run finished and resumes what it left
        // half done (a checkpoint resumes only the same rows and settings); `--fresh`
        // trains everything anew.
        fresh: c.fresh,
        reuse: !c.fresh,
        ..TrainSpec::new(vec![session.to_path_buf()])
    }
}

fn fit_and_eval(
    c: &Common,
    set: &TrainingSet,
    session: &Path,
    test: &Path,
    kind: ModelKind,
    out: &Path,
) -> crate::Result<(ErrorStats, usize, f64)> {
    let (stats, rows, seconds, _) = fit_and_eval_model(c, set, session, test, kind, out)?;
    Ok((stats, rows, seconds))
}

/// [`fit_and_eval`], also handing back the model as loaded.
fn fit_and_eval_model(
    c: &Common,
    set: &TrainingSet,
    session: &Path,
    test: &Path,
    kind: ModelKind,
    out: &Path,
) -> crate::Result<(ErrorStats, usize, f64, LoadedModel)> {
    let args = train_args(c, session, kind, out);
    let t = train(&args, set, &Quiet)?;
    let model = load_model(&t.dir)?;
    let e = evaluate(&model, test)?;
    Ok((e.stats, t.card.fit.train_rows, t.card.fit.seconds, model))
}

/// A table's head: the command that made it (the first line), its title, what it measured
/// and the MLP's settings.
fn preamble(c: &Common, title: &str, what: &str) -> String {
    format!(
        "Made by `{}`.\n\n# {title}\n\n{what} MLP hidden widths {:?}, at most {} epochs, patience {}; takes filled: {:?}.\n\n",
        c.command, c.hidden, c.epochs, c.patience, c.fill
    )
}

/// Writes `md` to the study's Markdown file and `rows` beside it as JSON
/// (`{"command": ..., "rows": [...]}`).
fn finish(c: &Common, name: &str, md: &str, rows: Vec<serde_json::Value>) -> crate::Result<Studied> {
    let out = c.out.clone().unwrap_or_else(|| c.work.join(format!("{name}.md")));
    if let Some(p) = out.parent() {
        std::fs::create_dir_all(p).with_context(|| format!("creating {}", p.display()))?;
    }
    std::fs::write(&out, md).with_context(|| format!("writing {}", out.display()))?;
    let json = out.with_extension("json");
    let doc = serde_json::json!({ "command": c.command, "rows": rows });
    std::fs::write(&json, serde_json::to_string_pretty(&doc)? + "\n")
        .with_context(|| format!("writing {}", json.display()))?;
    Ok(Studied { markdown: md.to_string(), path: out, json })
}

/// A figure rounded to two decimals for the JSON rows (as the Markdown shows it).
fn r2(v: f64) -> f64 {
    (v * 100.0).round() / 100.0
}
