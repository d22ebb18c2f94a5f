//! `stretchcap train SESSION... --model mlp|linear|svr`: fits a regressor on labeled
//! sessions in the trainer stage. The model directory is itself a session (its manifest holds
//! the resolved settings; `training_epochs` records every epoch) with `model.json` and
//! `weights.safetensors` beside it; a crashed MLP run resumes from `checkpoint/`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::{Context, Observer, bail};
use stretchcap_actors::{Spawner, SystemClock};
use stretchcap_learn::{AdamParams, CARD_VERSION, MlpConfig, ModelCard, ModelKind, Precision, SvrParams, default_grid};
use stretchcap_models::{CARD_FILE, CHECKPOINT_DIR, remove_checkpoint, save_model};
use stretchcap_schemas::streams::TrainingEpoch;
use stretchcap_sessions::{Anchors, FlushPolicy, Manifest, Session, SessionState};
use stretchcap_settings::SessionConfig;
use stretchcap_stages::trainer::{CheckpointPlan, Train, TrainJob, TrainerArgs, TrainerStage};
use stretchcap_stages::training_data::TrainingSet;

/// What `train` fits, on what, and how.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct TrainSpec {
    /// Labeled sessions to train on (all of the same sensor); with `--archive`, the
    /// sessions its `--where` selects instead.
    #[cfg_attr(feature = "clap", arg(required_unless_present = "archive"))]
    pub sessions: Vec<PathBuf>,
    /// Which regressor.
    #[cfg_attr(feature = "clap", arg(long, default_value = "mlp"))]
    pub model: ModelKind,
    /// The model directory (default: SESSION/models/KIND in the first session).
    #[cfg_attr(feature = "clap", arg(long))]
    pub out: Option<PathBuf>,
    /// Upper bound on MLP epochs.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 300))]
    pub epochs: usize,
    /// Stop when validation has not improved for this many epochs.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 30))]
    pub patience: usize,
    /// MLP hidden widths (the paper: 2048,2048,2048,1024).
    #[cfg_attr(feature = "clap", arg(long, value_delimiter = ',', default_value = "2048,2048,2048,1024"))]
    pub hidden: Vec<usize>,
    /// Mini-batch size.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 256))]
    pub batch: usize,
    /// Adam's learning rate.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 1e-4))]
    pub lr: f64,
    /// L2 weight regularization λ.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 1e-5))]
    pub weight_decay: f64,
    /// Seed of initialization and batch order.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0))]
    pub seed: u64,
    /// Fraction of each session, at its end, held out for validation.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.15))]
    pub validation: f64,
    /// Linear regression's ridge λ.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.0))]
    pub ridge: f64,
    /// SVR candidates as `C:gamma:epsilon` (default: C ∈ {1, 10} × γ ∈ {¼, 1, 4}/cells, ε 0.1).
    #[cfg_attr(feature = "clap", arg(long, value_delimiter = ',', value_parser = svr_candidate))]
    pub svr: Vec<SvrParams>,
    /// The precision the saved model predicts in (`q8`: BatchNorm folded, weights in 8-bit
    /// blocks, about 3x faster batch-1 prediction; MLP only; `docs/benchmarks.md`).
    #[cfg_attr(feature = "clap", arg(long, default_value = "f32"))]
    pub precision: Precision,
    /// Checkpoint the MLP every this many epochs.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 5))]
    pub checkpoint_every: usize,
    /// Discard a checkpoint found in the model directory instead of resuming from it.
    #[cfg_attr(feature = "clap", arg(long))]
    pub fresh: bool,
    /// Keep a finished model found in the model directory if it was trained on the same
    /// sessions with the same settings, instead of training again (a study resumed across
    /// runs); never with `fresh`.
    #[cfg_attr(feature = "clap", arg(skip))]
    pub reuse: bool,
    /// Print the result as JSON.
    #[cfg_attr(feature = "clap", arg(long))]
    pub json: bool,
    /// No progress bar.
    #[cfg_attr(feature = "clap", arg(long))]
    pub quiet: bool,
}

#[cfg(feature = "clap")]
fn svr_candidate(s: &str) -> Result<SvrParams, String> {
    let v: Vec<f64> =
        s.split(':').map(|p| p.trim().parse::<f64>().map_err(|e| format!("{p:?}: {e}"))).collect::<Result<_, _>>()?;
    match v[..] {
        [c, gamma, epsilon] => Ok(SvrParams { c, gamma, epsilon }),
        _ => Err(format!("expected C:gamma:epsilon, got {s:?}")),
    }
}

