//! The trainer stage: fits a regressor off the async runtime (a blocking task), reports
//! every epoch (or SVR candidate) as a `training_epochs` row and to an optional watcher (the
//! CLI's progress bar), and checkpoints the MLP so that a crashed run resumes.

use std::path::PathBuf;

use kameo::actor::{Actor, ActorRef};
use kameo::message::{Context, Message};
use sha2::{Digest, Sha256};
use stretchcap_learn::{
    Dataset, ErrorStats, FIT_ROWS, FitSummary, LinearRegression, MlpConfig, MlpTrainer, ModelKind, Regressor,
    SupportVectorRegression, SvrParams, TUNE_ROWS,
};
use stretchcap_schemas::streams::{EventKind, TrainingEpoch};
use stretchcap_schemas::{Clock, SharedClock};

use stretchcap_actors::{Drain, Edge, Rows, StageContext};
use stretchcap_models::{CheckpointState, ModelFileError, read_checkpoint, remove_checkpoint, write_checkpoint};

/// Where and how often the MLP is checkpointed.
#[derive(Clone, Debug)]
pub struct CheckpointPlan {
    /// The model directory (`checkpoint/` goes inside).
    pub dir: PathBuf,
    /// Checkpoint after every this many epochs (and after the last).
    pub every: usize,
    /// Resume from a checkpoint found there (otherwise it is discarded).
    pub resume: bool,
}

/// One fit to run.
#[derive(Clone, Debug)]
pub struct TrainJob {
    /// Which regressor.
    pub kind: ModelKind,
    /// Training rows.
    pub train: Dataset,
    /// Validation rows (early stopping, SVR tuning).
    pub validation: Dataset,
    /// The MLP's architecture and settings.
    pub mlp: MlpConfig,
    /// Linear regression's ridge λ.
    pub ridge: f64,
    /// The SVR candidates.
    pub svr_grid: Vec<SvrParams>,
    /// Checkpointing (MLP only).
    pub checkpoint: Option<CheckpointPlan>,
}

