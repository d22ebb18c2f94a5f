//! `stretchcap bench ...`: the subcommands and their arguments; each calls its typed
//! function in `stretchcap-bench` and prints the figures it returns, as its Markdown table
//! or (`--json`) as one JSON document, with the process's peak resident memory.

use std::path::PathBuf;

use serde::Serialize;
use stretchcap_bench::{LiveArgs, Reported, Table, TrainArgs, peak_rss_mb};

use crate::commands::stdout::{emit, emit_json};

/// `bench`'s arguments.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    command: BenchCommand,
    /// Print the figures as one JSON document on stdout (nothing else goes to stdout).
    #[arg(long, global = true)]
    json: bool,
}

/// `bench` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum BenchCommand {
    /// Sustained write throughput of the session store for mocap-sized rows.
    Store {
        /// Rows to write.
        #[arg(long, default_value_t = 1_000_000)]
        rows: u64,
        /// Markers per mocap frame (the paper's sensors carry 21).
        #[arg(long, default_value_t = 21)]
        markers: i32,
        /// Where to write the session (default: a fresh folder under the temp dir, removed after).
        #[arg(long)]
        dir: Option<PathBuf>,
    },
    /// The readout on each layout: noise RMS with M^I alone and with M^II, solve time per frame.
    Sensor {
        /// Layout files.
        #[arg(default_values_t = ["config/sensors/paper-3x2.toml".to_string(), "config/sensors/prototype-92.toml".to_string(), "config/sensors/biceps-144.toml".to_string()])]
        layouts: Vec<String>,
        /// Measurement noise, pF (standard deviation per combination reading).
        #[arg(long, default_value_t = 0.05)]
        sigma_pf: f64,
        /// Noisy rounds per layout.
        #[arg(long, default_value_t = 2000)]
        rounds: usize,
        /// RNG seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// The highest rate the acquisition graph records with zero loss (a simulated take
    /// replayed at full speed through board, mocap-ingest, synchronizer and recorders).
    Acquisition {
        /// The rig: `one` board of the scenario's sheet, or `large`: four 144-cell boards
        /// (biceps sheets) and 200 markers at 360 Hz.
        #[arg(long, value_enum, default_value = "one")]
        rig: stretchcap_bench::Rig,
        /// The scenario of the one board's sheet (default: elbow); refused with `--rig large`.
        #[arg(long)]
        scenario: Option<String>,
        /// Simulated seconds.
        #[arg(long, default_value_t = 60.0)]
        seconds: f64,
        /// Replays of the one simulated take (the figures are the median's).
        #[arg(long, default_value_t = 1)]
        repeats: usize,
    },
    /// Simulated seconds per wall second for each scenario, bare and recorded to a session.
    Sim {
        /// Scenarios (default: every shipped one).
        scenarios: Vec<String>,
        /// Simulated seconds per scenario.
        #[arg(long, default_value_t = 30.0)]
        seconds: f64,
        /// Seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Labeling a simulated take (21 markers; dropouts raised until it has the tracks asked
    /// for), against the simulator's truth.
    Label {
        /// The scenario.
        #[arg(long, default_value = "elbow")]
        scenario: String,
        /// Mocap frames.
        #[arg(long, default_value_t = 17_000)]
        frames: usize,
        /// Marker dropouts per marker per minute (the shipped elbow has 4).
        #[arg(long, default_value_t = 14.0)]
        dropouts_per_min: f64,
        /// Seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// List every piece labeled differently from the truth (on stderr).
        #[arg(long)]
        verbose: bool,
    },
    /// The paper-size MLP: a training step (and its optimizer share), an epoch of 8,800
    /// rows, batch-1 inference latency.
    Train(TrainArgs),
    /// The live path (model → mesh) per model size against the memory-bandwidth floor.
    Live(LiveArgs),
    /// `GET /sessions` of the capture service over a folder of many sessions: the first
    /// listing and the listings after it (`docs/archive.md`).
    Sessions {
        /// Sessions in the folder.
        #[arg(long, default_value_t = 1000)]
        count: usize,
        /// Sessions per page.
        #[arg(long, default_value_t = 1000)]
        page: usize,
        /// Listings after the first.
        #[arg(long, default_value_t = 50)]
        repeats: usize,
    },
    /// One deformation of the bent elbow's mesh from its 21 marker vertices, per method:
    /// set-up, a solve, a new constraint set, and the error from the simulator's skin.
    Deform {
        /// The scenario.
        #[arg(long, default_value = "elbow")]
        scenario: String,
        /// Local–global iterations per solve.
        #[arg(long, default_value_t = 10)]
        iterations: usize,
    },
}

/// Runs a benchmark.
pub fn run(BenchArgs { command, json }: BenchArgs) -> anyhow::Result<()> {
    match command {
        BenchCommand::Store { rows, markers, dir } => show("store", stretchcap_bench::store(rows, markers, dir)?, json),
        BenchCommand::Sensor { layouts, sigma_pf, rounds, seed } => {
            show("sensor", stretchcap_bench::sensor(&layouts, sigma_pf, rounds, seed)?, json)
        }
        BenchCommand::Acquisition { rig, scenario, seconds, repeats } => {
            show("acquisition", stretchcap_bench::acquisition(rig, scenario.as_deref(), seconds, repeats)?, json)
        }
        BenchCommand::Sim { scenarios, seconds, seed } => {
            show("sim", stretchcap_bench::sim(&scenarios, seconds, seed)?, json)
        }
        BenchCommand::Label { scenario, frames, dropouts_per_min, seed, verbose } => {
            show("label", stretchcap_bench::label(&scenario, frames, dropouts_per_min, seed, verbose)?, json)
        }
        BenchCommand::Train(a) => show("train", stretchcap_bench::train(a)?, json),
        BenchCommand::Live(a) => show("live", stretchcap_bench::live(a)?, json),
        BenchCommand::Sessions { count, page, repeats } => {
            show("sessions", stretchcap_bench::sessions(count, page, repeats)?, json)
        }
        BenchCommand::Deform { scenario, iterations } => {
            show("deform", stretchcap_bench::deform(&scenario, iterations)?, json)
        }
    }
}

/// Prints a bench's figures: its table and the peak memory, or one JSON document.
fn show<T: Serialize + Table>(bench: &'static str, figures: T, json: bool) -> anyhow::Result<()> {
    let peak = peak_rss_mb();
    if json {
        return emit_json(&Reported { bench, peak_rss_mb: peak, figures });
    }
    let mut text = Vec::new();
    figures.write_table(&mut text)?;
    if let Some(mb) = peak {
        text.extend_from_slice(format!("(peak resident memory of the process: {mb:.0} MB)\n").as_bytes());
    }
    emit(&String::from_utf8_lossy(&text))
}
