//! `study predictors`: MLP against linear regression and an RBF SVR per scenario (the
//! paper's Table 2 and Sec. 6's errors).

use std::fmt::Write as _;

use stretchcap_learn::{ErrorStats, ModelKind, Precision};
use stretchcap_stages::training_data::load_training_set;

use super::{Common, Studied, finish, fit_and_eval_model, paper, preamble, r2, train_and_test};
use crate::Observer;
use crate::eval::evaluate;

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
        let kept = set.counts.first().copied().unwrap_or((0, 0));
        let p = paper::capture(scenario);
        for &kind in &a.models {
            observer.note(&format!("{scenario}: training {} on {} rows", kind.as_str(), set.rows.len()));
            let out = train_dir.join("models").join(kind.as_str());
            let (stats, train_rows, seconds, mut model) =
                fit_and_eval_model(c, &set, &train_dir, &test_dir, kind, &out)?;
            let is_mlp = kind == ModelKind::Mlp;
            // The MLP is scored again from the same weights in q8 (issue 22's accuracy cost of
            // the faster prediction); nothing is trained again.
            let mut scored = vec![(Precision::F32, stats)];
            if is_mlp {
                model.regressor.set_precision(Precision::Q8)?;
                scored.push((Precision::Q8, evaluate(&model, &test_dir)?.stats));
            }
            for (precision, stats) in scored {
                let row = Row { scenario, kind, precision, hidden: &hidden, stats: &stats, seconds };
                observer.note(&format!(
                    "{scenario}: {}: mean {:.2} mm, std {:.2}, max {:.2} ({seconds:.0} s)",
                    row.label(),
                    stats.mean_mm,
                    stats.std_mm,
                    stats.max_mm
                ));
                row.push(&mut md_rows, &mut rows, c, kept, train_rows, p);
            }
        }
    }
    let mut md = preamble(
        c,
        "Predictor comparison (the paper's Table 2, on simulated sessions)",
        &format!(
            "Each scenario: a training session (seed {}) and a test session (seed {}) of the paper's lengths, simulated and labeled; models fitted on the training session (its last 15 % held out for validation), errors over the test session's measured markers. The paper's MLP errors (Sec. 6) beside ours. `mlp (q8)` is the same MLP scored again with its weights in 8 bits (`--precision q8`), nothing trained again.",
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

/// One model's scores on one scenario, as a Markdown line and a JSON row.
struct Row<'a> {
    scenario: &'a str,
    kind: ModelKind,
    precision: Precision,
    hidden: &'a str,
    stats: &'a ErrorStats,
    seconds: f64,
}

impl Row<'_> {
    /// The model column: the kind, and `(q8)` for the MLP scored in q8.
    fn label(&self) -> String {
        match self.precision {
            Precision::F32 => self.kind.as_str().to_string(),
            Precision::Q8 => format!("{} (q8)", self.kind.as_str()),
        }
    }

    fn push(
        &self,
        md_rows: &mut String,
        rows: &mut Vec<serde_json::Value>,
        c: &super::Common,
        kept: (usize, usize),
        train_rows: usize,
        p: Option<&paper::PaperCapture>,
    ) {
        let (scenario, stats, seconds) = (self.scenario, self.stats, self.seconds);
        let (train_s, test_s) = c.lengths(scenario);
        let is_mlp = self.kind == ModelKind::Mlp;
        let paper_mean = p.filter(|_| is_mlp).map(|p| p.mean_mm);
        let paper_max = p.filter(|_| is_mlp).map(|p| p.max_mm);
        let or_dash = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.2}"));
        let _ = writeln!(
            md_rows,
            "| {scenario} | {} | {:.2} | {:.2} | {:.2} | {} | {} | {train_s:.0} / {test_s:.0} | {} of {} | {} | {} | {:.0} |",
            self.label(),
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
            "model": self.kind.as_str(),
            "precision": self.precision.as_str(),
            "hidden": if is_mlp { self.hidden.to_string() } else { String::new() },
            "mean_mm": r2(stats.mean_mm),
            "mean_mm_exact": stats.mean_mm,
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
