//! The stages' actor and end-to-end tests, one module per stage or fault, in one binary: a
//! binary per file linked and instantiated tokio, kameo and arrow six times over (~240 s of
//! a clean build's CPU on the 2-core CI machine, `cargo build --timings`).

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

mod acquisition;
mod board_stage;
mod natnet_reconnect;
mod reconstructor_stage;
mod rig;
mod serial_backlog;
mod sync_fault;
