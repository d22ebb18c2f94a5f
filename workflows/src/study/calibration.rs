//! `study calibration`: the out-of-session takes of `study sessions` scored by the model as
//! trained, calibrated from a rest take of each new donning, and calibrated from 5, 10, 20
//! and 30 s of a labeled take of it (`calibrate`) by each method.

use std::fmt::Write as _;

use stretchcap_learn::{ErrorStats, ModelKind};
use stretchcap_models::load_model;
use stretchcap_stages::training_data::load_training_set;

use super::{Common, Studied, finish, fit_and_eval, preamble, r2, sessions::pooled, train_and_test};
use crate::calibrate::{CalibrateSpec, MocapMethod, calibrate};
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
    /// The ways a labeled take corrects the model, each run at every length.
    #[cfg_attr(
        feature = "clap",
        arg(long, value_enum, value_delimiter = ',', default_value = "input-affine,output-layer,fine-tune")
    )]
    pub methods: Vec<MocapMethod>,
    /// Seconds of the rest pose a rest calibration uses, each a case; the training
    /// donning's reference take is the longest of them.
    #[cfg_attr(feature = "clap", arg(long, value_delimiter = ',', default_value = "3,5,10"))]
    pub rest_s: Vec<f64>,
    /// Settings the studies share.
    #[cfg_attr(feature = "clap", command(flatten))]
    pub common: Common,
}

/// The per-cell rest calibration against the card's baseline (the training rows nearest
/// rest).
const REST_VS_ROWS: &str = "per-cell-vs-training-rows";
/// The per-cell rest calibration against a rest take of the training donning (`--reference`).
const REST_VS_TAKE: &str = "per-cell-vs-reference-take";
/// The common rest calibration (the default) against that rest take.
const REST_COMMON: &str = "common-vs-reference-take";

/// One case's scores on one new donning.
struct Scored {
    case: &'static str,
    /// The mocap method's name; the case's own for the others.
    method: &'static str,
    seconds: f64,
    donning: u64,
    stats: ErrorStats,
}

