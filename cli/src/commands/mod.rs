//! One module per subcommand.

pub mod bench;
pub mod bench_acq;
pub mod bench_label;
pub mod bench_sim;
pub mod bench_train;
pub mod config;
pub mod eval;
pub mod import;
pub mod inspect;
pub mod label;
pub mod label_report;
pub mod layout;
pub mod mesh;
pub mod pipeline;
pub mod plot;
pub mod record;
pub mod replay;
pub mod sim;
pub mod sim_args;
pub mod simulate;
pub mod status;
pub mod study;
pub mod train;
