//! `study interpolation`: the paper's Table 3: the wrist MLP trained without the rounds whose
//! arm–hand angle lies between γ and β, tested on the whole test take.

use std::fmt::Write as _;
use std::path::Path;

use stretchcap_learn::ModelKind;
use stretchcap_schemas::streams::TruthMocapFrame;
use stretchcap_sensor::Layout;
use stretchcap_sessions::StreamReader;
use stretchcap_stages::training_data::{TrainingSet, load_training_set};

use super::{Common, Studied, finish, fit_and_eval, paper, preamble, r2, train_and_test};
use crate::{Context, Observer, bail};

/// Arguments of `study interpolation`.
#[derive(Debug)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct InterpolationArgs {
    /// The scenario (a bend; its first drive values are flexion and deviation).
    #[cfg_attr(feature = "clap", arg(long, default_value = "wrist"))]
    pub scenario: String,
    /// The (γ, β) limits as `G:B` (`min`/`max` for none), in table order (default: the
    /// paper's ten rows).
    #[cfg_attr(feature = "clap", arg(long, value_delimiter = ','))]
    pub limits: Vec<String>,
    /// Settings the studies share.
    #[cfg_attr(feature = "clap", command(flatten))]
    pub common: Common,
}

/// A marker's rest position in 3D: the flat layout rolled onto its cylinder (or flat).
fn rest_position(layout: &Layout, p: [f64; 2]) -> [f64; 3] {
    use stretchcap_sensor::Topology;
    let roll = |theta: f64, r: f64| [r * theta.cos(), r * theta.sin(), p[1]];
    match layout.topology {
        Topology::Cylinder { x_min, x_max } => {
            let r = (x_max - x_min) / std::f64::consts::TAU;
            roll((p[0] - x_min) / r, r)
        }
        Topology::Wrapped { x_mid, radius } => roll((p[0] - x_mid) / radius, radius),
        Topology::Flat => [p[0], p[1], 0.0],
    }
}

