//! `stretchcap demo`: the whole job on simulated hardware, in one command.

use stretchcap_workflows::demo::{DemoSpec, demo};

use crate::progress::Bars;

/// Runs `demo` and prints its table.
pub fn run(args: DemoSpec) -> anyhow::Result<()> {
    let report = demo(&args, &Bars::new(args.quiet))?;
    let out = &args.out;
    let (train, test, models) = (out.join("train"), out.join("test"), out.join("models"));
    println!("{}", report.text(&train, &test, &models, &out.join("report.html")));
    let (same, of) = report.replay_identical;
    if same != of {
        anyhow::bail!("the replay did not reproduce the live reconstruction: {same} of {of} meshes identical");
    }
    Ok(())
}
