//! The capacitance → marker regressor of Glauser et al. 2019, Section 5.2, and the baselines
//! of its predictor comparison: the MLP (candle), linear regression (faer) and RBF support
//! vector regression (linfa-svm). Inputs are a round's cell capacitances (pF), outputs the
//! marker vertices' positions in the sensor's local frame (mm).
//!
//! Pure: no async and no file I/O; checkpoints are produced and consumed as bytes.

pub mod calibrate;
mod card;
mod dataset;
mod error;
mod linear;
mod metrics;
pub mod mlp;
pub mod refit;
mod standardize;
mod svr;
mod trained;

pub use card::{CARD_VERSION, CalibrationMethod, CalibrationRecord, FitSummary, ModelCard, SensorIdentity};
pub use dataset::Dataset;
pub use error::{LearnError, Result};
pub use linear::LinearRegression;
pub use metrics::ErrorStats;
pub use mlp::{AdamParams, EpochReport, FoldedMlp, MlpConfig, MlpTrainer, Precision, QuantizedMlp, TrainerState};
pub use standardize::Standardizer;
pub use svr::{FIT_ROWS, SupportVectorRegression, SvrParams, TUNE_ROWS, default_grid};
pub use trained::{ModelKind, Regressor, RegressorMeta, TrainedMlp, safetensors_bytes, tensors_from_bytes};
