//! `stretchcap train SESSION... --model mlp|linear|svr`: fits a regressor in the trainer
//! stage.

use std::path::PathBuf;

use anyhow::{Context as _, bail};
use stretchcap_stages::training_data::load_training_set;
use stretchcap_workflows::train::{TrainSpec, train};

use crate::progress::Bars;

/// Arguments of `train`: the spec, or sessions selected from a lab archive.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// What to fit, on what, and how.
    #[command(flatten)]
    pub spec: TrainSpec,
    /// Train on sessions of this lab archive (`archive push`) instead of session folders.
    #[arg(long)]
    pub archive: Option<String>,
    /// Which of the archive's sessions: SQL over its `sessions` table's columns, e.g.
    /// `subject = 'P3' AND layout_name = 'prototype-92'` (default: every session).
    #[arg(long = "where", requires = "archive")]
    pub predicate: Option<String>,
    /// Where the selected sessions are rebuilt (default: `OUT.sessions` beside `--out`);
    /// sessions already rebuilt there are reused.
    #[arg(long, requires = "archive")]
    pub sessions_dir: Option<PathBuf>,
}

/// Runs `train`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut args_spec = args.spec;
    if let Some(archive) = &args.archive {
        if !args_spec.sessions.is_empty() {
            bail!("give session folders or --archive, not both");
        }
        let Some(out) = args_spec.out.clone() else { bail!("--archive needs --out (the model directory)") };
        let into = args.sessions_dir.clone().unwrap_or_else(|| PathBuf::from(format!("{}.sessions", out.display())));
        let predicate = args.predicate.as_deref().unwrap_or("true");
        args_spec.sessions = stretchcap_workflows::archive::materialize(archive, predicate, &into)
            .with_context(|| format!("selecting `{predicate}` from {archive}"))?;
        if !args_spec.json && !args_spec.quiet {
            println!(
                "{} sessions from {archive} (`{predicate}`), rebuilt in {}",
                args_spec.sessions.len(),
                into.display()
            );
        }
    }
    let args = args_spec;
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