fn angle_deg(u: [f64; 3], v: [f64; 3]) -> f64 {
    let dot = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    let norm = |w: [f64; 3]| (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
    (dot / (norm(u) * norm(v)).max(1e-12)).clamp(-1.0, 1.0).acos().to_degrees()
}

/// The marker pairs the angle is measured between, as the paper does: "a line connecting
/// two markers on the arm and another line connecting two markers on the back of the hand".
/// The arm pair comes from the sheet's near half of markers and the hand pair from its far
/// half (the sheet spans the joint, so these are its two ends), each at least 15 mm apart
/// along the limb, chosen so that the two lines are as parallel as the layout allows at
/// rest (the straight limb reads α ≈ 0), then as long.
pub fn angle_markers(layout: &Layout) -> Option<([usize; 2], [usize; 2])> {
    let pts: Vec<(usize, [f64; 2])> =
        layout.markers.iter().enumerate().map(|(i, &c)| (i, layout.cells[c].centroid)).collect();
    if pts.len() < 4 {
        return None;
    }
    let mut by_y = pts.clone();
    by_y.sort_by(|a, b| a.1[1].total_cmp(&b.1[1]));
    let half = (by_y.len() / 2).max(2);
    let pairs = |group: &[(usize, [f64; 2])]| -> Vec<([usize; 2], [f64; 3], f64)> {
        let mut out = Vec::new();
        for (k, a) in group.iter().enumerate() {
            for b in &group[k + 1..] {
                let (lo, hi) = if a.1[1] <= b.1[1] { (a, b) } else { (b, a) };
                let along = hi.1[1] - lo.1[1];
                if along >= 15.0 {
                    let (p, q) = (rest_position(layout, lo.1), rest_position(layout, hi.1));
                    out.push(([lo.0, hi.0], [q[0] - p[0], q[1] - p[1], q[2] - p[2]], along));
                }
            }
        }
        out
    };
    let (arms, hands) = (pairs(&by_y[..half]), pairs(&by_y[by_y.len() - half..]));
    let mut best: Option<(f64, [usize; 2], [usize; 2])> = None;
    for (a, u, la) in &arms {
        for (h, v, lh) in &hands {
            let score = angle_deg(*u, *v) - 0.02 * la.min(*lh);
            if best.is_none_or(|b| score < b.0) {
                best = Some((score, *a, *h));
            }
        }
    }
    best.map(|b| (b.1, b.2))
}

/// The angle between the two marker lines at each row, degrees, from the rows' marker
/// positions (the regressor's targets).
fn marker_angles(set: &TrainingSet, arm: [usize; 2], hand: [usize; 2]) -> Vec<f64> {
    let m = set.rows.n_markers;
    (0..set.rows.len())
        .map(|r| {
            let p = |k: usize| {
                let t = &set.rows.targets[(r * m + k) * 3..(r * m + k) * 3 + 3];
                [f64::from(t[0]), f64::from(t[1]), f64::from(t[2])]
            };
            let line = |[a, b]: [usize; 2]| {
                let (a, b) = (p(a), p(b));
                [b[0] - a[0], b[1] - a[1], b[2] - a[2]]
            };
            angle_deg(line(arm), line(hand))
        })
        .collect()
}

/// The true bend angle at each row: `hypot(flexion, deviation)` of the true pose nearest
/// the row's time.
fn true_angles(dir: &Path, set: &TrainingSet) -> crate::Result<Vec<f64>> {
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

fn shown(v: Option<f64>, none: &str) -> String {
    v.map_or(none.to_string(), |v| format!("{v:.0}"))
}

/// Rows whose angle is below γ or above β.
fn kept(alpha: &[f64], gamma: Option<f64>, beta: Option<f64>) -> Vec<usize> {
    (0..alpha.len())
        .filter(|&r| {
            let a = alpha[r];
            match (gamma, beta) {
                (None, None) => true,
                (Some(g), None) => a < g,
                (None, Some(b)) => a > b,
                (Some(g), Some(b)) => a < g || a > b,
            }
        })
        .collect()
}

/// The interpolation table.
pub fn interpolation(a: &InterpolationArgs, observer: &dyn Observer) -> crate::Result<Studied> {
    let c = &a.common;
    let (train_dir, test_dir) = train_and_test(c, &a.scenario, 0, observer)?;
    let full = load_training_set(std::slice::from_ref(&train_dir))?;
    let Some((arm, hand)) = angle_markers(&full.layout) else {
        bail!("{}: the layout has fewer than four markers to measure an angle between", train_dir.display())
    };
    let alpha = marker_angles(&full, arm, hand);
    let truth = true_angles(&train_dir, &full)?;
    let n = alpha.len().max(1) as f64;
    let bias = alpha.iter().zip(&truth).map(|(a, t)| a - t).sum::<f64>() / n;
    let spread = (alpha.iter().zip(&truth).map(|(a, t)| (a - t - bias).powi(2)).sum::<f64>() / n).sqrt();
    let mut sorted = alpha.clone();
    sorted.sort_by(f64::total_cmp);
    let (lo, hi) = (sorted.first().copied().unwrap_or(0.0), sorted.last().copied().unwrap_or(0.0));
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    observer.note(&format!(
        "{}: α between markers {arm:?} and {hand:?}: {lo:.0}°..{hi:.0}°, median {median:.0}°; α − true = {bias:.1}° ± {spread:.1}°",
        a.scenario
    ));
    let limits: Vec<(Option<f64>, Option<f64>)> = if a.limits.is_empty() {
        paper::INTERPOLATION.iter().map(|r| (r.gamma, r.beta)).collect()
    } else {
        a.limits
            .iter()
            .map(|l| {
                let (g, b) = l.split_once(':').with_context(|| format!("limit {l:?} is not G:B"))?;
                Ok((limit(g)?, limit(b)?))
            })
            .collect::<crate::Result<_>>()?
    };
    let mut md_rows = String::new();
    let mut rows = Vec::new();
    for (i, &(gamma, beta)) in limits.iter().enumerate() {
        let keep = kept(&alpha, gamma, beta);
        let by_truth = kept(&truth, gamma, beta).len();
        let set = TrainingSet {
            rows: full.rows.subset(&keep),
            sensor: full.sensor.clone(),
            layout: full.layout.clone(),
            sessions: full.sessions.clone(),
            counts: full.counts.clone(),
            host_time_ns: keep.iter().map(|&r| full.host_time_ns[r]).collect(),
        };
        let (g, b) = (shown(gamma, "α_min"), shown(beta, "α_max"));
        observer.note(&format!("{}: γ {g}, β {b}: training the MLP on {} of {} rows", a.scenario, keep.len(), n));
        let p = paper::INTERPOLATION.iter().find(|r| r.gamma == gamma && r.beta == beta);
        let dash = |v: Option<String>| v.unwrap_or_else(|| "–".into());
        if keep.len() < 2 {
            // Nothing to train on: the row says so rather than ending the table.
            observer.note("  too few rows to train on");
            let _ = writeln!(
                md_rows,
                "| {g} | {b} | {} | {by_truth} | – | – | {} | {} | {} | – |",
                keep.len(),
                dash(p.map(|p| p.frames.to_string())),
                dash(p.map(|p| format!("{:.2}", p.mean_mm))),
                dash(p.map(|p| format!("{:.2}", p.max_mm))),
            );
            rows.push(serde_json::json!({
                "gamma_deg": gamma, "beta_deg": beta, "training_rows": keep.len(), "fitted_rows": 0,
                "training_rows_by_true_angle": by_truth, "mean_mm": null, "std_mm": null, "max_mm": null,
                "paper_frames": p.map(|p| p.frames), "paper_mean_mm": p.map(|p| p.mean_mm),
                "paper_max_mm": p.map(|p| p.max_mm), "fit_s": null,
            }));
            continue;
        }
        let out = train_dir.join("models").join(format!("interpolation-{i}"));
        let (stats, train_rows, seconds) = fit_and_eval(c, &set, &train_dir, &test_dir, ModelKind::Mlp, &out)?;
        observer.note(&format!("  mean {:.2} mm, max {:.2} mm", stats.mean_mm, stats.max_mm));
        let _ = writeln!(
            md_rows,
            "| {g} | {b} | {} | {} | {:.2} | {:.2} | {} | {} | {} | {seconds:.0} |",
            keep.len(),
            by_truth,
            stats.mean_mm,
            stats.max_mm,
            dash(p.map(|p| p.frames.to_string())),
            dash(p.map(|p| format!("{:.2}", p.mean_mm))),
            dash(p.map(|p| format!("{:.2}", p.max_mm))),
        );
        rows.push(serde_json::json!({
            "gamma_deg": gamma, "beta_deg": beta, "training_rows": keep.len(), "fitted_rows": train_rows,
            "training_rows_by_true_angle": by_truth, "mean_mm": r2(stats.mean_mm), "std_mm": r2(stats.std_mm),
            "max_mm": r2(stats.max_mm), "paper_frames": p.map(|p| p.frames), "paper_mean_mm": p.map(|p| p.mean_mm),
            "paper_max_mm": p.map(|p| p.max_mm), "fit_s": seconds.round(),
        }));
    }
    let (train_s, test_s) = c.lengths(&a.scenario);
    let mut md = preamble(
        c,
        "Interpolation (the paper's Table 3, on simulated sessions)",
        &format!(
            "The {} training session ({train_s:.0} s, seed {}) keeps only rounds whose angle α is below γ or above β; the test session ({test_s:.0} s, seed {}) is fixed. α is measured as the paper does, between the line through markers {} and {} on the arm and the line through markers {} and {} on the hand (from the labeled marker positions); the true bend angle (`hypot(flexion, deviation)`) is the check: α − true = {bias:.1}° ± {spread:.1}° over the training rounds, and the column \"by true angle\" counts the rows the true angle would keep. Over the training rounds α spans {:.0}°..{:.0}° (median {:.0}°).",
            a.scenario,
            c.seed,
            c.seed + 1000,
            arm[0],
            arm[1],
            hand[0],
            hand[1],
            lo,
            hi,
            median
        ),
    );
    let _ = writeln!(
        md,
        "| γ | β | training rows | by true angle | mean (mm) | max (mm) | paper frames | paper mean (mm) | paper max (mm) | fit (s) |"
    );
    let _ = writeln!(md, "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    md.push_str(&md_rows);
    finish(c, "interpolation", &md, rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prototype() -> Layout {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/sensors/prototype-92.toml");
        Layout::from_toml(&std::fs::read_to_string(path).unwrap(), path).unwrap()
    }

    #[test]
    fn the_angle_markers_lie_on_parallel_lines_at_rest() {
        let layout = prototype();
        let (arm, hand) = angle_markers(&layout).expect("four markers");
        let line = |[a, b]: [usize; 2]| {
            let p = rest_position(&layout, layout.cells[layout.markers[a]].centroid);
            let q = rest_position(&layout, layout.cells[layout.markers[b]].centroid);
            [q[0] - p[0], q[1] - p[1], q[2] - p[2]]
        };
        let rest = angle_deg(line(arm), line(hand));
        eprintln!("arm {arm:?}, hand {hand:?}: {rest:.1}° at rest");
        assert!(rest < 10.0, "{rest}° between the lines of a straight limb");
    }
}
