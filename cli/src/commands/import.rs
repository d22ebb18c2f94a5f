//! `stretchcap import mocap FILE --out SESSION`: mocap data captured elsewhere.

use stretchcap_workflows::import::{ImportSpec, import};

use super::stdout::{JsonFlag, emit_json};

/// What can be imported.
#[derive(clap::Subcommand, Debug)]
pub enum ImportCommand {
    /// A C3D file or a Motive CSV export as a session with a `mocap_frames` stream.
    Mocap {
        #[command(flatten)]
        spec: ImportSpec,
        #[command(flatten)]
        json: JsonFlag,
    },
}

/// Runs `import`.
pub fn run(cmd: ImportCommand) -> anyhow::Result<()> {
    let ImportCommand::Mocap { spec: args, json } = cmd;
    let i = import(&args)?;
    for w in &i.warnings {
        eprintln!("warning: {}: {w}", args.file.display());
    }
    if json.json {
        return emit_json(&serde_json::json!({"file": args.file, "out": args.out, "import": i}));
    }
    if args.break_tracks.is_some() {
        println!("tracks broken: {} ghost observations added, the file's labels left out", i.ghost_observations);
    }
    println!(
        "{}: {} frames at {} Hz ({:.1} s), {} tracks, {} marker observations",
        args.out.display(),
        i.frames,
        i.rate_hz,
        i.seconds,
        i.tracks,
        i.observations
    );
    Ok(())
}
