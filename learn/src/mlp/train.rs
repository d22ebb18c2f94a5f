//! Epoch-by-epoch training of the MLP with early stopping on a validation set, and the state
//! a checkpoint needs to resume exactly where it stopped.

use std::collections::HashMap;

use candle_core::{Device, Tensor};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{Adam, Mlp, MlpConfig};
use crate::dataset::Dataset;
use crate::error::{LearnError, Result};
use crate::metrics::ErrorStats;
use crate::standardize::Standardizer;
use crate::trained::TrainedMlp;

/// What one epoch did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochReport {
    /// Epoch number, from 1.
    pub epoch: usize,
    /// Optimizer steps so far.
    pub steps: u64,
    /// Mean training loss over the epoch's batches (MSE on scaled targets, measured markers).
    pub train_loss: f64,
    /// Validation loss (same units; the training loss when there is no validation set).
    pub validation_loss: f64,
    /// Validation mean marker error, mm (NaN without a validation set).
    pub validation_mean_mm: f64,
    /// The epoch whose weights are kept so far.
    pub best_epoch: usize,
}

/// The bookkeeping a checkpoint holds besides tensors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainerState {
    /// Epochs finished.
    pub epoch: usize,
    /// Optimizer steps taken.
    pub steps: u64,
    /// The best epoch so far (0: none yet).
    pub best_epoch: usize,
    /// Its score: the validation mean marker error, mm (the training loss without a
    /// validation set). Lower is better.
    pub best_score: f64,
    /// Every epoch's report.
    pub history: Vec<EpochReport>,
}

/// Trains one MLP.
#[derive(Debug)]
pub struct MlpTrainer {
    config: MlpConfig,
    inputs: Standardizer,
    targets: Standardizer,
    train_x: Vec<f32>,
    train_y: Vec<f32>,
    train_mask: Vec<f32>,
    validation: Dataset,
    val_x: Vec<f32>,
    net: Mlp,
    adam: Adam,
    state: TrainerState,
    best: Option<HashMap<String, Tensor>>,
}

/// Per-output loss weights: 1 for a measured marker's coordinates, 0 for a filled one (the
/// labeler's proxy guess is not a measurement to fit).
fn mask(d: &Dataset) -> Vec<f32> {
    d.observed.iter().flat_map(|&o| [f32::from(u8::from(o)); 3]).collect()
}

/// Rows per evaluation-mode forward pass.
const EVAL_CHUNK: usize = 2048;

impl MlpTrainer {
    /// Standardizes the data (inputs per cell; targets centred per coordinate with one
    /// common scale) and initializes the network from the config's seed.
    pub fn new(train: &Dataset, validation: &Dataset, config: MlpConfig) -> Result<MlpTrainer> {
        if train.len() < 2 {
            return Err(LearnError::Data(format!("the MLP needs at least two training rows, got {}", train.len())));
        }
        if config.batch_size < 2 {
            return Err(LearnError::Setting(format!(
                "batch size must be at least 2 (BatchNorm), got {}",
                config.batch_size
            )));
        }
        if !validation.is_empty() && (validation.n_inputs != train.n_inputs || validation.n_markers != train.n_markers)
        {
            return Err(LearnError::Data("training and validation rows have different sizes".into()));
        }
        let inputs = Standardizer::fit(&train.inputs, train.n_inputs);
        let targets = Standardizer::fit_common_scale(&train.targets, train.n_outputs());
        let net = Mlp::new(&config, train.n_inputs, train.n_outputs())?;
        let adam = Adam::new(net.trainable(), config.adam)?;
        Ok(MlpTrainer {
            train_x: inputs.applied(&train.inputs),
            train_y: targets.applied(&train.targets),
            train_mask: mask(train),
            val_x: inputs.applied(&validation.inputs),
            validation: validation.clone(),
            inputs,
            targets,
            net,
            adam,
            config,
            state: TrainerState { epoch: 0, steps: 0, best_epoch: 0, best_score: f64::INFINITY, history: Vec::new() },
            best: None,
        })
    }

    /// Rebuilds a trainer from a checkpoint written by [`MlpTrainer::checkpoint`], on the
    /// same data and config; training continues exactly as if it had not stopped.
    pub fn resume(
        train: &Dataset,
        validation: &Dataset,
        config: MlpConfig,
        tensors: &HashMap<String, Tensor>,
        state: TrainerState,
    ) -> Result<MlpTrainer> {
        let mut t = MlpTrainer::new(train, validation, config)?;
        let (ni, no) = (t.net.n_inputs(), t.net.n_outputs());
        let pick = |prefix: &str| -> HashMap<String, Tensor> {
            tensors.iter().filter_map(|(k, v)| k.strip_prefix(prefix).map(|k| (k.to_string(), v.clone()))).collect()
        };
        t.net = Mlp::from_tensors(&t.config, ni, no, &pick("net."))?;
        t.adam = Adam::new(t.net.trainable(), t.config.adam)?;
        t.adam.restore(&pick("adam."), state.steps)?;
        let best = pick("best.");
        t.best = if best.is_empty() { None } else { Some(best) };
        t.state = state;
        Ok(t)
    }

    /// Epochs finished.
    pub fn epoch(&self) -> usize {
        self.state.epoch
    }

