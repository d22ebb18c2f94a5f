//! The steps of stretchcap's jobs as typed functions: each takes a spec (the same struct the
//! binary's subcommand fills from its flags, with `clap` derives behind this crate's `clap`
//! feature) and returns what it made. The demo and the studies chain these functions;
//! nothing here builds or parses an argument vector.
//!
//! * [`simulate`], [`record`] (live capture), [`replay`], [`import`]: sessions in;
//!   [`export`]: sessions out to other tools (XDF);
//! * [`label`] (with [`label_report`]), [`train`], [`eval`], [`calibrate`]: the labeler,
//!   trainer, evaluation over sessions and a model adapted to a new donning;
//! * [`demo`] (with [`demo_take`], [`demo_report`]), [`study`] (over [`pipeline`]);
//! * [`archive`]: sessions pushed to a lab archive (Delta Lake) and SQL over it;
//! * [`mesh`]: deforming any mesh by handles; [`observe`]: how a step reports progress.

mod error;

pub mod archive;
pub mod calibrate;
pub mod demo;
pub mod demo_figures;
pub mod demo_report;
pub mod demo_surface;
pub mod demo_take;
pub mod discover;
pub mod eval;
pub mod export;
pub mod import;
pub mod label;
pub mod label_report;
pub mod label_score;
pub mod mesh;
pub mod observe;
pub mod pipeline;
pub mod quantile;
pub mod record;
pub mod replay;
pub mod simulate;
pub mod status;
pub mod study;
pub mod template;
pub mod train;

pub use error::{Context, Error, Result};
pub use observe::{Observer, Quiet};

/// The multi-threaded tokio runtime a workflow runs its actors on.
pub(crate) fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting the async runtime")
}
