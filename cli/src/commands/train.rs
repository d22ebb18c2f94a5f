//! `stretchcap train SESSION... --model mlp|linear|svr`: fits a regressor in the trainer
//! stage.

use stretchcap_stages::training_data::load_training_set;
use stretchcap_workflows::train::{TrainSpec, train};

use crate::progress::Bars;

/// Runs `train`.
pub fn run(args: TrainSpec) -> anyhow::Result<()> {
    let set = load_training_set(&args.sessions)?;
    let t = train(&args, &set, &Bars::new(args.quiet || args.json))?;
    let v = t.card.fit.validation.as_ref();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "model": args.model,
                "dir": t.dir,
                "train_rows": t.card.fit.train_rows,
                "validation_rows": t.card.fit.validation_rows,
                "validation_mean_mm": v.map(|s| s.mean_mm),
                "validation_max_mm": v.map(|s| s.max_mm),
                "epochs": t.card.fit.epochs.len(),
                "best_epoch": t.card.regressor.best_epoch,
                "resumed_from_epoch": t.resumed_from,
                "seconds": t.card.fit.seconds,
            }))?
        );
    } else {
        if let Some(e) = t.resumed_from {
            println!("resumed from the checkpoint of epoch {e}");
        }
        println!(
            "{} trained on {} rows ({} validation) in {:.1} s: validation mean {:.2} mm, max {:.2} mm → {}",
            args.model.as_str(),
            t.card.fit.train_rows,
            t.card.fit.validation_rows,
            t.card.fit.seconds,
            v.map_or(f64::NAN, |s| s.mean_mm),
            v.map_or(f64::NAN, |s| s.max_mm),
            t.dir.display()
        );
    }
    Ok(())
}