impl TrainSpec {
    /// The paper's MLP on `sessions` with the command's defaults.
    pub fn new(sessions: Vec<PathBuf>) -> TrainSpec {
        TrainSpec {
            sessions,
            model: ModelKind::Mlp,
            out: None,
            epochs: 300,
            patience: 30,
            hidden: vec![2048, 2048, 2048, 1024],
            batch: 256,
            lr: 1e-4,
            weight_decay: 1e-5,
            seed: 0,
            validation: 0.15,
            ridge: 0.0,
            svr: Vec::new(),
            precision: Precision::F32,
            checkpoint_every: 5,
            fresh: false,
            reuse: false,
            json: false,
            quiet: false,
        }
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

fn mlp_config(args: &TrainSpec) -> MlpConfig {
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
fn model_session(dir: &Path, args: &TrainSpec, config: serde_json::Value) -> crate::Result<Arc<Session>> {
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

/// The card of the finished model in `dir`, if it was trained with exactly `config` (the
/// same sessions, by id, and settings), closed, and left no checkpoint.
fn finished_model(dir: &Path, config: &serde_json::Value) -> Option<ModelCard> {
    let manifest = Manifest::read(dir).ok()?;
    let finished = manifest.state == SessionState::Closed && !dir.join(CHECKPOINT_DIR).exists();
    if !finished || manifest.config != *config {
        return None;
    }
    stretchcap_models::load_model(dir).ok().map(|m| m.card)
}

/// Trains as `args` say on `set` (read from `args.sessions`); used by `train`, `study` and
/// `demo` alike. Epochs are reported to `observer` as progress.
pub fn train(args: &TrainSpec, set: &TrainingSet, observer: &dyn Observer) -> crate::Result<Trained> {
    if args.precision != Precision::F32 && args.model != ModelKind::Mlp {
        bail!("--precision {} is for MLPs; a {} model predicts in f32", args.precision, args.model.as_str());
    }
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
    if args.reuse
        && !args.fresh
        && let Some(card) = finished_model(&dir, &config)
    {
        return Ok(Trained { dir, card, resumed_from: None });
    }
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
    let what = format!("training {}", args.model.as_str());
    let rt = crate::runtime()?;
    let (outcome, status) = rt.block_on(async {
        let clock = SystemClock::shared();
        let spawner = Spawner::new(Arc::new(SessionConfig::new("train", &dir)), clock.clone());
        spawner.record_events(&session).await;
        let epochs = spawner.recorder::<TrainingEpoch>(&session).await;
        let (tx, mut rx) = tokio::sync::mpsc::channel::<TrainingEpoch>(256);
        let what = &what;
        let display = async move {
            while let Some(e) = rx.recv().await {
                observer.progress(
                    u64::from(e.epoch),
                    total as u64,
                    &if e.train_loss.is_finite() {
                        format!(
                            "{what}: train {:.4} val {:.4} ({:.2} mm), best epoch {}",
                            e.train_loss, e.validation_loss, e.validation_mean_mm, e.best_epoch
                        )
                    } else {
                        format!("{what}: validation {:.2} mm, best {}", e.validation_mean_mm, e.best_epoch)
                    },
                );
            }
        };
        let stage = spawner
            .supervise::<TrainerStage>(
                "trainer",
                TrainerArgs {
                    stage: spawner.stage_context("trainer"),
                    clock,
                    progress: spawner.edge("trainer->training_epochs", "recorder", &epochs),
                    watch: Some(tx),
                },
            )
            .await;
        let fit = async {
            let outcome = stage.ask(Train(Box::new(job))).await;
            let status = spawner.shutdown().await;
            drop(stage);
            (outcome, status)
        };
        let ((outcome, status), ()) = tokio::join!(fit, display);
        (outcome, status)
    });
    let outcome = match outcome {
        Ok(o) => o,
        Err(kameo::error::SendError::HandlerError(e)) => {
            session.close(serde_json::json!({ "clean": false, "error": e.to_string(), "stages": status }))?;
            bail!("training on {}: {e}", args.sessions[0].display())
        }
        Err(other) => bail!("the trainer did not run: {other} (stages: {status})"),
    };
    let (_, meta) = outcome.regressor.to_parts()?;
    let mut regressor = outcome.regressor;
    regressor.set_precision(args.precision)?;
    let card = ModelCard {
        format_version: CARD_VERSION,
        software_version: env!("CARGO_PKG_VERSION").to_string(),
        sensor: set.sensor.clone(),
        sessions: set.sessions.clone(),
        regressor: meta,
        fit: outcome.fit,
        inference_precision: args.precision,
        rest_cells_pf: rest_cells(set)?,
        calibrations: Vec::new(),
    };
    save_model(&dir, &regressor, &card)?;
    remove_checkpoint(&dir)?;
    session.note_derived(
        "train",
        serde_json::json!({ "resumed_from_epoch": outcome.resumed_from, "rows": set.counts, "card": CARD_FILE }),
    )?;
    session.close(status)?;
    Ok(Trained { dir, card, resumed_from: outcome.resumed_from })
}

/// The training sessions' rest baseline per cell (see [`ModelCard::rest_cells_pf`]): the
/// rest positions are the layout's marker cells on its rest mesh, the frame the labeled
/// markers' local positions are in.
fn rest_cells(set: &TrainingSet) -> crate::Result<Option<Vec<f64>>> {
    let mesh = stretchcap_sensor::mesh::build_mesh(&set.layout, stretchcap_sensor::mesh::MeshParams::default())
        .with_context(|| format!("the mesh of layout {:?}", set.layout.name))?;
    let rest: Vec<[f64; 3]> = set.layout.markers.iter().map(|&c| mesh.rest[mesh.cell_center[c] as usize]).collect();
    Ok(stretchcap_learn::calibrate::rest_baseline(&set.rows, &rest))
}
