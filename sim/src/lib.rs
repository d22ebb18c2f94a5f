//! The simulated capture world, the stand-in for hardware in every test and demo. Pure: it
//! computes bytes and truths and leaves the sending to thin emitters.
//!
//! * [`DeviceClock`]: a device's own clock, with an offset and a drift against the host.
//! * [`BoardEmulator`]: the sensor board's firmware. It steps through the layout's switching
//!   schedule; each reading takes the time its NE555 periods take; it emits wire-protocol
//!   frames (`stretchcap_protocol::board`) stamped by the board clock.
//! * [`FaultInjector`]: seeded byte-level faults (corruption, drops) with a log of what it did.

mod board;
mod device_clock;
mod faults;

pub use board::{BoardEmulator, BoardParams, Emitted};
pub use device_clock::DeviceClock;
pub use faults::{ByteFaults, FaultInjector, FaultLog};
