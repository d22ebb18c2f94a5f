//! `stretchcap simulate`: a complete simulated session.

use stretchcap_workflows::simulate::{SimulateSpec, simulate};

use crate::progress::Bars;

/// Runs `simulate`.
pub fn run(args: SimulateSpec) -> anyhow::Result<()> {
    let done = simulate(&args, &Bars::new(args.json || args.quiet))?;
    let s = &done.summary;
    if args.quiet {
        // Nothing to print.
    } else if args.json {
        println!("{}", serde_json::to_string_pretty(&done.status)?);
    } else {
        println!(
            "{}: {:.1} s simulated: {} board rounds, {} mocap frames, {} track ids ({} on markers), {} serial bytes",
            args.out.display(),
            s.seconds,
            s.rounds,
            s.mocap_frames,
            s.tracks,
            s.marker_tracks,
            s.serial_bytes
        );
        if let Some(p) = done.c3d {
            println!("C3D: {}", p.display());
        }
    }
    Ok(())
}