    /// Whether training should stop: the epoch bound is reached or the score (the validation
    /// mean marker error) has not improved for `patience` epochs.
    pub fn done(&self) -> bool {
        self.state.epoch >= self.config.max_epochs
            || (self.state.best_epoch > 0 && self.state.epoch - self.state.best_epoch >= self.config.patience)
    }

    /// The rows of each batch of epoch `epoch`: a permutation drawn from (seed, epoch) only,
    /// so a resumed run sees the same batches; a last batch of one row (BatchNorm cannot use
    /// it) is dropped.
    fn batches(&self, epoch: usize) -> Vec<Vec<usize>> {
        let n = self.train_x.len() / self.net.n_inputs();
        let mut order: Vec<usize> = (0..n).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(self.config.seed);
        rng.set_stream(epoch as u64);
        order.shuffle(&mut rng);
        order.chunks(self.config.batch_size).filter(|c| c.len() >= 2).map(<[usize]>::to_vec).collect()
    }

    /// Runs one epoch and evaluates on the validation rows.
    pub fn run_epoch(&mut self) -> Result<EpochReport> {
        let (ni, no) = (self.net.n_inputs(), self.net.n_outputs());
        let epoch = self.state.epoch + 1;
        let mut loss_sum = 0.0;
        let batches = self.batches(epoch);
        let (mut x, mut y, mut w) = (Vec::new(), Vec::new(), Vec::new());
        for rows in &batches {
            x.clear();
            y.clear();
            w.clear();
            for &r in rows {
                x.extend_from_slice(&self.train_x[r * ni..(r + 1) * ni]);
                y.extend_from_slice(&self.train_y[r * no..(r + 1) * no]);
                w.extend_from_slice(&self.train_mask[r * no..(r + 1) * no]);
            }
            let xt = Tensor::from_slice(&x, (rows.len(), ni), &Device::Cpu)?;
            let (loss, grads) = self.net.loss_and_gradients(&xt, &y, &w)?;
            self.adam.step(&grads)?;
            loss_sum += f64::from(loss);
        }
        let train_loss = loss_sum / batches.len().max(1) as f64;
        let (validation_loss, validation_mean_mm) =
            if self.validation.is_empty() { (train_loss, f64::NAN) } else { self.validate()? };
        self.state.epoch = epoch;
        self.state.steps = self.adam.steps();
        // The epoch kept is the one with the lowest mean marker error, the figure the model is
        // judged by: the squared loss is ruled by a few frames with body-contact spikes, and
        // on the forearm it rose from the first epoch while the mean error fell for dozens.
        let score = if validation_mean_mm.is_finite() { validation_mean_mm } else { validation_loss };
        if score < self.state.best_score || self.state.best_epoch == 0 {
            self.state.best_score = score;
            self.state.best_epoch = epoch;
            self.best = Some(self.net.snapshot()?);
        }
        let report = EpochReport {
            epoch,
            steps: self.state.steps,
            train_loss,
            validation_loss,
            validation_mean_mm,
            best_epoch: self.state.best_epoch,
        };
        self.state.history.push(report.clone());
        Ok(report)
    }

    fn validate(&self) -> Result<(f64, f64)> {
        let ni = self.net.n_inputs();
        let mut pred = Vec::with_capacity(self.validation.targets.len());
        for chunk in self.val_x.chunks(EVAL_CHUNK * ni) {
            pred.extend(self.net.predict_standardized(chunk)?);
        }
        let scaled_truth = self.targets.applied(&self.validation.targets);
        let w = mask(&self.validation);
        let mse =
            pred.iter().zip(&scaled_truth).zip(&w).map(|((a, b), w)| f64::from(w * (a - b) * (a - b))).sum::<f64>()
                / f64::from(w.iter().sum::<f32>().max(1.0));
        self.targets.invert(&mut pred);
        let mm =
            ErrorStats::compute(&pred, &self.validation.targets, &self.validation.observed, self.validation.n_markers)?
                .mean_mm;
        Ok((mse, mm))
    }

    /// Every tensor a resume needs (`net.*`, `adam.*`, `best.*`) and the bookkeeping.
    pub fn checkpoint(&self) -> Result<(Vec<(String, Tensor)>, TrainerState)> {
        let mut out: Vec<(String, Tensor)> =
            self.net.tensors().into_iter().map(|(n, t)| (format!("net.{n}"), t)).collect();
        let (moments, _) = self.adam.state()?;
        out.extend(moments.into_iter().map(|(n, t)| (format!("adam.{n}"), t)));
        if let Some(best) = &self.best {
            let mut b: Vec<_> = best.iter().map(|(n, t)| (format!("best.{n}"), t.clone())).collect();
            b.sort_by(|a, b| a.0.cmp(&b.0));
            out.extend(b);
        }
        Ok((out, self.state.clone()))
    }

    /// The bookkeeping so far.
    pub fn state(&self) -> &TrainerState {
        &self.state
    }

    /// The model with the best epoch's weights.
    pub fn finish(self) -> Result<TrainedMlp> {
        let (ni, no) = (self.net.n_inputs(), self.net.n_outputs());
        let net = match &self.best {
            Some(b) => Mlp::from_tensors(&self.config, ni, no, b)?,
            None => self.net,
        };
        Ok(TrainedMlp::new(net, self.inputs, self.targets, self.state.best_epoch))
    }
}
