//! `stretchcap record` and `stretchcap live`: live capture from the lab's devices.

use stretchcap_workflows::record::{LiveSpec, RecordSpec, capture};

use crate::progress::Bars;

fn print_summary(dir: &std::path::Path) -> anyhow::Result<()> {
    let summary = stretchcap_sessions::inspect(dir)?;
    println!("{}", dir.display());
    for s in &summary.streams {
        println!("  {:<20} {:>9} rows", s.name, s.rows);
    }
    Ok(())
}

/// Runs `record`.
pub fn run(args: RecordSpec) -> anyhow::Result<()> {
    let dir = capture(&args, true, &Bars::new(args.quiet))?;
    if !args.quiet {
        print_summary(&dir)?;
    }
    Ok(())
}

/// Runs `live`: `record` with the model and without the mocap.
pub fn run_live(args: LiveSpec) -> anyhow::Result<()> {
    let dir = capture(&args.as_record(), false, &Bars::new(args.quiet))?;
    if !args.quiet {
        print_summary(&dir)?;
    }
    Ok(())
}
