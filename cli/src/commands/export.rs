//! `stretchcap export xdf SESSION --out F.xdf`: a session for tools that read XDF.

use stretchcap_workflows::export::{XdfSpec, export_xdf};

/// What a session can be exported as.
#[derive(clap::Subcommand, Debug)]
pub enum ExportCommand {
    /// The cell, synchronized and mocap streams as an XDF file (Lab Streaming Layer's
    /// format: pyxdf, MATLAB's load_xdf, MNE).
    Xdf(XdfSpec),
}

/// Runs `export`.
pub fn run(cmd: ExportCommand) -> anyhow::Result<()> {
    let ExportCommand::Xdf(args) = cmd;
    let done = export_xdf(&args)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&done)?);
        return Ok(());
    }
    for s in &done.streams {
        println!("{}: {} samples, {} channels", s.name, s.samples, s.channels);
    }
    println!("→ {}", done.out.display());
    Ok(())
}
