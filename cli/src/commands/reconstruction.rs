//! Loading a model for the live reconstructor: the model directory, its sensor checked
//! against the session's layout, and the layout's mesh (built once, for the reconstructor
//! and for the viewer).

use std::path::Path;
use std::sync::Arc;

use anyhow::Context;
use stretchcap_actors::graph::LiveReconstruction;
use stretchcap_actors::model_files::load_model;
use stretchcap_actors::stages::label_take::marker_model_of_mesh;
use stretchcap_actors::stages::reconstructor::{ReconstructionModel, ReconstructorOutputs};
use stretchcap_actors::stages::training_data::sensor_identity;
use stretchcap_reconstruct::ReconstructParams;
use stretchcap_sensor::mesh::{MeshParams, build_mesh};
use stretchcap_sensor::{Layout, SensorMesh};

/// A graph's reconstructor (without watchers yet) and the layout's mesh it was built from.
pub struct LoadedReconstruction {
    /// For [`stretchcap_actors::graph::GraphSpec::reconstruction`].
    pub reconstruction: LiveReconstruction,
    /// The layout's mesh (the viewer's scene).
    pub mesh: SensorMesh,
}

/// The reconstructor for `layout` from the model directory `model` (`live`: rounds arrive
/// now); refuses a model trained for another sensor, naming what differs.
pub fn load_reconstruction(model: &Path, layout: &Layout, live: bool) -> anyhow::Result<LoadedReconstruction> {
    let loaded = load_model(model)?;
    loaded
        .card
        .check_sensor(&sensor_identity(layout))
        .with_context(|| format!("the model {} cannot reconstruct this sensor", model.display()))?;
    let mesh = build_mesh(layout, MeshParams::default()).with_context(|| format!("meshing layout {}", layout.name))?;
    let markers =
        marker_model_of_mesh(layout, &mesh, None).map_err(|e| anyhow::anyhow!("layout {}: {e}", layout.name))?;
    let model = ReconstructionModel {
        regressor: Arc::new(loaded.regressor),
        mesh: Arc::new(markers.mesh),
        marker_vertices: markers.marker_vertices,
        params: ReconstructParams::default(),
    };
    let reconstruction = LiveReconstruction {
        model,
        live,
        watchers: ReconstructorOutputs::default(),
        cell_watchers: Vec::new(),
        labeled_watchers: Vec::new(),
    };
    Ok(LoadedReconstruction { reconstruction, mesh })
}
