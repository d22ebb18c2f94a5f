//! Acquisition logic, pure: what the board, mocap-ingest and synchronizer stages compute,
//! without their I/O, so that live capture and replay run the same code.
//!
//! * [`RoundAssembler`]: decoded board frames → per-reading rows and per-round cell frames
//!   (parasitic subtracted, least-squares solve, missing rows solved from the rows present),
//!   board resets as epochs, sequence gaps counted.
//! * [`ClockEstimator`]: a device clock mapped onto the host clock, offset and drift fitted to
//!   the lower envelope of (device time, arrival time) pairs.
//! * [`TrackBuffer`]: mocap tracks interpolated at a sensor round's instant.
//! * [`Unwrapper`]: a wrapping 32-bit µs counter made monotonic.

mod clock;
mod interp;
mod rounds;
mod unwrap;

pub use clock::{ClockEstimator, ClockFit};
pub use interp::{Interpolated, Markers, TrackBuffer};
pub use rounds::{AssemblerStats, RoundAssembler, RoundOutput};
pub use unwrap::Unwrapper;
