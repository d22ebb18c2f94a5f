//! `study calibration`: the out-of-session takes of `study sessions` scored by the model as
//! trained, calibrated from a rest take of each new donning, and calibrated from 5, 10, 20
//! and 30 s of a labeled take of it (`calibrate`).

use std::fmt::Write as _;

use stretchcap_learn::{ErrorStats, ModelKind};
use stretchcap_models::load_model;
use stretchcap_stages::training_data::load_training_set;

use super::{Common, Studied, finish, fit_and_eval, preamble, r2, sessions::pooled, train_and_test};
use crate::calibrate::{CalibrateSpec, calibrate};
use crate::eval::evaluate;
use crate::pipeline::prepare_session;
use crate::{Context, Observer, ensure};

/// Arguments of `study calibration`.
#[derive(Debug)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct CalibrationArgs {
    /// The scenario (the paper's out-of-session case is the wrist).
    #[cfg_attr(feature = "clap", arg(long, default_value = "wrist"))]
    pub scenario: String,
    /// The donning the model is trained on.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 1))]
    pub donning: u64,
    /// How many new donnings (donnings `DONNING + 1` on; their test takes are those of
    /// `study sessions`).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 3))]
    pub new_donnings: u64,
    /// Seconds of labeled take each mocap calibration uses.
    #[cfg_attr(feature = "clap", arg(long, value_delimiter = ',', default_value = "5,10,20,30"))]
    pub seconds: Vec<f64>,
    /// Seconds of the rest pose a rest calibration uses.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 3.0))]
    pub rest_s: f64,
    /// Settings the studies share.
    #[cfg_attr(feature = "clap", command(flatten))]
    pub common: Common,
}

/// One case's scores on one new donning.
struct Scored {
    case: &'static str,
    seconds: f64,
    donning: u64,
    stats: ErrorStats,
}

