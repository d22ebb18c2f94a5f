//! The capture graph's stages, each a thin actor around a pure crate, and what feeds them.
//! Every input comes through a typed `Edge` (a kameo `Recipient`), so a live source (a
//! serial port, a socket) and a replay of a recorded raw stream feed a stage alike.
//!
//! * sources: [`serial_source`], [`natnet_source`], [`replay_source`], and the capture
//!   service's [`source_switch`];
//! * acquisition: [`board`] (the readout solve inside it), [`mocap`] (mocap-ingest),
//!   [`synchronizer`];
//! * learning: [`labeler`] (batch or online; [`label_take`] turns its results into rows),
//!   [`trainer`] (over [`training_data`]), [`reconstructor`] (with
//!   [`reconstruction_model`] to load one, and [`warm_ups`] to keep its live path warm);
//! * wiring: [`graph`] builds the acquisition graph, [`lab`] reads what a lab config names.

pub mod board;
pub mod graph;
pub mod lab;
pub mod label_take;
pub mod labeler;
pub mod mocap;
pub mod natnet_discover;
pub mod natnet_source;
pub mod reconstruction_model;
pub mod reconstructor;
pub mod replay_source;
pub mod serial_source;
pub mod source_switch;
pub mod synchronizer;
pub mod trainer;
pub mod training_data;
pub mod warm_ups;
