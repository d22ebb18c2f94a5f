//! The sensor model of a two-layer stretchable capacitive sensor array (Glauser et al. 2019,
//! Sections 3.1–3.2 and Appendix B). Pure computation: no async and no I/O beyond parsing.
//!
//! * [`Layout`]: electrode strips of the top and bottom conductive layers, read from a TOML
//!   layout file ([`Layout::from_toml`]). Its [`Cell`]s are the overlaps of one top and one
//!   bottom strip, computed by polygon boolean operations.
//! * [`Readout`]: the measurement combinations (rows `M^I` and `M^II`) and the matrix `M` with
//!   `M · C_cells = C_measured`; [`CellSolver`] solves it in the least-squares sense with a
//!   pseudo-inverse computed once per layout (and once per set of missing rows).
//! * [`physics`]: the NE555 readout, parasitic subtraction, `C/C0 = (A/A0)^2` and its
//!   per-triangle form (eq. 7).
//! * [`mesh`]: cells as triangle fans inside a constrained Delaunay triangulation (spade),
//!   flat or closed into a cylinder; OBJ/PLY export.
//! * [`naive`]: the mutual-capacitance scan that the paper's Fig. 5 shows ghosting, computed
//!   honestly from the capacitor network.

mod error;
pub mod export;
pub mod generate;
mod layout;
pub mod mesh;
pub mod naive;
pub mod physics;
mod readout;
mod solve;

pub use error::LayoutError;
pub use layout::spec::{LayoutSpec, MarkerSpec, OutlineSpec, ShapeSpec, StripSpec, TopologySpec};
pub use layout::{Cell, Layer, Layout, Strip, Topology};
pub use mesh::{MeshError, MeshParams, SensorMesh, build_mesh};
pub use readout::{Part, Readout, ReadoutRow};
pub use solve::{CellSolver, SolveError};
