//! `stretchcap calibrate MODEL (--session TAKE [--method M] | --rest TAKE) --out MODEL2`: a
//! trained model adapted to a new donning of its sheet, written as a new model directory;
//! the input model is never modified. A rest take and the input-affine method correct each
//! cell's reading, folded into the model's input scaling (`stretchcap_learn::calibrate`);
//! the output-layer and fine-tuning methods refit the MLP's weights on the labeled take
//! (`stretchcap_learn::refit`).

use std::path::{Path, PathBuf};

use crate::{Context, bail};
use stretchcap_learn::calibrate::{RestScaling, fit_input_affine, rest_factors, scaled_by};
use stretchcap_learn::refit::{FineTune, WeightRefit, fine_tune, refit_output_layer};
use stretchcap_learn::{CalibrationMethod, CalibrationRecord, Dataset, Regressor, Standardizer};
use stretchcap_models::{CARD_FILE, load_model, model_dir, save_model};
use stretchcap_stages::training_data::{load_rest_take, load_training_set};

/// Labeled rounds a calibration from mocap needs at the least (2.5 s of the prototype's
/// 8 Hz): three quarters fitted, the last quarter held out to stop on. Each round gives
/// three coordinates per marker against two parameters per cell, so 15 fitted rounds of
/// the 92-cell, 21-marker sheet are 945 equations for 184 unknowns, under a ridge.
pub const MIN_MOCAP_ROWS: usize = 20;
/// Complete rounds a rest calibration needs at the least.
pub const MIN_REST_ROUNDS: usize = 8;

/// How a labeled take corrects the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum MocapMethod {
    /// A gain and an offset per cell of the standardized inputs (linear or MLP).
    InputAffine,
    /// The MLP's output layer refitted in closed form, a ridge toward the trained one.
    OutputLayer,
    /// Every weight of the MLP trained further, pulled toward the trained weights and
    /// stopped at the best held-out error.
    FineTune,
}

impl MocapMethod {
    /// As `--method` spells it.
    pub fn name(self) -> &'static str {
        match self {
            MocapMethod::InputAffine => "input-affine",
            MocapMethod::OutputLayer => "output-layer",
            MocapMethod::FineTune => "fine-tune",
        }
    }

    /// As the card records it.
    pub fn recorded(self) -> CalibrationMethod {
        match self {
            MocapMethod::InputAffine => CalibrationMethod::MocapInputAffine,
            MocapMethod::OutputLayer => CalibrationMethod::MocapOutputLayer,
            MocapMethod::FineTune => CalibrationMethod::MocapFineTune,
        }
    }
}

/// Arguments of `calibrate`.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct CalibrateSpec {
    /// The trained model (its directory or model.json).
    pub model: PathBuf,
    /// A labeled take of the new donning (mocap present): a gain and an offset per cell
    /// fitted to its markers through the model.
    #[cfg_attr(feature = "clap", arg(long, conflicts_with = "rest", required_unless_present = "rest"))]
    pub session: Option<PathBuf>,
    /// A take of the rest pose after donning (no mocap needed): each cell's baseline (`C0`
    /// of eq. 7) re-estimated against the training sessions' rest readings.
    #[cfg_attr(feature = "clap", arg(long))]
    pub rest: Option<PathBuf>,
    /// With --rest: the take is of the donning the model already fits (the training
    /// donning, or the one it was calibrated to). It becomes the rest reading that later
    /// rest calibrations and live re-zeros compare against; the inputs are not changed.
    #[cfg_attr(feature = "clap", arg(long, requires = "rest"))]
    pub reference: bool,
    /// With --rest: scale each cell by its own rest ratio instead of by the sheet's common
    /// one (the median over the cells).
    #[cfg_attr(feature = "clap", arg(long, requires = "rest", conflicts_with = "reference"))]
    pub per_cell: bool,
    /// How a labeled take (--session) corrects the model.
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value_t = MocapMethod::InputAffine))]
    pub method: MocapMethod,
    /// Seconds of the take used, from its first round [default: 20 with --session, 3 with
    /// --rest].
    #[cfg_attr(feature = "clap", arg(long))]
    pub seconds: Option<f64>,
    /// The calibrated model's directory (new, or an earlier model to replace).
    #[cfg_attr(feature = "clap", arg(long))]
    pub out: PathBuf,
    /// Print the result as JSON.
    #[cfg_attr(feature = "clap", arg(long))]
    pub json: bool,
}

