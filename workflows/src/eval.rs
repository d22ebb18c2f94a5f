//! `stretchcap eval MODEL --session TEST`: a trained model's marker error on a labeled
//! session (measured markers only), as the paper reports it, with an error-over-time plot.

use std::path::{Path, PathBuf};

use crate::Context;
use stretchcap_learn::{ErrorStats, Precision};
use stretchcap_models::{LoadedModel, load_model};
use stretchcap_sessions::Manifest;
use stretchcap_stages::training_data::{load_training_set, sensor_identity, session_layout};

use stretchcap_charts::{ChartError, Series, line_chart};

/// Arguments of `eval`.
#[derive(Debug)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct EvalSpec {
    /// The model directory (or its model.json).
    pub model: PathBuf,
    /// The labeled test session.
    #[cfg_attr(feature = "clap", arg(long))]
    pub session: PathBuf,
    /// Print the result as JSON.
    #[cfg_attr(feature = "clap", arg(long))]
    pub json: bool,
    /// Where the error-over-time plot goes (default: MODEL/eval-SESSION_ID.svg).
    #[cfg_attr(feature = "clap", arg(long))]
    pub plot: Option<PathBuf>,
    /// Predict in this precision instead of the one the model's card names (to measure
    /// what `q8` costs).
    #[cfg_attr(feature = "clap", arg(long))]
    pub precision: Option<Precision>,
}

/// A model's errors on one session.
#[derive(Debug)]
pub struct Evaluation {
    /// The statistics.
    pub stats: ErrorStats,
    /// Each evaluated frame's time from the session's first round, s.
    pub times_s: Vec<f64>,
    /// The test session's id.
    pub session_id: String,
}

/// Evaluates a loaded model on a session.
pub fn evaluate(model: &LoadedModel, session: &Path) -> crate::Result<Evaluation> {
    let manifest = Manifest::read(session).with_context(|| format!("reading {}", session.display()))?;
    let sensor = sensor_identity(&session_layout(session, &manifest)?);
    model.card.check_sensor(&sensor).with_context(|| format!("evaluating on {}", session.display()))?;
    let set = load_training_set(&[session.to_path_buf()])?;
    let rows = &set.rows;
    let predicted = model.regressor.predict(&rows.inputs)?;
    let stats = ErrorStats::compute(&predicted, &rows.targets, &rows.observed, rows.n_markers)?;
    let first = set.host_time_ns.first().copied().unwrap_or(0);
    let times_s = set.host_time_ns.iter().map(|t| t.saturating_sub(first) as f64 * 1e-9).collect();
    Ok(Evaluation { stats, times_s, session_id: set.sessions.first().cloned().unwrap_or_default() })
}

/// The error-over-time picture: every frame's mean marker error and the overall mean.
pub fn error_plot(e: &Evaluation, model: &str) -> Result<String, ChartError> {
    // A frame without a score, and a stretch of time with no frames (rounds the labeler
    // discarded), are gaps in the line, not zeros: NaN breaks it.
    let mut spacing: Vec<f64> = e.times_s.windows(2).map(|w| w[1] - w[0]).collect();
    spacing.sort_by(f64::total_cmp);
    let typical = spacing.get(spacing.len() / 2).copied().unwrap_or(f64::INFINITY);
    let mut frames: Vec<(f64, f64)> = Vec::with_capacity(e.times_s.len());
    for (i, (&t, score)) in e.times_s.iter().zip(&e.stats.per_frame_mean_mm).enumerate() {
        if i > 0 && t - e.times_s[i - 1] > 3.0 * typical {
            frames.push((t, f64::NAN));
        }
        frames.push((t, score.unwrap_or(f64::NAN)));
    }
    let (t0, t1) = (frames.first().map_or(0.0, |p| p.0), frames.last().map_or(1.0, |p| p.0));
    line_chart(
        &format!(
            "{model} on {}: marker error per frame (mean {:.2} mm, max {:.2} mm)",
            e.session_id, e.stats.mean_mm, e.stats.max_mm
        ),
        "time (s)",
        "mean marker error (mm)",
        &[
            Series { label: "per frame".into(), points: frames },
            Series { label: "session mean".into(), points: vec![(t0, e.stats.mean_mm), (t1, e.stats.mean_mm)] },
        ],
    )
}

/// A model scored on a session, and where its error plot went.
#[derive(Debug)]
pub struct Evaluated {
    /// The regressor's kind (`mlp`, `linear`, `svr`).
    pub kind: String,
    /// The precision it predicted in.
    pub precision: Precision,
    /// The scores.
    pub evaluation: Evaluation,
    /// The error-over-time plot.
    pub plot: PathBuf,
    /// The calibrations the model's card records, oldest first.
    pub calibrations: Vec<stretchcap_learn::CalibrationRecord>,
}

/// Scores the model `args.model` on `args.session` and draws its error over time.
pub fn eval(args: &EvalSpec) -> crate::Result<Evaluated> {
    let mut model = load_model(&args.model)?;
    if let Some(p) = args.precision {
        model.regressor.set_precision(p)?;
    }
    let e = evaluate(&model, &args.session)?;
    let kind = model.card.regressor.kind.as_str();
    let plot = args.plot.clone().unwrap_or_else(|| {
        let dir = if args.model.is_dir() {
            args.model.clone()
        } else {
            args.model.parent().map(Path::to_path_buf).unwrap_or_default()
        };
        dir.join(format!("eval-{}.svg", e.session_id))
    });
    std::fs::write(&plot, error_plot(&e, kind)?).with_context(|| format!("writing {}", plot.display()))?;
    Ok(Evaluated {
        kind: kind.to_string(),
        precision: model.regressor.precision(),
        evaluation: e,
        plot,
        calibrations: model.card.calibrations.clone(),
    })
}
