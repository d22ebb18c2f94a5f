//! `study drift`: a long take with the world's baseline drift on, scored in its first and
//! last minutes by the MLP of `study sessions`, with the reconstructor's drift tracking
//! off and on (issue 21).
//!
//! The tracking is the live reconstructor's own [`BaselineTracker`], fed every round of the
//! take in order (labeled or not) with the model's prediction from the round as corrected,
//! as the stage does; each labeled round is then scored with the gains in force when it
//! came in.

use std::fmt::Write as _;

use stretchcap_learn::{Dataset, ErrorStats, ModelKind, Regressor};
use stretchcap_models::load_model;
use stretchcap_reconstruct::{BaselineParams, BaselineTracker, BaselineTrigger};
use stretchcap_schemas::streams::CellFrame;
use stretchcap_sessions::StreamReader;
use stretchcap_stages::training_data::{TrainingSet, load_training_set};

use super::{Common, Studied, finish, fit_and_eval, preamble, r2, train_and_test};
use crate::pipeline::{TakeSpec, prepare_session};
use crate::{Context, Observer, ensure};

/// Arguments of `study drift`.
#[derive(Debug)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct DriftArgs {
    /// The scenario (that of `study sessions`).
    #[cfg_attr(feature = "clap", arg(long, default_value = "wrist"))]
    pub scenario: String,
    /// The donning the model is trained on, and the long take's.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 1))]
    pub donning: u64,
    /// Length of the long take, s.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 1800.0))]
    pub take_s: f64,
    /// Length of the first and the last part scored, s.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 300.0))]
    pub part_s: f64,
    /// The subject's rest pauses in the long take, `EVERY,HOLD` s.
    #[cfg_attr(feature = "clap", arg(long, value_delimiter = ',', default_values_t = [60.0, 5.0]))]
    pub rest_pauses: Vec<f64>,
    /// Settings the studies share.
    #[cfg_attr(feature = "clap", command(flatten))]
    pub common: Common,
}

/// One case's scores on the take's first and last parts.
struct Scored {
    case: &'static str,
    first: ErrorStats,
    last: ErrorStats,
}