/// The calibration table.
pub fn calibration_study(a: &CalibrationArgs, observer: &dyn Observer) -> crate::Result<Studied> {
    let c = &a.common;
    ensure!(a.donning != 0 && a.new_donnings >= 1, "train on a donning ≥ 1 and test on at least one new one");
    ensure!(a.seconds.iter().all(|s| *s > 0.0), "calibration seconds must be positive: {:?}", a.seconds);
    ensure!(!a.methods.is_empty(), "give at least one mocap calibration method");
    ensure!(
        !a.rest_s.is_empty() && a.rest_s.iter().all(|s| *s > 0.0),
        "rest calibration seconds must be positive: {:?}",
        a.rest_s
    );
    let longest_rest = a.rest_s.iter().copied().fold(0.0, f64::max);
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
    let models = c.work.join("calibrated");
    // The rest pose held after the training donning, as a lab records it before the take:
    // the reference the second kind of rest calibration compares each new donning's against.
    let rest_take = |k: u64| -> crate::Result<std::path::PathBuf> {
        let donning = a.donning + k;
        let dir = c.work.join(format!("{scenario}-d{donning}-rest"));
        let still = crate::pipeline::TakeSpec {
            still: true,
            ..c.take(scenario, c.seed + 5000 + k, longest_rest + 2.0, donning)
        };
        prepare_session(&still, &dir, c.fresh, observer)?;
        Ok(dir)
    };
    let referenced = models.join(format!("d{}-reference", a.donning));
    let base = CalibrateSpec {
        model: model_dir.clone(),
        session: None,
        rest: Some(rest_take(0)?),
        reference: true,
        per_cell: false,
        method: MocapMethod::InputAffine,
        seconds: Some(longest_rest),
        out: referenced.clone(),
        json: false,
    };
    calibrate(&base)?;
    let mut scored = Vec::new();
    for k in 1..=a.new_donnings {
        let donning = a.donning + k;
        let test = c.work.join(format!("{scenario}-d{donning}-new"));
        prepare_session(&c.take(scenario, c.seed + 2000 + k, test_s, donning), &test, c.fresh, observer)?;
        let cal = c.work.join(format!("{scenario}-d{donning}-cal"));
        prepare_session(&c.take(scenario, c.seed + 4000 + k, longest + 10.0, donning), &cal, c.fresh, observer)?;
        let rest = rest_take(k)?;
        let eval = |dir: &std::path::Path| -> crate::Result<ErrorStats> {
            let m = load_model(dir)?;
            Ok(evaluate(&m, &test).with_context(|| format!("testing {} on donning {donning}", dir.display()))?.stats)
        };
        let uncal = evaluate(&model, &test).with_context(|| format!("testing on donning {donning}"))?.stats;
        scored.push(Scored { case: "uncalibrated", method: "none", seconds: 0.0, donning, stats: uncal });
        for &rest_s in &a.rest_s {
            let by_rows = models.join(format!("d{donning}-rest-{rest_s}s"));
            let spec = CalibrateSpec {
                rest: Some(rest.clone()),
                reference: false,
                per_cell: true,
                seconds: Some(rest_s),
                out: by_rows.clone(),
                ..base.clone()
            };
            calibrate(&spec)?;
            let stats = eval(&by_rows)?;
            scored.push(Scored { case: "rest", method: REST_VS_ROWS, seconds: rest_s, donning, stats });
            let by_take = models.join(format!("d{donning}-rest-{rest_s}s-vs-reference"));
            calibrate(&CalibrateSpec { model: referenced.clone(), out: by_take.clone(), ..spec.clone() })?;
            let stats = eval(&by_take)?;
            scored.push(Scored { case: "rest", method: REST_VS_TAKE, seconds: rest_s, donning, stats });
            let common = models.join(format!("d{donning}-rest-{rest_s}s-common"));
            let spec =
                CalibrateSpec { model: referenced.clone(), per_cell: false, out: common.clone(), ..spec.clone() };
            calibrate(&spec)?;
            let stats = eval(&common)?;
            scored.push(Scored { case: "rest", method: REST_COMMON, seconds: rest_s, donning, stats });
        }
        for &method in &a.methods {
            for &s in &a.seconds {
                let out = models.join(format!("d{donning}-{}-{s}s", method.name()));
                let spec = CalibrateSpec {
                    session: Some(cal.clone()),
                    rest: None,
                    reference: false,
                    method,
                    seconds: Some(s),
                    out: out.clone(),
                    ..base.clone()
                };
                calibrate(&spec)?;
                scored.push(Scored { case: "mocap", method: method.name(), seconds: s, donning, stats: eval(&out)? });
            }
        }
        for x in scored.iter().filter(|x| x.donning == donning) {
            observer.note(&format!(
                "  donning {donning}, {} ({}) {:.0} s: mean {:.2} mm, max {:.2} mm",
                x.case, x.method, x.seconds, x.stats.mean_mm, x.stats.max_mm
            ));
        }
    }
    let mut md = preamble(
        c,
        "Calibration to a new donning (on simulated sessions)",
        &format!(
            "The MLP of `study sessions` (trained on donning {} of the {scenario}, seed {}) on one test take of each of {} new donnings: as trained; calibrated from the first {:?} s of a take of the rest pose after donning (no mocap; `calibrate --rest`), each cell scaled by its own ratio (`--per-cell`) against the card's rest baseline (the training rows nearest rest) or against the first {longest_rest} s of a rest take of the training donning (`calibrate --rest --reference` first), or every cell by the sheet's common ratio (the default) against that rest take; and calibrated from the first {:?} s of a labeled take of the donning (seed {} + donning offset; `calibrate --session --method M` for each method M). In-session: the held-out take of the training donning. Each mean is pooled over the new donnings, frame-weighted.",
            a.donning,
            c.seed,
            a.new_donnings,
            a.rest_s,
            a.seconds,
            c.seed + 4000
        ),
    );
    let _ =
        writeln!(md, "| case | method | seconds | mean (mm) | std (mm) | max (mm) | test frames | over in-session |");
    let _ = writeln!(md, "|---|---|---:|---:|---:|---:|---:|---:|");
    let mut rows = Vec::new();
    let mut row = |case: &str, method: &str, seconds: f64, stats: (f64, f64, f64, usize), donnings: String| {
        let (mean, std, max, frames) = stats;
        let ratio = mean / inside.mean_mm;
        let _ = writeln!(
            md,
            "| {case} | {method} | {seconds:.0} | {mean:.2} | {std:.2} | {max:.2} | {frames} | {ratio:.2}x |"
        );
        rows.push(serde_json::json!({
            "case": case, "method": method, "scenario": scenario, "donnings": donnings, "seconds": r2(seconds),
            "mean_mm": r2(mean), "std_mm": r2(std), "max_mm": r2(max), "test_frames": frames,
            "over_in_session": r2(ratio),
        }));
    };
    let i = (inside.mean_mm, inside.std_mm, inside.max_mm, inside.frames);
    row("in-session", "none", 0.0, i, a.donning.to_string());
    let new = format!("{}–{}", a.donning + 1, a.donning + a.new_donnings);
    let mut cases: Vec<(&str, &str, f64)> = vec![("uncalibrated", "none", 0.0)];
    for &rest_s in &a.rest_s {
        cases.extend([("rest", REST_VS_ROWS, rest_s), ("rest", REST_VS_TAKE, rest_s), ("rest", REST_COMMON, rest_s)]);
    }
    for m in &a.methods {
        cases.extend(a.seconds.iter().map(|&s| ("mocap", m.name(), s)));
    }
    for (case, method, s) in cases {
        let of: Vec<ErrorStats> = scored
            .iter()
            .filter(|x| x.case == case && x.method == method && x.seconds == s)
            .map(|x| x.stats.clone())
            .collect();
        row(case, method, s, pooled(&of), new.clone());
    }
    let _ = writeln!(md, "\nPer donning:\n");
    let _ = writeln!(md, "| donning | case | method | seconds | mean (mm) | max (mm) |");
    let _ = writeln!(md, "|---|---|---|---:|---:|---:|");
    for x in &scored {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.0} | {:.2} | {:.2} |",
            x.donning, x.case, x.method, x.seconds, x.stats.mean_mm, x.stats.max_mm
        );
    }
    finish(c, "calibration", &md, rows)
}
