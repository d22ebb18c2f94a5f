//! Loading a model for the live reconstructor: the model directory, its sensor checked
//! against the session's layout, and the layout's rest mesh and marker vertices.

use std::path::Path;
use std::sync::Arc;

use anyhow::Context;
use stretchcap_actors::model_files::load_model;
use stretchcap_actors::stages::label_take::marker_model;
use stretchcap_actors::stages::reconstructor::ReconstructionModel;
use stretchcap_actors::stages::training_data::sensor_identity;
use stretchcap_reconstruct::ReconstructParams;
use stretchcap_sensor::Layout;

/// The reconstructor's model for `layout` from the model directory `model`; refuses a model
/// trained for another sensor, naming what differs.
pub fn load_reconstruction(model: &Path, layout: &Layout) -> anyhow::Result<ReconstructionModel> {
    let loaded = load_model(model)?;
    loaded
        .card
        .check_sensor(&sensor_identity(layout))
        .with_context(|| format!("the model {} cannot reconstruct this sensor", model.display()))?;
    let markers = marker_model(layout, None).map_err(|e| anyhow::anyhow!("layout {}: {e}", layout.name))?;
    Ok(ReconstructionModel {
        regressor: Arc::new(loaded.regressor),
        mesh: Arc::new(markers.mesh),
        marker_vertices: markers.marker_vertices,
        params: ReconstructParams::default(),
    })
}
