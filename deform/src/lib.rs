//! Elastic deformation of the sensor mesh (pure: no async, no I/O).
//!
//! * [`laplacian`]: cotangent Laplacian and lumped mass matrix (open sheets and closed
//!   cylinders alike).
//! * [`arap`]: as-rigid-as-possible deformation with positional constraints, over every
//!   vertex; one sparse Cholesky per constraint set, cached and reused across iterations
//!   and frames.
//! * [`biharmonic`]: biharmonic coordinates of a handle set (Wang et al. 2015).
//! * [`subspace`]: ARAP restricted to the linear subspace those coordinates span, with an
//!   affine transform per handle and rotation clusters (Wang et al. 2015): what the
//!   labeler and the live reconstructor use; a frame costs a few products of matrices a
//!   few handles wide, whichever handles it constrains.

pub mod arap;
pub mod biharmonic;
mod error;
pub mod laplacian;
mod rotation;
pub mod subspace;
mod trimesh;

pub use error::DeformError;
pub use rotation::{Rigid, procrustes};
pub use trimesh::TriMesh;
