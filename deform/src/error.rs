//! Why a deformation could not be set up or solved.

/// A deformation error.
#[derive(Debug, thiserror::Error)]
pub enum DeformError {
    /// The mesh is not usable.
    #[error("mesh: {0}")]
    Mesh(String),
    /// A constraint or handle names a vertex the mesh does not have, or repeats one.
    #[error("constraint: {0}")]
    Constraint(String),
    /// A linear system could not be factored (e.g. a part of the mesh has no constraint).
    #[error("factorization failed: {0}")]
    Factor(String),
}
