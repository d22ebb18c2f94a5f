//! The model's JSON sidecar: what it is, what it was trained on and for which sensor, and how
//! well it did. A model refuses rounds from a sensor it was not trained for.

use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::metrics::ErrorStats;
use crate::mlp::EpochReport;
use crate::mlp::Precision;
use crate::trained::RegressorMeta;

/// The sidecar's format version.
pub const CARD_VERSION: u32 = 1;

/// Which sensor a model belongs to.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SensorIdentity {
    /// The layout's name.
    pub layout_name: String,
    /// SHA-256 of the layout's canonical specification.
    pub layout_sha256: String,
    /// SHA-256 of the marker set (marker cells and frame markers).
    pub markers_sha256: String,
    /// Number of cells (inputs).
    pub cells: usize,
    /// Number of markers (outputs / 3).
    pub markers: usize,
}

/// Summary of a fit, for the card.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitSummary {
    /// Training rows.
    pub train_rows: usize,
    /// Validation rows (the last part of each session in time).
    pub validation_rows: usize,
    /// Validation error (per-frame errors dropped).
    pub validation: Option<ErrorStats>,
    /// Per-epoch history (MLP only).
    pub epochs: Vec<EpochReport>,
    /// Wall time of the fit, s.
    pub seconds: f64,
    /// Other candidates tried (SVR tuning), as (setting, validation mean mm).
    pub tried: Vec<(serde_json::Value, f64)>,
}

/// The sidecar.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelCard {
    /// [`CARD_VERSION`].
    pub format_version: u32,
    /// The stretchcap version that wrote it.
    pub software_version: String,
    /// The sensor.
    pub sensor: SensorIdentity,
    /// The training sessions, by id (directory name) and path.
    pub sessions: Vec<String>,
    /// Kind, sizes, scalings, settings.
    pub regressor: RegressorMeta,
    /// How the fit went.
    pub fit: FitSummary,
    /// The precision the model predicts in when loaded (f32 unless chosen; cards written
    /// before the field read as f32).
    #[serde(default)]
    pub inference_precision: Precision,
    /// Each cell's capacitance at the rest pose of the training sessions, pF (the median
    /// over the rows whose markers lie nearest their rest positions): the baseline a rest
    /// calibration scales a new donning's readings to. Absent in cards written before it.
    #[serde(default)]
    pub rest_cells_pf: Option<Vec<f64>>,
    /// The calibrations applied since training, oldest first.
    #[serde(default)]
    pub calibrations: Vec<CalibrationRecord>,
}

/// How a model was calibrated to a donning.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CalibrationMethod {
    /// Per-cell gain and offset of the inputs fitted to a labeled take's markers.
    MocapInputAffine,
    /// The MLP's output layer refitted to a labeled take's markers (closed form, ridge).
    MocapOutputLayer,
    /// Every weight of the MLP fine-tuned on a labeled take, stopped on its held-out part.
    MocapFineTune,
    /// Per-cell baselines re-estimated from a take of the rest pose, without mocap.
    RestBaseline,
    /// The sheet's common baseline change (the median over the cells) from a take of the
    /// rest pose, without mocap.
    RestCommon,
    /// A take of the rest pose of the donning the model now fits, recorded as the rest
    /// reading later rest calibrations and re-zeros compare against; the inputs unchanged.
    RestReference,
}

/// One calibration, as the card records it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationRecord {
    /// How.
    pub method: CalibrationMethod,
    /// The take's session id.
    pub take: String,
    /// The take's directory, as given.
    pub take_path: String,
    /// Seconds of the take used (from its first round).
    pub seconds: f64,
    /// Rounds used: fitted and held out (mocap), or averaged (rest).
    pub rows: usize,
    /// The held-out rows' RMS coordinate error before and after, mm (mocap only).
    pub held_out_rms_mm: Option<[f64; 2]>,
    /// What the model now expects at rest, pF per cell (rest only): the reading measured,
    /// or for a common scaling the earlier expectation times the sheet's common change.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rest_cells_pf: Option<Vec<f64>>,
    /// The stretchcap version that calibrated.
    pub software_version: String,
}

