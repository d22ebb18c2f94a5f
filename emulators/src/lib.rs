//! The emulated devices' I/O side: the shipped scenarios and layouts (embedded from
//! `config/`), recording a simulated take into a session, and sending the board's bytes to
//! a serial port and the mocap's packets over UDP in real time. The worlds themselves are
//! computed by `stretchcap-sim`, which does no I/O.

pub mod live;
pub mod natnet_server;
pub mod record;
pub mod serial_emitter;
pub mod shipped;
pub mod world;
pub mod world_thread;