/// Why a fit failed.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The fit itself failed.
    #[error(transparent)]
    Learn(#[from] stretchcap_learn::LearnError),
    /// A checkpoint could not be read or written.
    #[error(transparent)]
    Files(#[from] ModelFileError),
    /// A checkpoint exists for other data or settings.
    #[error("{0}")]
    Checkpoint(String),
    /// The blocking task that ran the fit panicked or was cancelled.
    #[error("the training task failed: {0}")]
    Task(String),
}

/// A finished fit.
#[derive(Debug)]
pub struct TrainOutcome {
    /// The regressor.
    pub regressor: Regressor,
    /// For the model card.
    pub fit: FitSummary,
    /// The epoch a resumed run started from.
    pub resumed_from: Option<usize>,
}

/// SHA-256 of the rows a fit sees, so a checkpoint resumes only the same data.
pub fn data_sha256(train: &Dataset, validation: &Dataset) -> String {
    let mut h = Sha256::new();
    for d in [train, validation] {
        h.update((d.n_inputs as u64).to_le_bytes());
        h.update((d.n_markers as u64).to_le_bytes());
        d.inputs.iter().chain(&d.targets).for_each(|v| h.update(v.to_le_bytes()));
        d.round_seq.iter().for_each(|v| h.update(v.to_le_bytes()));
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

fn validation_stats(r: &Regressor, v: &Dataset) -> Result<Option<ErrorStats>, TrainError> {
    if v.is_empty() {
        return Ok(None);
    }
    let mut s = ErrorStats::compute(&r.predict(&v.inputs)?, &v.targets, &v.observed, v.n_markers)?;
    s.per_frame_mean_mm.clear();
    Ok(Some(s))
}

/// Runs `job` to the end on the calling thread, telling `progress` of every step.
pub fn run_job(
    job: TrainJob,
    clock: &dyn Clock,
    mut progress: impl FnMut(TrainingEpoch),
) -> Result<TrainOutcome, TrainError> {
    let started = clock.now().0;
    let elapsed = |c: &dyn Clock| c.now().0.saturating_sub(started) as f64 * 1e-9;
    let row =
        |epoch: usize, of: usize, steps: u64, losses: (f64, f64), mm: f64, best: usize, c: &dyn Clock| TrainingEpoch {
            model: job.kind.as_str().into(),
            epoch: epoch as u32,
            of: of as u32,
            steps,
            train_loss: losses.0,
            validation_loss: losses.1,
            validation_mean_mm: mm,
            best_epoch: best as u32,
            elapsed_s: elapsed(c),
            host_time_ns: c.now(),
        };
    let mut resumed_from = None;
    let mut tried = Vec::new();
    let mut epochs = Vec::new();
    let regressor = match job.kind {
        ModelKind::Linear => {
            let m = Regressor::Linear(LinearRegression::fit(&job.train, job.ridge)?);
            let mm = validation_stats(&m, &job.validation)?.map_or(f64::NAN, |s| s.mean_mm);
            progress(row(1, 1, 0, (f64::NAN, f64::NAN), mm, 1, clock));
            m
        }
        ModelKind::Svr => {
            let n = job.svr_grid.len();
            let mut best = (0usize, f64::INFINITY);
            let (m, all) = SupportVectorRegression::fit_tuned(
                &job.train,
                &job.validation,
                &job.svr_grid,
                TUNE_ROWS,
                FIT_ROWS,
                |i, _, e| {
                    if e < best.1 {
                        best = (i + 1, e);
                    }
                    progress(row(i + 1, n, 0, (f64::NAN, f64::NAN), e, best.0, clock));
                },
            )?;
            tried = all.iter().map(|(p, e)| (serde_json::to_value(p).unwrap_or_default(), *e)).collect();
            Regressor::Svr(m)
        }
        ModelKind::Mlp => {
            let data = data_sha256(&job.train, &job.validation);
            let found = match &job.checkpoint {
                Some(plan) if plan.resume => read_checkpoint(&plan.dir)?,
                Some(plan) => {
                    remove_checkpoint(&plan.dir)?;
                    None
                }
                None => None,
            };
            let mut trainer = match found {
                Some((tensors, state)) => {
                    if state.data_sha256 != data || state.config != job.mlp {
                        return Err(TrainError::Checkpoint(format!(
                            "{}: the checkpoint there was made for other {}; discard it to start over",
                            job.checkpoint.as_ref().map(|p| p.dir.display().to_string()).unwrap_or_default(),
                            if state.data_sha256 != data { "training data" } else { "settings" }
                        )));
                    }
                    resumed_from = Some(state.trainer.epoch);
                    MlpTrainer::resume(&job.train, &job.validation, job.mlp.clone(), &tensors, state.trainer)?
                }
                None => MlpTrainer::new(&job.train, &job.validation, job.mlp.clone())?,
            };
            while !trainer.done() {
                let r = trainer.run_epoch()?;
                progress(row(
                    r.epoch,
                    job.mlp.max_epochs,
                    r.steps,
                    (r.train_loss, r.validation_loss),
                    r.validation_mean_mm,
                    r.best_epoch,
                    clock,
                ));
                if let Some(plan) = &job.checkpoint
                    && (r.epoch % plan.every.max(1) == 0 || trainer.done())
                {
                    let (tensors, state) = trainer.checkpoint()?;
                    write_checkpoint(
                        &plan.dir,
                        &tensors,
                        CheckpointState {
                            data_sha256: data.clone(),
                            config: job.mlp.clone(),
                            trainer: state,
                            tensors: String::new(),
                        },
                    )?;
                }
            }
            epochs = trainer.state().history.clone();
            Regressor::Mlp(trainer.finish()?)
        }
    };
    let validation = validation_stats(&regressor, &job.validation)?;
    Ok(TrainOutcome {
        fit: FitSummary {
            train_rows: job.train.len(),
            validation_rows: job.validation.len(),
            validation,
            epochs,
            seconds: elapsed(clock),
            tried,
        },
        regressor,
        resumed_from,
    })
}

/// Asks the trainer to run a fit; the reply is its outcome.
#[derive(Debug)]
pub struct Train(pub Box<TrainJob>);

/// The trainer stage's arguments.
#[derive(Clone, Debug)]
pub struct TrainerArgs {
    /// Its context.
    pub stage: StageContext,
    /// The clock for report times.
    pub clock: SharedClock,
    /// Every report, to be recorded.
    pub progress: Edge<Rows<TrainingEpoch>>,
    /// Every report, for display; dropped (and counted) when the watcher lags.
    pub watch: Option<tokio::sync::mpsc::Sender<TrainingEpoch>>,
}

/// The trainer stage.
pub struct TrainerStage {
    args: TrainerArgs,
}

impl Actor for TrainerStage {
    type Args = TrainerArgs;
    type Error = std::convert::Infallible;

    async fn on_start(args: Self::Args, _: ActorRef<Self>) -> Result<Self, Self::Error> {
        args.stage.begin_epoch();
        Ok(TrainerStage { args })
    }

    // It holds only its args: resuming and rebuilding are the same.
    stretchcap_actors::stage_hooks!(resume);
}

impl Message<Train> for TrainerStage {
    type Reply = Result<TrainOutcome, TrainError>;

    async fn handle(&mut self, msg: Train, _: &mut Context<Self, Self::Reply>) -> Self::Reply {
        let (tx, mut rx) = tokio::sync::mpsc::channel::<TrainingEpoch>(64);
        let clock = self.args.clock.clone();
        let job = *msg.0;
        let task = tokio::task::spawn_blocking(move || {
            run_job(job, &*clock, |row| {
                let _ = tx.blocking_send(row);
            })
        });
        while let Some(row) = rx.recv().await {
            self.args.stage.meters().add("trainer.epochs", 1);
            if let Some(w) = &self.args.watch
                && w.try_send(row.clone()).is_err()
            {
                self.args.stage.meters().add("trainer.watch_dropped", 1);
            }
            let _ = self.args.progress.send(Rows(vec![row])).await;
        }
        let outcome = task.await.unwrap_or_else(|e| Err(TrainError::Task(e.to_string())));
        if let Err(e) = &outcome {
            self.args.stage.emit(EventKind::Error, 1, format!("training failed: {e}"));
        }
        outcome
    }
}

impl Message<Drain> for TrainerStage {
    type Reply = ();

    async fn handle(&mut self, _: Drain, _: &mut Context<Self, ()>) {}
}
