//! `stretchcap replay SESSION --out DIR`: the acquisition graph re-run from raw streams.

use stretchcap_workflows::replay::{ReplaySpec, replay};

use crate::progress::Bars;

/// Runs `replay`.
pub fn run(args: ReplaySpec) -> anyhow::Result<()> {
    let done = replay(&args, &Bars::new(args.quiet))?;
    let rows = |name: &str| done.summary.streams.iter().find(|s| s.name == name).map_or(0, |s| s.rows);
    if args.quiet {
        // Nothing to print.
    } else if args.json {
        println!("{}", serde_json::to_string_pretty(&done.summary)?);
    } else {
        println!(
            "{}: {} serial chunks and {} datagrams replayed, all recorded; {} cell frames, {} synchronized frames",
            done.dir.display(),
            done.sent.0,
            done.sent.1,
            rows("cell_frames"),
            rows("synced_frames")
        );
    }
    Ok(())
}
