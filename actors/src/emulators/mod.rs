//! The emulators' I/O side: loading scenarios, recording a simulated take into a session,
//! and sending the board's bytes to a serial port and the mocap's packets over UDP in real
//! time. The worlds themselves are computed by `stretchcap-sim`, which does no I/O.

pub mod c3d_export;
pub mod natnet_server;
pub mod pace;
pub mod record;
pub mod serial_emitter;
pub mod shipped;
