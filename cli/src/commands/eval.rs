//! `stretchcap eval MODEL --session TEST`: a model's marker error on a labeled session.

use stretchcap_workflows::eval::{EvalSpec, eval};

/// Runs `eval`.
pub fn run(args: EvalSpec) -> anyhow::Result<()> {
    let done = eval(&args)?;
    let (kind, e, plot) = (&done.kind, &done.evaluation, &done.plot);
    let s = &e.stats;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "model": kind,
                "precision": done.precision,
                "session": e.session_id,
                "frames": s.frames,
                "samples": s.samples,
                "mean_mm": s.mean_mm,
                "std_mm": s.std_mm,
                "max_mm": s.max_mm,
                "per_marker_mean_mm": s.per_marker_mean_mm,
                "calibrations": done.calibrations,
                "plot": plot,
            }))?
        );
    } else {
        println!(
            "{kind} ({}) on {}: {} frames, {} marker samples: mean {:.2} mm, std {:.2} mm, max {:.2} mm (plot: {})",
            done.precision,
            e.session_id,
            s.frames,
            s.samples,
            s.mean_mm,
            s.std_mm,
            s.max_mm,
            plot.display()
        );
        for c in &done.calibrations {
            println!("  calibrated from {} ({:?}, {:.1} s, {} rounds)", c.take, c.method, c.seconds, c.rows);
        }
    }
    Ok(())
}
