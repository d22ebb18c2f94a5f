//! One module per command outside the groups: each turns its parsed arguments into a
//! workflow call and prints what came back.

pub mod archive;
pub mod calibrate;
pub mod config;
pub mod ctl;
pub mod demo;
pub mod eval;
pub mod export;
pub mod import;
pub mod inspect;
pub mod label;
pub mod mesh;
pub mod mocap;
pub mod record;
pub mod replay;
pub mod serve;
pub mod simulate;
pub mod stdout;
pub mod study;
pub mod template;
pub mod train;
