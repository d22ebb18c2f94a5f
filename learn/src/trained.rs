//! A fitted regressor of any kind, its predictions in mm, and its conversion to and from
//! named tensors plus JSON metadata (the checkpoint module writes those to files).

use std::collections::HashMap;

use candle_core::{DType, Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::linear::LinearRegression;
use crate::mlp::{Mlp, MlpConfig, Precision, QuantizedMlp};
use crate::standardize::Standardizer;
use crate::svr::{SupportVectorRegression, SvrParams};

/// The kinds of regressor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// The paper's MLP.
    Mlp,
    /// Linear regression.
    Linear,
    /// RBF support vector regression.
    Svr,
}

impl ModelKind {
    /// The name used on the command line and in files.
    pub fn as_str(self) -> &'static str {
        match self {
            ModelKind::Mlp => "mlp",
            ModelKind::Linear => "linear",
            ModelKind::Svr => "svr",
        }
    }
}

impl std::str::FromStr for ModelKind {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "mlp" => Ok(ModelKind::Mlp),
            "linear" => Ok(ModelKind::Linear),
            "svr" => Ok(ModelKind::Svr),
            _ => Err(format!("unknown model {s:?}; expected mlp, linear or svr")),
        }
    }
}

/// A trained MLP with the scalings of its inputs and targets.
#[derive(Debug)]
pub struct TrainedMlp {
    /// The network (best epoch's weights).
    pub net: Mlp,
    /// Input standardization.
    pub inputs: Standardizer,
    /// Target scaling (per-coordinate mean, common scale).
    pub targets: Standardizer,
    /// The epoch the weights come from.
    pub best_epoch: usize,
    /// The folded, quantized copy predictions go through when the precision is not f32.
    pub quantized: Option<QuantizedMlp>,
}

impl TrainedMlp {
    /// A trained network predicting in f32.
    pub fn new(net: Mlp, inputs: Standardizer, targets: Standardizer, best_epoch: usize) -> TrainedMlp {
        TrainedMlp { net, inputs, targets, best_epoch, quantized: None }
    }

    /// Predicts row-major marker coordinates (mm) for row-major raw cell values (pF).
    pub fn predict(&self, inputs: &[f32]) -> Result<Vec<f32>> {
        let z = self.inputs.applied(inputs);
        let mut out = match &self.quantized {
            Some(q) => q.predict_standardized(&z)?,
            None => self.net.predict_standardized(&z)?,
        };
        self.targets.invert(&mut out);
        Ok(out)
    }

    /// The precision predictions are made in.
    pub fn precision(&self) -> Precision {
        if self.quantized.is_some() { Precision::Q8 } else { Precision::F32 }
    }

    /// Predicts in `precision` from now on (the trained f32 weights are kept).
    pub fn set_precision(&mut self, precision: Precision) -> Result<()> {
        self.quantized = match precision {
            Precision::F32 => None,
            Precision::Q8 => Some(QuantizedMlp::new(&self.net)?),
        };
        Ok(())
    }
}

/// Any fitted regressor.
#[derive(Debug)]
pub enum Regressor {
    /// The MLP.
    Mlp(TrainedMlp),
    /// Linear regression.
    Linear(LinearRegression),
    /// Support vector regression.
    Svr(SupportVectorRegression),
}

/// What besides tensors a saved regressor needs: its kind, scalings and settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RegressorMeta {
    /// Which kind.
    pub kind: ModelKind,
    /// Number of inputs.
    pub n_inputs: usize,
    /// Number of outputs.
    pub n_outputs: usize,
    /// Input standardization.
    pub inputs: Standardizer,
    /// Target scaling (identity for linear regression).
    pub targets: Standardizer,
    /// The MLP's architecture and training settings.
    pub mlp: Option<MlpConfig>,
    /// The MLP's best epoch.
    pub best_epoch: Option<usize>,
    /// The SVR's hyperparameters.
    pub svr: Option<SvrParams>,
    /// The linear model's ridge λ.
    pub ridge: Option<f64>,
}

fn tensor_f64(v: &[f64], shape: (usize, usize)) -> Result<Tensor> {
    Ok(Tensor::from_slice(v, shape, &Device::Cpu)?)
}

