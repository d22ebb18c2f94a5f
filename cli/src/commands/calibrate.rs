//! `stretchcap calibrate MODEL (--session TAKE [--method M] | --rest TAKE) --out MODEL2`: a
//! model adapted to a new donning.

use stretchcap_workflows::calibrate::{CalibrateSpec, calibrate};

/// Runs `calibrate`.
pub fn run(args: CalibrateSpec) -> anyhow::Result<()> {
    let done = calibrate(&args)?;
    let r = &done.record;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "dir": done.dir,
                "method": r.method,
                "take": r.take,
                "seconds": r.seconds,
                "rows": r.rows,
                "held_out_rms_mm": r.held_out_rms_mm,
            }))?
        );
    } else {
        let fit = r.held_out_rms_mm.map_or(String::new(), |[a, b]| format!("; held-out RMS {a:.2} → {b:.2} mm"));
        println!(
            "calibrated from {} ({:?}, {:.1} s, {} rounds{fit}) into {}",
            r.take,
            r.method,
            r.seconds,
            r.rows,
            done.dir.display()
        );
    }
    Ok(())
}
