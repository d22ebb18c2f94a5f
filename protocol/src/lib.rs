//! Wire codecs shared by the emulators (which encode) and the acquisition stages (which
//! decode). Pure: bytes in, frames out; no I/O, so every decoder can be fuzzed directly.
//!
//! * [`board`]: the sensor board's serial protocol (COBS framing, versioned, CRC-32).
//! * [`natnet`]: OptiTrack's NatNet 3.0–4.1 frame-of-data, server-info and connect packets.

pub mod board;
pub mod natnet;
