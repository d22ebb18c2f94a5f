//! `stretchcap train SESSION... --model mlp|linear|svr`: fits a regressor on labeled
//! sessions in the trainer stage. The model directory is itself a session (its manifest holds
//! the resolved settings; `training_epochs` records every epoch) with `model.json` and
//! `weights.safetensors` beside it; a crashed MLP run resumes from `checkpoint/`.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use stretchcap_actors::model_files::{CARD_FILE, CHECKPOINT_DIR, remove_checkpoint, save_model};
use stretchcap_actors::stages::trainer::{CheckpointPlan, Train, TrainJob, TrainOutcome, TrainerArgs, TrainerStage};
use stretchcap_actors::stages::training_data::{TrainingSet, load_training_set};
use stretchcap_actors::{Spawner, SystemClock};
use stretchcap_config::SessionConfig;
use stretchcap_learn::{AdamParams, CARD_VERSION, MlpConfig, ModelCard, ModelKind, SvrParams, default_grid};
use stretchcap_schemas::streams::TrainingEpoch;
use stretchcap_sessions::{Anchors, FlushPolicy, Manifest, Session};

/// Arguments of `train`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// Labeled sessions to train on (all of the same sensor).
    #[arg(required = true)]
    pub sessions: Vec<PathBuf>,
    /// Which regressor.
    #[arg(long, default_value = "mlp")]
    pub model: ModelKind,
    /// The model directory (default: SESSION/models/KIND in the first session).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Upper bound on MLP epochs.
    #[arg(long, default_value_t = 300)]
    pub epochs: usize,
    /// Stop when validation has not improved for this many epochs.
    #[arg(long, default_value_t = 30)]
    pub patience: usize,
    /// MLP hidden widths (the paper: 2048,2048,2048,1024).
    #[arg(long, value_delimiter = ',', default_value = "2048,2048,2048,1024")]
    pub hidden: Vec<usize>,
    /// Mini-batch size.
    #[arg(long, default_value_t = 256)]
    pub batch: usize,
    /// Adam's learning rate.
    #[arg(long, default_value_t = 1e-4)]
    pub lr: f64,
    /// L2 weight regularization λ.
    #[arg(long, default_value_t = 1e-5)]
    pub weight_decay: f64,
    /// Seed of initialization and batch order.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Fraction of each session, at its end, held out for validation.
    #[arg(long, default_value_t = 0.15)]
    pub validation: f64,
    /// Linear regression's ridge λ.
    #[arg(long, default_value_t = 0.0)]
    pub ridge: f64,
    /// SVR candidates as `C:gamma:epsilon` (default: C ∈ {1, 10} × γ ∈ {¼, 1, 4}/cells, ε 0.1).
    #[arg(long, value_delimiter = ',', value_parser = svr_candidate)]
    pub svr: Vec<SvrParams>,
    /// Checkpoint the MLP every this many epochs.
    #[arg(long, default_value_t = 5)]
    pub checkpoint_every: usize,
    /// Discard a checkpoint found in the model directory instead of resuming from it.
    #[arg(long)]
    pub fresh: bool,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

fn svr_candidate(s: &str) -> Result<SvrParams, String> {
    let v: Vec<f64> =
        s.split(':').map(|p| p.trim().parse::<f64>().map_err(|e| format!("{p:?}: {e}"))).collect::<Result<_, _>>()?;
    match v[..] {
        [c, gamma, epsilon] => Ok(SvrParams { c, gamma, epsilon }),
        _ => Err(format!("expected C:gamma:epsilon, got {s:?}")),
    }
}

/// A finished training run.
#[derive(Debug)]
pub struct Trained {
    /// The model directory.
    pub dir: PathBuf,
    /// The card written.
    pub card: ModelCard,
    /// The epoch a resumed run started from.
    pub resumed_from: Option<usize>,
}

fn mlp_config(args: &Args) -> MlpConfig {
    MlpConfig {
        hidden: args.hidden.clone(),
        adam: AdamParams { learning_rate: args.lr, weight_decay: args.weight_decay, ..AdamParams::default() },
        batch_size: args.batch,
        max_epochs: args.epochs,
        patience: args.patience,
        seed: args.seed,
        ..MlpConfig::default()
    }
}

/// Opens the model directory as a session: reopened when a checkpoint is there to resume,
/// otherwise created afresh (replacing an earlier model, never anything else).
fn model_session(dir: &Path, args: &Args, config: serde_json::Value) -> anyhow::Result<Arc<Session>> {
    let has_checkpoint = dir.join(CHECKPOINT_DIR).is_dir();
    if has_checkpoint && !args.fresh && args.model == ModelKind::Mlp && dir.join("manifest.json").is_file() {
        let (s, _) =
            Session::open(dir, FlushPolicy::default()).with_context(|| format!("reopening {}", dir.display()))?;
        return Ok(s);
    }
    if dir.exists() {
        let is_model = Manifest::read(dir).is_ok_and(|m| m.config["kind"] == "model");
        if !is_model && std::fs::read_dir(dir).map(|mut d| d.next().is_some()).unwrap_or(false) {
            bail!("{} exists and is not a model directory; choose another --out", dir.display());
        }
        std::fs::remove_dir_all(dir).with_context(|| format!("replacing {}", dir.display()))?;
    }
    let anchors = Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 };
    Session::create(dir, config, anchors, FlushPolicy::default()).with_context(|| format!("creating {}", dir.display()))
}