impl ModelCard {
    /// The rest reading the model expects, pF per cell: the last rest calibration's or rest
    /// reference's, or the training baseline when none came after it; `None` without a
    /// baseline, or after a mocap calibration (it has no single rest reading).
    pub fn expected_rest_pf(&self) -> Option<Vec<f64>> {
        match self.calibrations.last() {
            None => self.rest_cells_pf.clone(),
            Some(c)
                if matches!(
                    c.method,
                    CalibrationMethod::RestBaseline | CalibrationMethod::RestCommon | CalibrationMethod::RestReference
                ) =>
            {
                c.rest_cells_pf.clone()
            }
            Some(_) => None,
        }
    }

    /// Refuses a sensor other than the one trained for, naming what differs.
    pub fn check_sensor(&self, sensor: &SensorIdentity) -> Result<()> {
        let mine = &self.sensor;
        let mut diffs = Vec::new();
        if mine.layout_sha256 != sensor.layout_sha256 {
            diffs.push(format!(
                "layout {:?} ({}) vs {:?} ({})",
                mine.layout_name,
                short(&mine.layout_sha256),
                sensor.layout_name,
                short(&sensor.layout_sha256)
            ));
        }
        if mine.markers_sha256 != sensor.markers_sha256 {
            diffs.push(format!("marker set {} vs {}", short(&mine.markers_sha256), short(&sensor.markers_sha256)));
        }
        if mine.cells != sensor.cells || mine.markers != sensor.markers {
            diffs.push(format!(
                "{} cells / {} markers vs {} / {}",
                mine.cells, mine.markers, sensor.cells, sensor.markers
            ));
        }
        if diffs.is_empty() {
            Ok(())
        } else {
            Err(LearnError::Incompatible(format!("the model was trained for another sensor: {}", diffs.join("; "))))
        }
    }
}

fn short(h: &str) -> &str {
    h.get(..12).unwrap_or(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id(layout: &str, markers: &str) -> SensorIdentity {
        SensorIdentity {
            layout_name: "p".into(),
            layout_sha256: layout.into(),
            markers_sha256: markers.into(),
            cells: 92,
            markers: 21,
        }
    }

    #[test]
    fn another_layout_or_marker_set_is_refused_by_name() {
        let meta = RegressorMeta {
            kind: crate::ModelKind::Linear,
            n_inputs: 92,
            n_outputs: 63,
            inputs: crate::Standardizer { mean: vec![0.0; 92], scale: vec![1.0; 92] },
            targets: crate::Standardizer { mean: vec![0.0; 63], scale: vec![1.0; 63] },
            mlp: None,
            best_epoch: None,
            svr: None,
            ridge: Some(0.0),
        };
        let card = ModelCard {
            format_version: CARD_VERSION,
            software_version: "t".into(),
            sensor: id("aaaa", "bbbb"),
            sessions: vec![],
            regressor: meta,
            fit: FitSummary {
                train_rows: 0,
                validation_rows: 0,
                validation: None,
                epochs: vec![],
                seconds: 0.0,
                tried: vec![],
            },
            inference_precision: Precision::F32,
            rest_cells_pf: Some(vec![1.0; 92]),
            calibrations: vec![],
        };
        // A card written before the precision, rest and calibration fields reads as f32,
        // without a rest baseline, never calibrated.
        let mut json = serde_json::to_value(&card).unwrap();
        for key in ["inference_precision", "rest_cells_pf", "calibrations"] {
            json.as_object_mut().unwrap().remove(key);
        }
        let old: ModelCard = serde_json::from_value(json).unwrap();
        assert_eq!((old.inference_precision, old.rest_cells_pf, old.calibrations), (Precision::F32, None, vec![]));
        assert!(card.check_sensor(&id("aaaa", "bbbb")).is_ok());
        let e = card.check_sensor(&id("cccc", "bbbb")).unwrap_err().to_string();
        assert!(e.contains("layout") && e.contains("cccc"), "{e}");
        let e = card.check_sensor(&id("aaaa", "dddd")).unwrap_err().to_string();
        assert!(e.contains("marker set"), "{e}");
    }
}
