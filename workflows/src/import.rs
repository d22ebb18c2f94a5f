//! `stretchcap import mocap FILE --out SESSION`: mocap data captured elsewhere (C3D, or
//! Motive's CSV export) as a session whose `mocap_frames` stream the later commands read
//! like a recorded one's.

use std::path::PathBuf;

use crate::{Context, bail};
use stretchcap_formats::{ImportedTake, import_c3d, import_motive_csv};
use stretchcap_schemas::HostTimeNs;
use stretchcap_schemas::streams::MocapFrame;
use stretchcap_sessions::{Anchors, FlushPolicy, Session};

/// The file formats `import mocap` reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum MocapFormat {
    /// C3D (read with c3dio).
    C3d,
    /// OptiTrack Motive's CSV export, with its header information.
    MotiveCsv,
}

/// Arguments of `import mocap`.
#[derive(Debug)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct ImportSpec {
    /// The file to import.
    pub file: PathBuf,
    /// The new session's directory.
    #[cfg_attr(feature = "clap", arg(long))]
    pub out: PathBuf,
    /// The file's format (default: from its extension, `.c3d` or `.csv`).
    #[cfg_attr(feature = "clap", arg(long, value_enum))]
    pub format: Option<MocapFormat>,
}

/// Imports the file `args.file` as the session `args.out`.
pub fn import(args: &ImportSpec) -> crate::Result<Imported> {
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
    Ok(Imported {
        frames: n,
        rate_hz: take.rate_hz,
        seconds: last.0 as f64 * 1e-9,
        tracks: take.track_labels.len(),
        observations: markers,
    })
}

/// What an import made.
#[derive(Clone, Copy, Debug)]
pub struct Imported {
    /// Mocap frames.
    pub frames: usize,
    /// Their rate, Hz.
    pub rate_hz: f64,
    /// The take's length, s.
    pub seconds: f64,
    /// Tracks.
    pub tracks: usize,
    /// Marker observations.
    pub observations: usize,
}
