//! What can go wrong while reconstructing.

/// A reconstruction error.
#[derive(Debug, thiserror::Error)]
pub enum ReconstructError {
    /// The model and the mesh disagree (marker count), or a round has the wrong cell count.
    #[error("{0}")]
    Shape(String),
    /// The regressor failed.
    #[error("prediction: {0}")]
    Predict(#[from] stretchcap_learn::LearnError),
    /// The deformation failed.
    #[error("deformation: {0}")]
    Deform(#[from] stretchcap_deform::DeformError),
}
