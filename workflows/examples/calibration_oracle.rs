//! How far the output-layer calibration could go: `study calibration`'s wrist model refitted
//! on the first S seconds of each new donning's calibration take at every ridge of a grid,
//! each scored on the donning's test take. The ridge the command chooses (on the take's
//! held-out quarter) is scored beside them, and so is the mean of its prediction and the
//! fine-tune's. Choosing the ridge on the test takes is an oracle: no calibration can know
//! it, so its error is a floor for this method family, not a result (`docs/learning.md`).
//!
//! ```text
//! cargo run --release -p stretchcap-workflows --example calibration_oracle -- out/sessions 20
//! ```
//!
//! WORK is `study calibration`'s folder after a run: the model `wrist-d1-train/models/mlp`,
//! the common rest calibrations `calibrated/dN-rest-3s-common`, the takes `wrist-dN-cal`
//! and `wrist-dN-new` for the new donnings N = 2, 3, 4.

use std::error::Error;
use std::path::{Path, PathBuf};

use stretchcap_learn::refit::{FineTune, fine_tune, output_layer_at, refit_output_layer};
use stretchcap_learn::{Dataset, ErrorStats, Regressor, TrainedMlp};
use stretchcap_models::load_model;
use stretchcap_stages::training_data::load_training_set;
use stretchcap_workflows::calibrate::rows_in_first_seconds;
use stretchcap_workflows::study::pooled;

type Result<T> = std::result::Result<T, Box<dyn Error>>;

const RIDGES: [f64; 11] = [1e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1, 0.3, 1.0, 3.0, 10.0, 100.0];

/// The labeled rows of the first `seconds` of `take`, as `calibrate` reads them.
fn first_seconds(take: &Path, seconds: f64) -> Result<Dataset> {
    let set = load_training_set(&[take.to_path_buf()])?;
    Ok(set.rows.subset(&rows_in_first_seconds(&set.host_time_ns, seconds)))
}

fn stats(predicted: &[f32], test: &Dataset) -> Result<ErrorStats> {
    Ok(ErrorStats::compute(predicted, &test.targets, &test.observed, test.n_markers)?)
}

fn mlp(dir: &Path) -> Result<TrainedMlp> {
    match load_model(dir)?.regressor {
        Regressor::Mlp(m) => Ok(m),
        other => Err(format!("{}: a {} model, not an MLP", dir.display(), other.kind().as_str()).into()),
    }
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let work = PathBuf::from(args.next().ok_or("usage: calibration_oracle WORK [SECONDS]")?);
    let seconds: f64 = args.next().map_or(Ok(20.0), |s| s.parse())?;
    let bases = [("as trained", None), ("rest-calibrated (common, 3 s)", Some("rest-3s-common"))];
    println!("columns: before, output layer at ridge {RIDGES:?}, the ridge chosen, fine-tune, mean of the two");
    for (name, suffix) in bases {
        // Per column (a model), every donning's statistics.
        let mut columns: Vec<Vec<ErrorStats>> = Vec::new();
        for d in 2..=4 {
            let dir = match suffix {
                None => work.join("wrist-d1-train/models/mlp"),
                Some(s) => work.join(format!("calibrated/d{d}-{s}")),
            };
            let m = mlp(&dir)?;
            let cal = first_seconds(&work.join(format!("wrist-d{d}-cal")), seconds)?;
            let test = load_training_set(&[work.join(format!("wrist-d{d}-new"))])?.rows;
            let mut row: Vec<ErrorStats> = vec![stats(&m.predict(&test.inputs)?, &test)?];
            for ridge in RIDGES {
                let refit = output_layer_at(&m, &cal, ridge)?.ok_or("a refit that is not finite")?;
                row.push(stats(&refit.predict(&test.inputs)?, &test)?);
            }
            let (fit, held_out) = cal.split_by_time(0.25)?;
            let chosen = refit_output_layer(&m, &fit, &held_out)?;
            let tuned = fine_tune(&m, &fit, &held_out, FineTune::default())?;
            let (a, b) = (chosen.model.predict(&test.inputs)?, tuned.model.predict(&test.inputs)?);
            let mean: Vec<f32> = a.iter().zip(&b).map(|(x, y)| 0.5 * (x + y)).collect();
            row.extend([stats(&a, &test)?, stats(&b, &test)?, stats(&mean, &test)?]);
            columns.resize(row.len(), Vec::new());
            for (column, s) in columns.iter_mut().zip(&row) {
                column.push(s.clone());
            }
            let means: Vec<String> = row.iter().map(|s| format!("{:.2}", s.mean_mm)).collect();
            println!("{name}, donning {d}: {} (ridge chosen {}, {} steps)", means.join(" "), chosen.ridge, tuned.steps);
        }
        let means: Vec<String> = columns.iter().map(|c| format!("{:.2}", pooled(c).0)).collect();
        println!("{name}, pooled: {}", means.join(" "));
    }
    Ok(())
}
