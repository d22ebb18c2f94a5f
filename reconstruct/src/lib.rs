//! The live reconstructor's computation: one round's cell capacitances in, the predicted
//! local marker positions and the dense sensor mesh out.
//!
//! The regressor (any [`Regressor`]: the paper's MLP or a baseline) maps the round's cells
//! to the markers' positions in the sensor's local (rest) frame. Those positions constrain
//! every marker vertex of the rest mesh in an ARAP deformation restricted to the subspace
//! of the markers' biharmonic coordinates ([`SubspaceArap`], Wang et al. 2015, the paper's
//! choice). The handle set never changes, so its KKT system is factored once at set-up;
//! each frame starts from the previous frame's transforms, so a few local–global steps
//! suffice. Each cell's baseline is kept matched to the model ([`baseline`]): re-zeroed on
//! request, and followed through rest moments against drift. No clock and no I/O here: the
//! stage times the two steps.

pub mod baseline;
mod error;
mod reconstructor;

pub use baseline::{BaselineChange, BaselineParams, BaselineTracker, BaselineTrigger, BaselineUpdate, RezeroError};
pub use error::ReconstructError;
pub use reconstructor::{ReconstructParams, Reconstructor};

pub use stretchcap_deform::subspace::SubspaceArap;
pub use stretchcap_learn::Regressor;
