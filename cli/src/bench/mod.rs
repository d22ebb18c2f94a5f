//! `stretchcap bench ...`: the benchmarks of `stretchcap-bench`, their tables on stdout.

pub use stretchcap_bench::BenchCommand;

/// Runs a benchmark.
pub fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    Ok(stretchcap_bench::run(cmd, &mut std::io::stdout().lock())?)
}