/// The calibration table.
pub fn calibration_study(a: &CalibrationArgs, observer: &dyn Observer) -> crate::Result<Studied> {
    let c = &a.common;
    ensure!(a.donning != 0 && a.new_donnings >= 1, "train on a donning ≥ 1 and test on at least one new one");
    ensure!(a.seconds.iter().all(|s| *s > 0.0), "calibration seconds must be positive: {:?}", a.seconds);
    let scenario = &a.scenario;
    let (train_dir, in_dir) = train_and_test(c, scenario, a.donning, observer)?;
    let set = load_training_set(std::slice::from_ref(&train_dir))?;
    let model_dir = train_dir.join("models").join("mlp");
    observer.note(&format!("{scenario}: the MLP of donning {} ({} rows)", a.donning, set.rows.len()));
    let (mut inside, _, _) = fit_and_eval(c, &set, &train_dir, &in_dir, ModelKind::Mlp, &model_dir)?;
    if load_model(&model_dir)?.card.rest_cells_pf.is_none() {
        // A model from before cards recorded the rest baseline: the same fit again, which
        // the seed makes the same network, now with it.
        observer.note(&format!("{}: trained before the rest baseline; training again", model_dir.display()));
        let again = Common { fresh: true, ..c.clone() };
        inside = fit_and_eval(&again, &set, &train_dir, &in_dir, ModelKind::Mlp, &model_dir)?.0;
    }
    let model = load_model(&model_dir)?;
    let (_, test_s) = c.lengths(scenario);
    let longest = a.seconds.iter().copied().fold(0.0, f64::max);
    let mut scored = Vec::new();
    for k in 1..=a.new_donnings {
        let donning = a.donning + k;
        let test = c.work.join(format!("{scenario}-d{donning}-new"));
        prepare_session(&c.take(scenario, c.seed + 2000 + k, test_s, donning), &test, c.fresh, observer)?;
        let cal = c.work.join(format!("{scenario}-d{donning}-cal"));
        prepare_session(&c.take(scenario, c.seed + 4000 + k, longest + 10.0, donning), &cal, c.fresh, observer)?;
        let rest = c.work.join(format!("{scenario}-d{donning}-rest"));
        let still =
            crate::pipeline::TakeSpec { still: true, ..c.take(scenario, c.seed + 5000 + k, a.rest_s + 2.0, donning) };
        prepare_session(&still, &rest, c.fresh, observer)?;
        let eval = |dir: &std::path::Path| -> crate::Result<ErrorStats> {
            let m = load_model(dir)?;
            Ok(evaluate(&m, &test).with_context(|| format!("testing {} on donning {donning}", dir.display()))?.stats)
        };
        let uncal = evaluate(&model, &test).with_context(|| format!("testing on donning {donning}"))?.stats;
        scored.push(Scored { case: "uncalibrated", seconds: 0.0, donning, stats: uncal });
        let models = c.work.join("calibrated");
        let by_rest = models.join(format!("d{donning}-rest"));
        let spec = CalibrateSpec {
            model: model_dir.clone(),
            session: None,
            rest: Some(rest.clone()),
            seconds: Some(a.rest_s),
            out: by_rest.clone(),
            json: false,
        };
        let r = calibrate(&spec)?;
        scored.push(Scored { case: "rest", seconds: r.record.seconds, donning, stats: eval(&by_rest)? });
        for &s in &a.seconds {
            let out = models.join(format!("d{donning}-mocap-{s}s"));
            let spec = CalibrateSpec {
                session: Some(cal.clone()),
                rest: None,
                seconds: Some(s),
                out: out.clone(),
                ..spec.clone()
            };
            calibrate(&spec)?;
            scored.push(Scored { case: "mocap", seconds: s, donning, stats: eval(&out)? });
        }
        for x in scored.iter().filter(|x| x.donning == donning) {
            observer.note(&format!(
                "  donning {donning}, {} {:.0} s: mean {:.2} mm, max {:.2} mm",
                x.case, x.seconds, x.stats.mean_mm, x.stats.max_mm
            ));
        }
    }
    let mut md = preamble(
        c,
        "Calibration to a new donning (on simulated sessions)",
        &format!(
            "The MLP of `study sessions` (trained on donning {} of the {scenario}, seed {}) on one test take of each of {} new donnings: as trained; calibrated from {} s of a take of the rest pose after donning (no mocap; `calibrate --rest`); and calibrated from the first {:?} s of a labeled take of the donning (seed {} + donning offset; `calibrate --session`). In-session: the held-out take of the training donning. Each mean is pooled over the new donnings, frame-weighted.",
            a.donning,
            c.seed,
            a.new_donnings,
            a.rest_s,
            a.seconds,
            c.seed + 4000
        ),
    );
    let _ = writeln!(md, "| case | seconds | mean (mm) | std (mm) | max (mm) | test frames | over in-session |");
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|---:|");
    let mut rows = Vec::new();
    let mut row = |case: &str, seconds: f64, mean: f64, std: f64, max: f64, frames: usize, donnings: String| {
        let ratio = mean / inside.mean_mm;
        let _ = writeln!(md, "| {case} | {seconds:.0} | {mean:.2} | {std:.2} | {max:.2} | {frames} | {ratio:.2}x |");
        rows.push(serde_json::json!({
            "case": case, "scenario": scenario, "donnings": donnings, "seconds": r2(seconds), "mean_mm": r2(mean),
            "std_mm": r2(std), "max_mm": r2(max), "test_frames": frames, "over_in_session": r2(ratio),
        }));
    };
    let (i_mean, i_std, i_max, i_frames) = (inside.mean_mm, inside.std_mm, inside.max_mm, inside.frames);
    row("in-session", 0.0, i_mean, i_std, i_max, i_frames, a.donning.to_string());
    let new = format!("{}–{}", a.donning + 1, a.donning + a.new_donnings);
    let mut cases: Vec<(&str, f64)> = vec![("uncalibrated", 0.0), ("rest", a.rest_s)];
    cases.extend(a.seconds.iter().map(|&s| ("mocap", s)));
    for (case, s) in cases {
        let of: Vec<ErrorStats> = scored
            .iter()
            .filter(|x| x.case == case && (case != "mocap" || x.seconds == s))
            .map(|x| x.stats.clone())
            .collect();
        let (mean, std, max, frames) = pooled(&of);
        row(case, s, mean, std, max, frames, new.clone());
    }
    let _ = writeln!(md, "\nPer donning:\n");
    let _ = writeln!(md, "| donning | case | seconds | mean (mm) | max (mm) |");
    let _ = writeln!(md, "|---|---|---:|---:|---:|");
    for x in &scored {
        let _ = writeln!(
            md,
            "| {} | {} | {:.0} | {:.2} | {:.2} |",
            x.donning, x.case, x.seconds, x.stats.mean_mm, x.stats.max_mm
        );
    }
    finish(c, "calibration", &md, rows)
}