fn read_f64(t: &HashMap<String, Tensor>, name: &str, len: usize) -> Result<Vec<f64>> {
    let t = t.get(name).ok_or_else(|| LearnError::Data(format!("the weights lack {name}")))?;
    let v = t.to_dtype(DType::F64)?.flatten_all()?.to_vec1::<f64>()?;
    if v.len() != len {
        return Err(LearnError::Data(format!("{name} has {} values, expected {len}", v.len())));
    }
    Ok(v)
}

impl Regressor {
    /// Which kind.
    pub fn kind(&self) -> ModelKind {
        match self {
            Regressor::Mlp(_) => ModelKind::Mlp,
            Regressor::Linear(_) => ModelKind::Linear,
            Regressor::Svr(_) => ModelKind::Svr,
        }
    }

    /// Number of inputs it expects.
    pub fn n_inputs(&self) -> usize {
        match self {
            Regressor::Mlp(m) => m.net.n_inputs(),
            Regressor::Linear(m) => m.inputs.dim(),
            Regressor::Svr(m) => m.inputs.dim(),
        }
    }

    /// Number of outputs (`3 · |M|`).
    pub fn n_outputs(&self) -> usize {
        match self {
            Regressor::Mlp(m) => m.net.n_outputs(),
            Regressor::Linear(m) => m.n_outputs(),
            Regressor::Svr(m) => m.rho.len(),
        }
    }

    /// The precision predictions are made in (f32 for every kind but a quantized MLP).
    pub fn precision(&self) -> Precision {
        match self {
            Regressor::Mlp(m) => m.precision(),
            Regressor::Linear(_) | Regressor::Svr(_) => Precision::F32,
        }
    }

    /// Predicts in `precision` from now on. Reduced precision is for the MLP, whose
    /// weights are what a prediction's time goes to; the baselines refuse it.
    pub fn set_precision(&mut self, precision: Precision) -> Result<()> {
        match self {
            Regressor::Mlp(m) => m.set_precision(precision),
            _ if precision == Precision::F32 => Ok(()),
            other => Err(LearnError::Setting(format!(
                "{} precision is for MLPs; a {} model predicts in f32",
                precision,
                other.kind().as_str()
            ))),
        }
    }

    /// The standardization of its raw inputs.
    pub fn input_scaling(&self) -> &Standardizer {
        match self {
            Regressor::Mlp(m) => &m.inputs,
            Regressor::Linear(m) => &m.inputs,
            Regressor::Svr(m) => &m.inputs,
        }
    }

    /// Replaces the standardization of its raw inputs (a calibration's correction folded in).
    pub fn set_input_scaling(&mut self, s: Standardizer) -> Result<()> {
        if s.dim() != self.n_inputs() {
            return Err(LearnError::Data(format!(
                "an input scaling of {} cells for {} inputs",
                s.dim(),
                self.n_inputs()
            )));
        }
        match self {
            Regressor::Mlp(m) => m.inputs = s,
            Regressor::Linear(m) => m.inputs = s,
            Regressor::Svr(m) => m.inputs = s,
        }
        Ok(())
    }

    /// Predicts row-major marker coordinates (mm) for row-major raw cell values (pF).
    pub fn predict(&self, inputs: &[f32]) -> Result<Vec<f32>> {
        let d = self.n_inputs();
        if d == 0 || !inputs.len().is_multiple_of(d) {
            return Err(LearnError::Data(format!(
                "{} input values is not a whole number of {d}-cell rows",
                inputs.len()
            )));
        }
        match self {
            Regressor::Mlp(m) => m.predict(inputs),
            Regressor::Linear(m) => Ok(m.predict(inputs)),
            Regressor::Svr(m) => Ok(m.predict(inputs)),
        }
    }

