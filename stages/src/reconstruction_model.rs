//! Loading a model for the live reconstructor: the model directory, its sensor checked
//! against the session's layout, and the layout's mesh (built once, for the reconstructor
//! and for the viewer).

use std::path::Path;
use std::sync::Arc;

use std::path::PathBuf;

use stretchcap_models::{ModelFileError, load_model};
use stretchcap_reconstruct::{BaselineParams, ReconstructParams};
use stretchcap_sensor::mesh::{MeshParams, build_mesh};
use stretchcap_sensor::{Layout, MeshError, SensorMesh};

use crate::graph::LiveReconstruction;
use crate::label_take::{MarkerModelError, marker_model_of_mesh};
use crate::reconstructor::{ReconstructionModel, ReconstructorOutputs};
use crate::training_data::sensor_identity;

/// Why a model cannot reconstruct a layout.
#[derive(Debug, thiserror::Error)]
pub enum LoadReconstructionError {
    /// The model directory could not be read.
    #[error(transparent)]
    Model(#[from] ModelFileError),
    /// The model was trained for another sensor.
    #[error("the model {model} cannot reconstruct this sensor: {source}")]
    OtherSensor {
        /// The model directory.
        model: PathBuf,
        /// What differs.
        source: stretchcap_learn::LearnError,
    },
    /// The layout could not be meshed.
    #[error("meshing layout {layout}: {source}")]
    Mesh {
        /// The layout's name.
        layout: String,
        /// Why.
        source: MeshError,
    },
    /// The layout's markers do not fit its mesh.
    #[error("layout {layout}: {source}")]
    Markers {
        /// The layout's name.
        layout: String,
        /// Why.
        source: MarkerModelError,
    },
}

/// A graph's reconstructor (without watchers yet) and the layout's mesh it was built from.
pub struct LoadedReconstruction {
    /// For [`crate::graph::GraphSpec::reconstruction`].
    pub reconstruction: LiveReconstruction,
    /// The layout's mesh (the viewer's scene).
    pub mesh: SensorMesh,
}

/// The reconstructor for `layout` from the model directory `model` (`live`: rounds arrive
/// now); refuses a model trained for another sensor, naming what differs.
pub fn load_reconstruction(
    model: &Path,
    layout: &Layout,
    live: bool,
) -> Result<LoadedReconstruction, LoadReconstructionError> {
    let loaded = load_model(model)?;
    loaded
        .card
        .check_sensor(&sensor_identity(layout))
        .map_err(|source| LoadReconstructionError::OtherSensor { model: model.to_path_buf(), source })?;
    let mesh = build_mesh(layout, MeshParams::default())
        .map_err(|source| LoadReconstructionError::Mesh { layout: layout.name.clone(), source })?;
    let markers = marker_model_of_mesh(layout, &mesh, None)
        .map_err(|source| LoadReconstructionError::Markers { layout: layout.name.clone(), source })?;
    let model = ReconstructionModel {
        regressor: Arc::new(loaded.regressor),
        mesh: Arc::new(markers.mesh),
        marker_vertices: markers.marker_vertices,
        params: ReconstructParams::default(),
        baseline: BaselineParams::default(),
        expected_rest_pf: loaded.card.expected_rest_pf(),
        replay_rezeros: Vec::new(),
    };
    let reconstruction = LiveReconstruction {
        model,
        live,
        watchers: ReconstructorOutputs::default(),
        cell_watchers: Vec::new(),
        labeled_watchers: Vec::new(),
        rezero: Default::default(),
        // Live rounds take a core when they come; a replay has no deadline to keep.
        realtime: live.then_some(stretchcap_actors::LIVE_PRIORITY),
    };
    Ok(LoadedReconstruction { reconstruction, mesh })
}
