//! `study predictors`: MLP against linear regression and an RBF SVR per scenario (the
//! paper's Table 2 and Sec. 6's errors).

use std::fmt::Write as _;

use stretchcap_learn::ModelKind;
use stretchcap_stages::training_data::load_training_set;

use super::{Common, Studied, finish, fit_and_eval, paper, preamble, r2, train_and_test};
use crate::Observer;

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
    /// Settings the studies share.
    #[cfg_attr(feature = "clap", command(flatten))]
    pub common: Common,
}

/// The predictor table.
pub fn predictors(a: &PredictorArgs, observer: &dyn Observer) -> crate::Result<Studied> {
    let c = &a.common;
    let hidden = c.hidden.iter().map(ToString::to_string).collect::<Vec<_>>().join(",");
    let mut md_rows = String::new();
    let mut rows = Vec::new();
    for scenario in &a.scenarios {
        let (train_dir, test_dir) = train_and_test(c, scenario, 0, observer)?;
        let set = load_training_set(std::slice::from_ref(&train_dir))?;
        let (train_s, test_s) = c.lengths(scenario);
        let kept = set.counts.first().copied().unwrap_or((0, 0));
        let p = paper::capture(scenario);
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
            let is_mlp = kind == ModelKind::Mlp;
            let paper_mean = p.filter(|_| is_mlp).map(|p| p.mean_mm);
            let paper_max = p.filter(|_| is_mlp).map(|p| p.max_mm);
            let or_dash = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.2}"));
            let _ = writeln!(
                md_rows,
                "| {scenario} | {} | {:.2} | {:.2} | {:.2} | {} | {} | {train_s:.0} / {test_s:.0} | {} of {} | {} | {} | {:.0} |",
                kind.as_str(),
                stats.mean_mm,
                stats.std_mm,
                stats.max_mm,
                or_dash(paper_mean),
                or_dash(paper_max),
                kept.1,
                kept.0,
                train_rows,
                stats.frames,
                seconds
            );
            rows.push(serde_json::json!({
                "scenario": scenario,
                "model": kind.as_str(),
                "hidden": if is_mlp { hidden.clone() } else { String::new() },
                "mean_mm": r2(stats.mean_mm),
                "std_mm": r2(stats.std_mm),
                "max_mm": r2(stats.max_mm),
                "paper_mean_mm": paper_mean,
                "paper_max_mm": paper_max,
                "train_s": train_s,
                "test_s": test_s,
                "train_rounds": kept.0,
                "train_rounds_kept": kept.1,
                "paper_train_frames": p.map(|p| p.train_frames),
                "training_rows": train_rows,
                "test_frames": stats.frames,
                "fit_s": seconds.round(),
            }));
        }
    }
    let mut md = preamble(
        c,
        "Predictor comparison (the paper's Table 2, on simulated sessions)",
        &format!(
            "Each scenario: a training session (seed {}) and a test session (seed {}) of the paper's lengths, simulated and labeled; models fitted on the training session (its last 15 % held out for validation), errors over the test session's measured markers. The paper's MLP errors (Sec. 6) beside ours.",
            c.seed,
            c.seed + 1000
        ),
    );
    let _ = writeln!(
        md,
        "| scenario | model | mean (mm) | std (mm) | max (mm) | paper mean (mm) | paper max (mm) | train / test (s) | training rounds kept | training rows | test frames | fit (s) |"
    );
    let _ = writeln!(md, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    md.push_str(&md_rows);
    finish(c, "predictors", &md, rows)
}
