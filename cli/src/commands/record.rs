//! `stretchcap record` and `stretchcap live`: live capture from the lab's devices.

use stretchcap_workflows::record::{LiveSpec, RecordSpec, capture};

use super::stdout::{JsonFlag, emit_json};
use crate::progress::Bars;

/// `record`'s arguments: the workflow's, and how to print.
#[derive(clap::Args, Debug)]
pub struct RecordArgs {
    #[command(flatten)]
    spec: RecordSpec,
    #[command(flatten)]
    json: JsonFlag,
}

/// `live`'s arguments: the workflow's, and how to print.
#[derive(clap::Args, Debug)]
pub struct LiveArgs {
    #[command(flatten)]
    spec: LiveSpec,
    #[command(flatten)]
    json: JsonFlag,
}

fn print_summary(dir: &std::path::Path, json: JsonFlag) -> anyhow::Result<()> {
    let summary = stretchcap_sessions::inspect(dir)?;
    if json.json {
        return emit_json(&summary);
    }
    println!("{}", dir.display());
    for s in &summary.streams {
        println!("  {:<20} {:>9} rows", s.name, s.rows);
    }
    Ok(())
}

/// Runs `record`.
pub fn run(RecordArgs { spec: args, json }: RecordArgs) -> anyhow::Result<()> {
    let dir = capture(&args, true, &Bars::new(args.quiet))?;
    if !args.quiet || json.json {
        print_summary(&dir, json)?;
    }
    Ok(())
}

/// Runs `live`: `record` with the model and without the mocap.
pub fn run_live(LiveArgs { spec: args, json }: LiveArgs) -> anyhow::Result<()> {
    let dir = capture(&args.as_record(), false, &Bars::new(args.quiet))?;
    if !args.quiet || json.json {
        print_summary(&dir, json)?;
    }
    Ok(())
}