    /// The regressor as named tensors and metadata.
    pub fn to_parts(&self) -> Result<(Vec<(String, Tensor)>, RegressorMeta)> {
        let (ni, no) = (self.n_inputs(), self.n_outputs());
        let mut meta = RegressorMeta {
            kind: self.kind(),
            n_inputs: ni,
            n_outputs: no,
            inputs: Standardizer { mean: vec![0.0; ni], scale: vec![1.0; ni] },
            targets: Standardizer { mean: vec![0.0; no], scale: vec![1.0; no] },
            mlp: None,
            best_epoch: None,
            svr: None,
            ridge: None,
        };
        let tensors = match self {
            Regressor::Mlp(m) => {
                meta.inputs = m.inputs.clone();
                meta.targets = m.targets.clone();
                meta.mlp = Some(m.net.config().clone());
                meta.best_epoch = Some(m.best_epoch);
                m.net.tensors()
            }
            Regressor::Linear(m) => {
                meta.inputs = m.inputs.clone();
                meta.ridge = Some(m.ridge);
                vec![
                    ("linear.weights".into(), tensor_f64(&m.weights, (ni, no))?),
                    ("linear.intercept".into(), tensor_f64(&m.intercept, (1, no))?),
                ]
            }
            Regressor::Svr(m) => {
                meta.inputs = m.inputs.clone();
                meta.targets = m.targets.clone();
                meta.svr = Some(m.params);
                let ns = m.n_support();
                vec![
                    ("svr.support".into(), Tensor::from_slice(&m.support, (ns, ni), &Device::Cpu)?),
                    ("svr.coef".into(), tensor_f64(&m.coef, (ns, no))?),
                    ("svr.rho".into(), tensor_f64(&m.rho, (1, no))?),
                ]
            }
        };
        Ok((tensors, meta))
    }

    /// Rebuilds a regressor from [`Regressor::to_parts`]'s output.
    pub fn from_parts(tensors: &HashMap<String, Tensor>, meta: &RegressorMeta) -> Result<Regressor> {
        let (ni, no) = (meta.n_inputs, meta.n_outputs);
        if meta.inputs.dim() != ni || meta.targets.dim() != no {
            return Err(LearnError::Data("the scalings do not match the model's sizes".into()));
        }
        Ok(match meta.kind {
            ModelKind::Mlp => {
                let config =
                    meta.mlp.clone().ok_or_else(|| LearnError::Data("an MLP without its architecture".into()))?;
                Regressor::Mlp(TrainedMlp::new(
                    Mlp::from_tensors(&config, ni, no, tensors)?,
                    meta.inputs.clone(),
                    meta.targets.clone(),
                    meta.best_epoch.unwrap_or(0),
                ))
            }
            ModelKind::Linear => Regressor::Linear(LinearRegression {
                inputs: meta.inputs.clone(),
                weights: read_f64(tensors, "linear.weights", ni * no)?,
                intercept: read_f64(tensors, "linear.intercept", no)?,
                ridge: meta.ridge.unwrap_or(0.0),
            }),
            ModelKind::Svr => {
                let params = meta.svr.ok_or_else(|| LearnError::Data("an SVR without its hyperparameters".into()))?;
                let support = tensors
                    .get("svr.support")
                    .ok_or_else(|| LearnError::Data("the weights lack svr.support".into()))?
                    .to_dtype(DType::F32)?
                    .flatten_all()?
                    .to_vec1::<f32>()?;
                let ns = support.len() / ni.max(1);
                Regressor::Svr(SupportVectorRegression {
                    inputs: meta.inputs.clone(),
                    targets: meta.targets.clone(),
                    params,
                    coef: read_f64(tensors, "svr.coef", ns * no)?,
                    rho: read_f64(tensors, "svr.rho", no)?,
                    support,
                })
            }
        })
    }
}

/// Named tensors as safetensors bytes.
pub fn safetensors_bytes(tensors: &[(String, Tensor)]) -> Result<Vec<u8>> {
    safetensors::serialize(tensors.iter().map(|(n, t)| (n.as_str(), t)), None)
        .map_err(|e| LearnError::Data(format!("serializing weights: {e}")))
}

/// Named tensors from safetensors bytes.
pub fn tensors_from_bytes(bytes: &[u8]) -> Result<HashMap<String, Tensor>> {
    Ok(candle_core::safetensors::load_buffer(bytes, &Device::Cpu)?)
}