/// A calibrated model written.
#[derive(Debug, Clone)]
pub struct Calibrated {
    /// Its directory.
    pub dir: PathBuf,
    /// What the card now records of this calibration.
    pub record: CalibrationRecord,
}

/// Refuses an output that is the input model or a folder holding something other than a
/// model.
fn check_out(model: &Path, out: &Path) -> crate::Result<()> {
    let same = match (std::fs::canonicalize(model), std::fs::canonicalize(out)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same {
        bail!("--out {} is the model being calibrated; a calibration writes a new model", out.display());
    }
    let non_empty = std::fs::read_dir(out).map(|mut d| d.next().is_some()).unwrap_or(false);
    if non_empty && !out.join(CARD_FILE).is_file() {
        bail!("{} exists and is not a model directory; choose another --out", out.display());
    }
    Ok(())
}

/// Calibrates `spec.model` from the take `spec` names into `spec.out`.
pub fn calibrate(spec: &CalibrateSpec) -> crate::Result<Calibrated> {
    let model_path = model_dir(&spec.model);
    check_out(&model_path, &spec.out)?;
    let mut model = load_model(&model_path)?;
    let record = match (&spec.session, &spec.rest) {
        (Some(take), None) => from_mocap(&mut model, take, spec.seconds.unwrap_or(20.0), spec.method)?,
        (None, Some(take)) if spec.reference => rest_reference(take, spec.seconds.unwrap_or(3.0), &model)?,
        (None, Some(take)) => {
            let how = if spec.per_cell { RestScaling::PerCell } else { RestScaling::Common };
            let (record, scaling) = from_rest(&model, take, spec.seconds.unwrap_or(3.0), how)?;
            set_scaling(&mut model, scaling)?;
            record
        }
        _ => bail!("give one calibration take: --session (labeled, with mocap) or --rest (the rest pose)"),
    };
    model.card.calibrations.push(record.clone());
    save_model(&spec.out, &model.regressor, &model.card)?;
    Ok(Calibrated { dir: spec.out.clone(), record })
}

fn set_scaling(model: &mut stretchcap_models::LoadedModel, scaling: Standardizer) -> crate::Result<()> {
    model.regressor.set_input_scaling(scaling.clone())?;
    model.card.regressor.inputs = scaling;
    Ok(())
}

type Correction = (CalibrationRecord, Standardizer);

/// The rows (indices into `host_time_ns`, each a row's host time) of a take's first
/// `seconds`, counted from its first row: what a calibration from mocap reads.
pub fn rows_in_first_seconds(host_time_ns: &[u64], seconds: f64) -> Vec<usize> {
    let first = host_time_ns.first().copied().unwrap_or(0);
    let limit = first.saturating_add((seconds.max(0.0) * 1e9) as u64);
    (0..host_time_ns.len()).filter(|&i| host_time_ns[i] <= limit).collect()
}

/// The labeled rows of the first `seconds` of `take`, split into fitted and held-out
/// (the last quarter), with the take's id and the span used.
fn mocap_rows(
    model: &stretchcap_models::LoadedModel,
    take: &Path,
    seconds: f64,
) -> crate::Result<(Dataset, Dataset, String, f64, usize)> {
    let t = take.display();
    let set = load_training_set(&[take.to_path_buf()]).with_context(|| format!("reading the calibration take {t}"))?;
    model.card.check_sensor(&set.sensor).with_context(|| format!("calibrating from {t}"))?;
    let first = set.host_time_ns.first().copied().unwrap_or(0);
    let rows = rows_in_first_seconds(&set.host_time_ns, seconds);
    if rows.len() < MIN_MOCAP_ROWS {
        bail!(
            "the calibration take {t} has {} labeled rounds in its first {seconds} s; a calibration from mocap needs at least {MIN_MOCAP_ROWS}",
            rows.len()
        );
    }
    let (fit, held_out) = set.rows.subset(&rows).split_by_time(0.25)?;
    let span = rows.last().map_or(0, |&i| set.host_time_ns[i] - first) as f64 * 1e-9;
    Ok((fit, held_out, set.sessions.first().cloned().unwrap_or_default(), span, rows.len()))
}

fn from_mocap(
    model: &mut stretchcap_models::LoadedModel,
    take: &Path,
    seconds: f64,
    method: MocapMethod,
) -> crate::Result<CalibrationRecord> {
    let t = take.display();
    let (fit, held_out, take_id, span, rows) = mocap_rows(model, take, seconds)?;
    let held_out_rms_mm = match method {
        MocapMethod::InputAffine => {
            let f =
                fit_input_affine(&model.regressor, &fit, &held_out).with_context(|| format!("calibrating from {t}"))?;
            let scaling = f.affine.fold(model.regressor.input_scaling())?;
            set_scaling(model, scaling)?;
            f.held_out_rms_mm
        }
        MocapMethod::OutputLayer | MocapMethod::FineTune => {
            let Regressor::Mlp(mlp) = &model.regressor else {
                bail!(
                    "--method {} refits an MLP's weights; this is a {} model (use --method input-affine)",
                    method.name(),
                    model.regressor.kind().as_str()
                );
            };
            let r: WeightRefit = match method {
                MocapMethod::OutputLayer => refit_output_layer(mlp, &fit, &held_out),
                _ => fine_tune(mlp, &fit, &held_out, FineTune::default()),
            }
            .with_context(|| format!("calibrating from {t}"))?;
            let precision = model.regressor.precision();
            model.regressor = Regressor::Mlp(r.model);
            model.regressor.set_precision(precision)?;
            r.held_out_rms_mm
        }
    };
    Ok(CalibrationRecord {
        method: method.recorded(),
        take: take_id,
        take_path: t.to_string(),
        seconds: span,
        rows,
        held_out_rms_mm: Some(held_out_rms_mm),
        rest_cells_pf: None,
        software_version: env!("CARGO_PKG_VERSION").to_string(),
    })
}

/// The rest readings of `take`'s first `seconds`, refused for another sensor.
fn read_rest(
    model: &stretchcap_models::LoadedModel,
    take: &Path,
    seconds: f64,
) -> crate::Result<stretchcap_stages::training_data::RestTake> {
    let t = take.display();
    let rest = load_rest_take(take, seconds, MIN_REST_ROUNDS).with_context(|| format!("reading the rest take {t}"))?;
    model.card.check_sensor(&rest.sensor).with_context(|| format!("calibrating from {t}"))?;
    Ok(rest)
}

fn from_rest(
    model: &stretchcap_models::LoadedModel,
    take: &Path,
    seconds: f64,
    how: RestScaling,
) -> crate::Result<Correction> {
    let t = take.display();
    let rest = read_rest(model, take, seconds)?;
    // Against the rest the model expects now: a second rest calibration corrects the
    // first, it does not stack on it.
    let Some(expected) = model.card.expected_rest_pf() else {
        if model.card.calibrations.is_empty() {
            bail!(
                "the model's card has no rest baseline (it was trained before cards recorded one); give a rest take of its training donning with --reference first, or calibrate from a labeled take (--session)"
            );
        }
        bail!(
            "the model was last calibrated from a labeled take, whose correction has no single rest reading to re-zero against; give a rest take of that donning with --reference first, or calibrate the uncalibrated model"
        );
    };
    let factors = rest_factors(&expected, &rest.cells_pf, how).with_context(|| format!("calibrating from {t}"))?;
    let scaling = scaled_by(model.regressor.input_scaling(), &factors)?;
    // What the model now expects at rest: the reading that standardizes as `expected` did.
    let now_expected: Vec<f64> = expected.iter().zip(&factors).map(|(e, k)| e * k).collect();
    let record = CalibrationRecord {
        method: match how {
            RestScaling::Common => CalibrationMethod::RestCommon,
            RestScaling::PerCell => CalibrationMethod::RestBaseline,
        },
        take: rest.session_id,
        take_path: t.to_string(),
        seconds: rest.seconds,
        rows: rest.rounds,
        held_out_rms_mm: None,
        rest_cells_pf: Some(now_expected),
        software_version: env!("CARGO_PKG_VERSION").to_string(),
    };
    Ok((record, scaling))
}

/// A rest take of the donning the model fits, recorded as its rest reading.
fn rest_reference(
    take: &Path,
    seconds: f64,
    model: &stretchcap_models::LoadedModel,
) -> crate::Result<CalibrationRecord> {
    let t = take.display();
    let rest = read_rest(model, take, seconds)?;
    Ok(CalibrationRecord {
        method: CalibrationMethod::RestReference,
        take: rest.session_id,
        take_path: t.to_string(),
        seconds: rest.seconds,
        rows: rest.rounds,
        held_out_rms_mm: None,
        rest_cells_pf: Some(rest.cells_pf),
        software_version: env!("CARGO_PKG_VERSION").to_string(),
    })
}
