//! `stretchcap import mocap FILE --out SESSION`: mocap data captured elsewhere (C3D, or
//! Motive's CSV export) as a session whose `mocap_frames` stream the later commands read
//! like a recorded one's.

use std::path::PathBuf;

use anyhow::{Context, bail};
use stretchcap_actors::stages::c3d_source::{ImportedTake, import_c3d};
use stretchcap_actors::stages::motive_csv_source::import_motive_csv;
use stretchcap_schemas::HostTimeNs;
use stretchcap_schemas::streams::MocapFrame;
use stretchcap_sessions::{Anchors, FlushPolicy, Session};

/// What can be imported.
#[derive(clap::Subcommand, Debug)]
pub enum ImportCommand {
    /// Marker data: a C3D file or a Motive CSV export.
    Mocap(MocapArgs),
}

/// The file formats `import mocap` reads.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum MocapFormat {
    /// C3D (read with c3dio).
    C3d,
    /// OptiTrack Motive's CSV export, with its header information.
    MotiveCsv,
}

/// Arguments of `import mocap`.
#[derive(clap::Args, Debug)]
pub struct MocapArgs {
    /// The file to import.
    file: PathBuf,
    /// The new session's directory.
    #[arg(long)]
    out: PathBuf,
    /// The file's format (default: from its extension, `.c3d` or `.csv`).
    #[arg(long, value_enum)]
    format: Option<MocapFormat>,
}

/// Runs `import`.
pub fn run(cmd: ImportCommand) -> anyhow::Result<()> {
    let ImportCommand::Mocap(args) = cmd;
    let ext = args.file.extension().map(|e| e.to_string_lossy().to_lowercase()).unwrap_or_default();
    let format = match (args.format, ext.as_str()) {
        (Some(f), _) => f,
        (None, "c3d") => MocapFormat::C3d,
        (None, "csv") => MocapFormat::MotiveCsv,
        (None, _) => bail!("{}: cannot tell the format from the extension; pass --format", args.file.display()),
    };
    let take: ImportedTake = match format {
        MocapFormat::C3d => import_c3d(&args.file)?,
        MocapFormat::MotiveCsv => import_motive_csv(&args.file)?,
    };
    let config = serde_json::json!({
        "kind": "import",
        "format": match format { MocapFormat::C3d => "c3d", MocapFormat::MotiveCsv => "motive-csv" },
        "file": args.file.display().to_string(),
        "rate_hz": take.rate_hz,
        "track_labels": take.track_labels,
    });
    let session = Session::create(
        &args.out,
        config,
        Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 },
        FlushPolicy::default(),
    )
    .with_context(|| format!("creating {}", args.out.display()))?;
    let mut writer = session.writer::<MocapFrame>()?;
    let (n, last) = (take.frames.len(), take.frames.last().map_or(HostTimeNs(0), |f| f.host_time_ns));
    let markers: usize = take.frames.iter().map(|f| f.markers.len()).sum();
    for f in take.frames {
        let t = f.host_time_ns;
        writer.append(f, t)?;
    }
    writer.close()?;
    session.close(serde_json::json!({ "clean": true, "frames": n, "tracks": take.track_labels.len() }))?;
    println!(
        "{}: {n} frames at {} Hz ({:.1} s), {} tracks, {markers} marker observations",
        args.out.display(),
        take.rate_hz,
        last.0 as f64 * 1e-9,
        take.track_labels.len()
    );
    Ok(())
}
