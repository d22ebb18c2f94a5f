//! `stretchcap demo`: the whole job on simulated hardware, in one command.

use stretchcap_workflows::demo::{DemoSpec, demo};

use super::stdout::{JsonFlag, emit_json};
use crate::progress::Bars;

/// `demo`'s arguments: the workflow's, and how to print.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    spec: DemoSpec,
    #[command(flatten)]
    json: JsonFlag,
}

/// Runs `demo` and prints its table (or its report as JSON).
pub fn run(Args { spec: args, json }: Args) -> anyhow::Result<()> {
    let report = demo(&args, &Bars::new(args.quiet))?;
    let out = &args.out;
    let (train, test, models) = (out.join("train"), out.join("test"), out.join("models"));
    if json.json {
        emit_json(&report)?;
    } else {
        println!("{}", report.text(&train, &test, &models, &out.join("report.html")));
    }
    let (same, of) = report.replay_identical;
    if same != of {
        anyhow::bail!("the replay did not reproduce the live reconstruction: {same} of {of} meshes identical");
    }
    Ok(())
}