/// The drift table.
pub fn drift_study(a: &DriftArgs, observer: &dyn Observer) -> crate::Result<Studied> {
    let c = &a.common;
    ensure!(a.donning != 0, "train on a donning ≥ 1 (that of study sessions)");
    ensure!(
        a.part_s > 0.0 && 2.0 * a.part_s <= a.take_s,
        "two parts of {} s do not fit a take of {} s",
        a.part_s,
        a.take_s
    );
    let &[every_s, hold_s] = a.rest_pauses.as_slice() else {
        crate::bail!("--rest-pauses takes EVERY,HOLD, got {:?}", a.rest_pauses);
    };
    let scenario = &a.scenario;
    let (train_dir, in_dir) = train_and_test(c, scenario, a.donning, observer)?;
    let set = load_training_set(std::slice::from_ref(&train_dir))?;
    let model_dir = train_dir.join("models").join("mlp");
    let (inside, _, _) = fit_and_eval(c, &set, &train_dir, &in_dir, ModelKind::Mlp, &model_dir)?;
    let model = load_model(&model_dir)?;
    let Some(rest_pf) = model.card.expected_rest_pf() else {
        crate::bail!("{}: the model's card has no rest baseline; train it again", model_dir.display());
    };
    let long = c.work.join(format!("{scenario}-d{}-long", a.donning));
    let take =
        TakeSpec { rest_pauses: Some([every_s, hold_s]), ..c.take(scenario, c.seed + 6000, a.take_s, a.donning) };
    observer.note(&format!("{scenario}: a take of {:.0} s with rest pauses ({every_s} s, {hold_s} s)", a.take_s));
    prepare_session(&take, &long, c.fresh, observer)?;
    let test = load_training_set(std::slice::from_ref(&long))?;
    let frames = StreamReader::<CellFrame>::open(&long)
        .and_then(|r| r.read_all())
        .with_context(|| format!("reading the cell frames of {}", long.display()))?;
    let params = BaselineParams { track_drift: true, ..BaselineParams::default() };
    let r = &model.regressor;
    let rest_markers = markers(&r.predict(&to_f32(&rest_pf))?);
    let mut tracker = BaselineTracker::new(r.n_inputs(), params, Some(rest_pf), Some(rest_markers));
    // Every change: from which host time on (exclusive) which gains apply.
    let mut changes: Vec<(u64, Vec<f64>)> = Vec::new();
    let mut counts = [0usize; 3];
    for f in &frames {
        let mut x = f.cells_pf.clone();
        tracker.correct(&mut x);
        let p = markers(&r.predict(&to_f32(&x))?);
        if let Some(Ok(u)) = tracker.observe(f.host_time_ns.0, &f.cells_pf, &p) {
            counts[match u.trigger {
                BaselineTrigger::Rezero => 0,
                BaselineTrigger::Reference => 1,
                BaselineTrigger::Rest => 2,
            }] += 1;
            changes.push((f.host_time_ns.0, u.gains));
        }
    }
    let spread = changes.last().map_or((1.0, 1.0), |(_, g)| {
        g.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(*v), h.max(*v)))
    });
    observer.note(&format!(
        "  {} rounds: the reference set {} time(s), the drift followed {} times; last gains {:.4} to {:.4}",
        frames.len(),
        counts[1],
        counts[2],
        spread.0,
        spread.1
    ));
    let t0 = test.host_time_ns.first().copied().unwrap_or(0);
    let t1 = test.host_time_ns.last().copied().unwrap_or(0);
    let part_ns = (a.part_s * 1e9) as u64;
    let first: Vec<usize> = (0..test.rows.len()).filter(|&i| test.host_time_ns[i] < t0 + part_ns).collect();
    let last: Vec<usize> = (0..test.rows.len()).filter(|&i| test.host_time_ns[i] + part_ns > t1).collect();
    let mut scored = Vec::new();
    for (case, tracked) in [("uncorrected", false), ("drift-tracked", true)] {
        let score =
            |rows: &[usize]| -> crate::Result<ErrorStats> { score_rows(r, &test, rows, tracked.then_some(&changes)) };
        scored.push(Scored { case, first: score(&first)?, last: score(&last)? });
    }
    for s in &scored {
        observer.note(&format!(
            "  {}: first {:.0} s {:.2} mm, last {:.0} s {:.2} mm ({:.2}x)",
            s.case,
            a.part_s,
            s.first.mean_mm,
            a.part_s,
            s.last.mean_mm,
            s.last.mean_mm / s.first.mean_mm
        ));
    }
    let mut md = preamble(
        c,
        "Baseline drift over a long take (on simulated sessions)",
        &format!(
            "The MLP of `study sessions` (trained on donning {} of the {scenario}, seed {}; in-session error {:.2} mm) on one take of {:.0} s of the same donning (seed {}) with the world's baseline drift on, the subject back at rest for {hold_s} s every {every_s} s. Scored on the labeled rounds of its first and its last {:.0} s: as recorded, and with the live reconstructor's drift tracking (each rest moment of {} s whose every prediction lies within {} mm of the model's rest prediction, whose cells hold still (median spread at most {:.0} %) and whose common drift since the last one is at most {:.0} % re-estimates the cells' baselines; the first one sets the reference). The tracker saw {} rounds, set the reference {} time(s) and followed the drift {} times.",
            a.donning,
            c.seed,
            inside.mean_mm,
            a.take_s,
            c.seed + 6000,
            a.part_s,
            params.window_s,
            params.near_rest_mm,
            100.0 * params.still_cells_frac,
            100.0 * params.max_common_step,
            frames.len(),
            counts[1],
            counts[2],
        ),
    );
    let _ = writeln!(
        md,
        "| case | first part mean (mm) | first part max (mm) | last part mean (mm) | last part max (mm) | frames (first, last) | last over first |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|---:|");
    let mut rows = Vec::new();
    for s in &scored {
        let ratio = s.last.mean_mm / s.first.mean_mm;
        let _ = writeln!(
            md,
            "| {} | {:.2} | {:.2} | {:.2} | {:.2} | {}, {} | {ratio:.2}x |",
            s.case, s.first.mean_mm, s.first.max_mm, s.last.mean_mm, s.last.max_mm, s.first.frames, s.last.frames
        );
        rows.push(serde_json::json!({
            "case": s.case, "scenario": scenario, "take_s": a.take_s, "part_s": a.part_s,
            "first_mean_mm": r2(s.first.mean_mm), "first_max_mm": r2(s.first.max_mm), "first_frames": s.first.frames,
            "last_mean_mm": r2(s.last.mean_mm), "last_max_mm": r2(s.last.max_mm), "last_frames": s.last.frames,
            "last_over_first": r2(ratio), "drift_updates": if s.case == "drift-tracked" { counts[2] } else { 0 },
        }));
    }
    finish(c, "drift", &md, rows)
}

fn to_f32(x: &[f64]) -> Vec<f32> {
    x.iter().map(|&v| v as f32).collect()
}

fn markers(p: &[f32]) -> Vec<[f64; 3]> {
    p.chunks_exact(3).map(|c| [f64::from(c[0]), f64::from(c[1]), f64::from(c[2])]).collect()
}

/// The error statistics of `rows` of `set`, each row's inputs multiplied by the gains in
/// force at its host time (`None`: as recorded).
fn score_rows(
    model: &Regressor,
    set: &TrainingSet,
    rows: &[usize],
    changes: Option<&Vec<(u64, Vec<f64>)>>,
) -> crate::Result<ErrorStats> {
    let d = &set.rows;
    let mut sub = Dataset::new(d.n_inputs, d.n_markers);
    for &i in rows {
        let t = set.host_time_ns[i];
        let gains = changes.and_then(|c| c.iter().rev().find(|(at, _)| *at < t)).map(|(_, g)| g);
        let x: Vec<f32> = match gains {
            Some(g) => d.input(i).iter().zip(g).map(|(v, g)| (f64::from(*v) * g) as f32).collect(),
            None => d.input(i).to_vec(),
        };
        let targets: Vec<[f32; 3]> = d.target(i).chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let observed = &d.observed[i * d.n_markers..(i + 1) * d.n_markers];
        sub.push(d.session[i], d.round_seq[i], &x, &targets, observed)?;
    }
    let predicted = model.predict(&sub.inputs)?;
    Ok(ErrorStats::compute(&predicted, &sub.targets, &sub.observed, sub.n_markers)?)
}
