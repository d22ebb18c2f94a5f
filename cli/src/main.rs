//! `stretchcap`: the command-line entry point.

mod bench;
mod commands;
mod exit;
mod layout;
mod progress;
mod sim;

/// mimalloc instead of the system allocator: with glibc's per-thread arenas, the service's
/// resident memory grew to three times its live heap over a few minutes of 10× capture
/// (heaptrack: 134 MB live, 450 MB resident) and did not come back between sessions.
/// The `system-alloc` feature leaves it out, so that heap profilers that hook `malloc`
/// (heaptrack, valgrind) see every allocation.
#[cfg(not(feature = "system-alloc"))]
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use clap::{Parser, Subcommand};

/// Dense 3D surface deformation capture from stretchable capacitive sensor arrays.
#[derive(Parser, Debug)]
#[command(name = "stretchcap", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Summarize a recorded session (recovering it first if its writer crashed).
    Inspect(commands::inspect::Args),
    /// Session configuration files.
    #[command(subcommand)]
    Config(commands::config::ConfigCommand),
    /// Sensor layouts: validate, mesh, readout matrix, exports for fabrication.
    #[command(subcommand)]
    Layout(layout::LayoutCommand),
    /// Label a session's mocap tracks with the sensor's marker vertices, or a template's
    /// markers (elastic proxies); `label score` scores a labeling against a labeled take.
    Label(commands::label::Args),
    /// Marker templates for `label --template`: from a labeled take or a sensor layout.
    #[command(subcommand)]
    Template(commands::template::TemplateCommand),
    /// Train a regressor (MLP, linear, SVR) from cell capacitances to marker positions.
    Train(commands::train::Args),
    /// A trained model's marker error on a labeled session.
    Eval(stretchcap_workflows::eval::EvalSpec),
    /// Adapt a trained model to a new donning, from a short labeled take or a rest take.
    Calibrate(stretchcap_workflows::calibrate::CalibrateSpec),
    /// The paper's tables regenerated on simulated sessions.
    Study(commands::study::StudyArgs),
    /// Mesh tools: deform a mesh by moving some of its vertices.
    #[command(subcommand)]
    Mesh(commands::mesh::MeshCommand),
    /// Simulate a complete session (raw streams and truth) as fast as the machine allows.
    Simulate(stretchcap_workflows::simulate::SimulateSpec),
    /// Record a session live: the board on its serial port, the mocap over NatNet.
    Record(commands::record::RecordArgs),
    /// The whole job on simulated hardware: record, label, train, reconstruct live, score.
    Demo(commands::demo::Args),
    /// Reconstruct the sensor live from the board alone with a trained model (no mocap).
    Live(commands::record::LiveArgs),
    /// The long-running lab capture service: sources kept warm, sessions on command.
    Serve(commands::serve::Args),
    /// Control a running `serve`: start, stop, annotate, list sessions, status.
    Ctl(commands::ctl::Args),
    /// Re-run the acquisition graph from a session's raw streams into a new session.
    Replay(stretchcap_workflows::replay::ReplaySpec),
    /// Import data captured elsewhere (C3D, Motive CSV) as a session.
    #[command(subcommand)]
    Import(commands::import::ImportCommand),
    /// Export a session for other tools (XDF, Lab Streaming Layer's format).
    #[command(subcommand)]
    Export(commands::export::ExportCommand),
    /// A lab archive of Delta Lake tables: `archive push` publishes sessions into it.
    #[command(subcommand)]
    Archive(commands::archive::ArchiveCommand),
    /// SQL over a lab archive (DataFusion), read in place: `sessions` and a table per stream.
    Query(stretchcap_workflows::archive::QuerySpec),
    /// Mocap systems: `mocap discover` lists the NatNet servers on the network.
    #[command(subcommand)]
    Mocap(commands::mocap::MocapCommand),
    /// Run the board or mocap emulator live, in real time.
    #[command(subcommand)]
    Sim(sim::SimCommand),
    /// Benchmarks whose figures go into docs/benchmarks.md.
    Bench(bench::BenchArgs),
}

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_env("STRETCHCAP_LOG").unwrap_or_else(|_| {
            // delta-rs warns once per binary column that it keeps no statistics of it.
            tracing_subscriber::EnvFilter::new("warn,deltalake_core::writer::stats=error")
        }))
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Inspect(args) => commands::inspect::run(args),
        Command::Config(cmd) => commands::config::run(cmd),
        Command::Layout(cmd) => layout::run(cmd),
        Command::Label(args) => commands::label::run(args),
        Command::Train(args) => commands::train::run(args),
        Command::Eval(args) => commands::eval::run(args),
        Command::Calibrate(args) => commands::calibrate::run(args),
        Command::Study(cmd) => commands::study::run(cmd),
        Command::Mesh(cmd) => commands::mesh::run(cmd),
        Command::Template(cmd) => commands::template::run(cmd),
        Command::Simulate(args) => commands::simulate::run(args),
        Command::Mocap(cmd) => commands::mocap::run(cmd),
        Command::Sim(cmd) => sim::run(cmd),
        Command::Replay(args) => commands::replay::run(args),
        Command::Serve(args) => commands::serve::run(args),
        Command::Ctl(args) => commands::ctl::run(args),
        Command::Record(args) => commands::record::run(args),
        Command::Demo(args) => commands::demo::run(args),
        Command::Live(args) => commands::record::run_live(args),
        Command::Import(cmd) => commands::import::run(cmd),
        Command::Export(cmd) => commands::export::run(cmd),
        Command::Archive(cmd) => commands::archive::run(cmd),
        Command::Query(spec) => commands::archive::run_query(spec),
        Command::Bench(cmd) => bench::run(cmd),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            exit::code_of(&e).into()
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]
    use super::*;

    /// The workflows build specs from their own defaults (`TrainSpec::new`,
    /// `WorldSpec::shipped`); they must be the command line's.
    #[test]
    fn typed_defaults_match_the_command_lines() {
        let Command::Train(commands::train::Args { spec: parsed, .. }) =
            Cli::try_parse_from(["stretchcap", "train", "S"]).unwrap().command
        else {
            panic!("not train")
        };
        let built = stretchcap_workflows::train::TrainSpec::new(vec!["S".into()]);
        assert_eq!(format!("{parsed:?}"), format!("{built:?}"));
        let Command::Simulate(parsed) = Cli::try_parse_from(["stretchcap", "simulate", "--out", "O"]).unwrap().command
        else {
            panic!("not simulate")
        };
        assert_eq!(parsed.world, stretchcap_emulators::world::WorldSpec::shipped("elbow"));
    }
}
