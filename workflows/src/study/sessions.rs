//! `study sessions`: the paper's in-session against out-of-session comparison (Sec. 6,
//! real-time reconstruction): train on one donning of the sheet, test on a held-out take of
//! the same donning and on takes of new donnings.

use std::fmt::Write as _;

use stretchcap_learn::{ErrorStats, ModelKind};
use stretchcap_models::load_model;
use stretchcap_stages::training_data::load_training_set;

use super::{Common, Studied, finish, fit_and_eval, paper, preamble, r2, train_and_test};
use crate::eval::evaluate;
use crate::pipeline::prepare_session;
use crate::{Context, Observer, ensure};

/// Arguments of `study sessions`.
#[derive(Debug)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct SessionsArgs {
    /// The scenario (the paper's is the wrist).
    #[cfg_attr(feature = "clap", arg(long, default_value = "wrist"))]
    pub scenario: String,
    /// The donning the model is trained on (and tested on in session).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 1))]
    pub donning: u64,
    /// How many new donnings to test on (donnings `DONNING + 1` on).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 3))]
    pub new_donnings: u64,
    /// Settings the studies share.
    #[cfg_attr(feature = "clap", command(flatten))]
    pub common: Common,
}

/// Frame-weighted pooling of several test sessions' statistics: mean, std and max.
pub fn pooled(stats: &[ErrorStats]) -> (f64, f64, f64, usize) {
    let n: usize = stats.iter().map(|s| s.frames).sum();
    let w = |s: &ErrorStats| s.frames as f64 / n.max(1) as f64;
    let mean: f64 = stats.iter().map(|s| w(s) * s.mean_mm).sum();
    let var: f64 = stats.iter().map(|s| w(s) * (s.std_mm.powi(2) + (s.mean_mm - mean).powi(2))).sum();
    (mean, var.sqrt(), stats.iter().map(|s| s.max_mm).fold(0.0, f64::max), n)
}

/// The in- and out-of-session table.
pub fn sessions_study(a: &SessionsArgs, observer: &dyn Observer) -> crate::Result<Studied> {
    let c = &a.common;
    ensure!(a.donning != 0 && a.new_donnings >= 1, "train on a donning ≥ 1 and test on at least one new one");
    let scenario = &a.scenario;
    let (train_dir, in_dir) = train_and_test(c, scenario, a.donning, observer)?;
    let set = load_training_set(std::slice::from_ref(&train_dir))?;
    let out = train_dir.join("models").join("mlp");
    observer.note(&format!("{scenario}: training the MLP on donning {} ({} rows)", a.donning, set.rows.len()));
    let (inside, train_rows, seconds) = fit_and_eval(c, &set, &train_dir, &in_dir, ModelKind::Mlp, &out)?;
    let model = load_model(&out)?;
    let (_, test_s) = c.lengths(scenario);
    let mut outside = Vec::new();
    for k in 1..=a.new_donnings {
        let donning = a.donning + k;
        let dir = c.work.join(format!("{scenario}-d{donning}-new"));
        let take = c.take(scenario, c.seed + 2000 + k, test_s, donning);
        prepare_session(&take, &dir, c.fresh, observer)?;
        let e = evaluate(&model, &dir).with_context(|| format!("testing on donning {donning}"))?;
        observer.note(&format!("  donning {donning}: mean {:.2} mm, max {:.2} mm", e.stats.mean_mm, e.stats.max_mm));
        outside.push((donning, e.stats));
    }
    let (o_mean, o_std, o_max, o_frames) = pooled(&outside.iter().map(|o| o.1.clone()).collect::<Vec<_>>());
    let ratio = o_mean / inside.mean_mm;
    let (p_in, p_out) = (paper::SESSIONS[0], paper::SESSIONS[1]);
    let mut md = preamble(
        c,
        "In-session against out-of-session error (the paper's Sec. 6, on simulated sessions)",
        &format!(
            "The MLP is trained on donning {} of the {scenario} (seed {}, {} training rows, fitted in {seconds:.0} s), then tested on a held-out take of the same donning (seed {}) and on one take of each of {} new donnings (the sheet taken off and put on again, drawn with the scenario's `[placement]` spreads). The paper: wrist, 2-minute test take.",
            a.donning,
            c.seed,
            train_rows,
            c.seed + 1000,
            a.new_donnings
        ),
    );
    let _ = writeln!(
        md,
        "| case | donning | mean (mm) | std (mm) | max (mm) | test frames | paper mean (mm) | paper max (mm) |"
    );
    let _ = writeln!(md, "|---|---|---:|---:|---:|---:|---:|---:|");
    let mut rows = Vec::new();
    let mut row = |case: &str, donning: String, mean: f64, std: f64, max: f64, frames: usize, p: (&str, f64, f64)| {
        let _ = writeln!(
            md,
            "| {case} | {donning} | {mean:.2} | {std:.2} | {max:.2} | {frames} | {:.2} | {:.2} |",
            p.1, p.2
        );
        rows.push(serde_json::json!({
            "case": case, "scenario": scenario, "donning": donning, "mean_mm": r2(mean), "std_mm": r2(std),
            "max_mm": r2(max), "test_frames": frames, "paper_mean_mm": p.1, "paper_max_mm": p.2,
        }));
    };
    row("in-session", a.donning.to_string(), inside.mean_mm, inside.std_mm, inside.max_mm, inside.frames, p_in);
    for (d, s) in &outside {
        row("out-of-session", d.to_string(), s.mean_mm, s.std_mm, s.max_mm, s.frames, p_out);
    }
    let all = format!("{}–{} pooled", a.donning + 1, a.donning + a.new_donnings);
    row("out-of-session", all, o_mean, o_std, o_max, o_frames, p_out);
    let _ = writeln!(
        md,
        "\nOut-of-session over in-session mean error: **{ratio:.2}x** (the paper: {:.2} / {:.2} = {:.2}x).",
        p_out.1,
        p_in.1,
        p_out.1 / p_in.1
    );
    // The pooled row carries the ratio the paper's comparison is about.
    if let Some(pooled) = rows.last_mut().and_then(|r| r.as_object_mut()) {
        pooled.insert("out_over_in".into(), r2(ratio).into());
        pooled.insert("paper_out_over_in".into(), r2(p_out.1 / p_in.1).into());
    }
    finish(c, "sessions", &md, rows)
}