/// Trains as `args` say; used by `train`, `study` and `demo` alike.
pub fn train(args: &Args, set: &TrainingSet) -> anyhow::Result<Trained> {
    let dir = match &args.out {
        Some(d) => d.clone(),
        None => args.sessions[0].join("models").join(args.model.as_str()),
    };
    let (train, validation) = set.rows.split_by_time(args.validation)?;
    let mlp = mlp_config(args);
    let svr_grid = if args.svr.is_empty() { default_grid(set.rows.n_inputs) } else { args.svr.clone() };
    let config = serde_json::json!({
        "kind": "model",
        "model": args.model,
        "sessions": args.sessions.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "session_ids": set.sessions,
        "validation_fraction": args.validation,
        "mlp": mlp,
        "ridge": args.ridge,
        "svr_grid": svr_grid,
        "layout": set.sensor,
    });
    let session = model_session(&dir, args, config)?;
    let job = TrainJob {
        kind: args.model,
        train,
        validation,
        mlp: mlp.clone(),
        ridge: args.ridge,
        svr_grid,
        checkpoint: (args.model == ModelKind::Mlp).then(|| CheckpointPlan {
            dir: dir.clone(),
            every: args.checkpoint_every,
            resume: !args.fresh,
        }),
    };
    let total = match args.model {
        ModelKind::Mlp => args.epochs,
        ModelKind::Linear => 1,
        ModelKind::Svr => job.svr_grid.len(),
    };
    let bar = if args.quiet || args.json { ProgressBar::hidden() } else { ProgressBar::new(total as u64) };
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {msg} ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_prefix(format!("training {}", args.model.as_str()));
    let slot: Arc<Mutex<Option<Result<TrainOutcome, String>>>> = Arc::new(Mutex::new(None));
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    let status = rt.block_on(async {
        let clock = SystemClock::shared();
        let spawner = Spawner::new(Arc::new(SessionConfig::new("train", &dir)), clock.clone());
        spawner.record_events(&session).await;
        let epochs = spawner.recorder::<TrainingEpoch>(&session).await;
        let (tx, mut rx) = tokio::sync::mpsc::channel::<TrainingEpoch>(256);
        let shown = bar.clone();
        let display = tokio::spawn(async move {
            while let Some(e) = rx.recv().await {
                shown.set_position(u64::from(e.epoch));
                shown.set_message(if e.train_loss.is_finite() {
                    format!(
                        "train {:.4} val {:.4} ({:.2} mm), best epoch {}",
                        e.train_loss, e.validation_loss, e.validation_mean_mm, e.best_epoch
                    )
                } else {
                    format!("validation {:.2} mm, best {}", e.validation_mean_mm, e.best_epoch)
                });
            }
        });
        let stage = spawner
            .supervise::<TrainerStage>(
                "trainer",
                TrainerArgs {
                    stage: spawner.stage_context("trainer"),
                    clock,
                    progress: spawner.edge("trainer->training_epochs", "recorder", &epochs),
                    watch: Some(tx),
                    outcome: slot.clone(),
                },
            )
            .await;
        let _ = stage.ask(Train(Box::new(job))).await;
        let status = spawner.shutdown().await;
        drop(stage);
        let _ = display.await;
        status
    });
    bar.finish_and_clear();
    let outcome = slot.lock().unwrap_or_else(|p| p.into_inner()).take();
    let outcome = match outcome {
        Some(Ok(o)) => o,
        Some(Err(e)) => {
            session.close(serde_json::json!({ "clean": false, "error": e, "stages": status }))?;
            bail!("training on {}: {e}", args.sessions[0].display())
        }
        None => bail!("the trainer did not run (stages: {status})"),
    };
    let (_, meta) = outcome.regressor.to_parts()?;
    let card = ModelCard {
        format_version: CARD_VERSION,
        software_version: env!("CARGO_PKG_VERSION").to_string(),
        sensor: set.sensor.clone(),
        sessions: set.sessions.clone(),
        regressor: meta,
        fit: outcome.fit,
    };
    save_model(&dir, &outcome.regressor, &card)?;
    remove_checkpoint(&dir)?;
    session.note_derived(
        "train",
        serde_json::json!({ "resumed_from_epoch": outcome.resumed_from, "rows": set.counts, "card": CARD_FILE }),
    )?;
    session.close(status)?;
    Ok(Trained { dir, card, resumed_from: outcome.resumed_from })
}

/// Runs `train`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let set = load_training_set(&args.sessions)?;
    let t = train(&args, &set)?;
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
