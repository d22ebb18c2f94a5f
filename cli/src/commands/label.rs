//! `stretchcap label SESSION`: the paper's labeler over a session.

use stretchcap_workflows::label::{LabelSpec, label};

/// Runs `label`.
pub fn run(args: LabelSpec) -> anyhow::Result<()> {
    let done = label(&args)?;
    let (summary, dir) = (&done.summary, args.session.display());
    if args.quiet {
        // Nothing to print.
    } else if args.json {
        let mut v = serde_json::to_value(summary)?;
        v["seconds"] = done.seconds.into();
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{dir}: {} tracks ({} pieces): {} assigned, {} outliers, {} rejected, {} unresolved; {} of {} frames kept ({} filled); {:.1} s",
            summary.tracks_in,
            summary.pieces,
            summary.tracks_assigned,
            summary.outliers,
            summary.rejected,
            summary.unresolved,
            summary.frames_kept,
            summary.frames,
            summary.frames_filled,
            done.seconds
        );
    }
    Ok(())
}
