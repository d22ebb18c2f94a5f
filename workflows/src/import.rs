//! `stretchcap import mocap FILE --out SESSION`: mocap data captured elsewhere (C3D, or
//! Motive's CSV export) as a session whose `mocap_frames` stream the later commands read
//! like a recorded one's.

use std::path::PathBuf;

use crate::{Context, bail};
use stretchcap_formats::{ImportedTake, import_c3d, import_motive_csv};
use stretchcap_schemas::HostTimeNs;
use stretchcap_schemas::streams::{MocapFrame, MocapMarker};
use stretchcap_sessions::{Anchors, FlushPolicy, Session};
use stretchcap_sim::track_breaks::{BreakParams, Broken, break_tracks};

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
    /// Make the take raw-looking, as a live system reports it: every trajectory cut into
    /// pieces with new ids at gaps and at random moments, ghosts added (rates in
    /// docs/labeling.md), the file's labels dropped; for scoring a labeler against them.
    #[cfg_attr(feature = "clap", arg(long, value_name = "SEED"))]
    pub break_tracks: Option<u64>,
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
    let mut take: ImportedTake = match format {
        MocapFormat::C3d => import_c3d(&args.file)?,
        MocapFormat::MotiveCsv => import_motive_csv(&args.file)?,
    };
    if take.frames.iter().all(|f| f.markers.is_empty()) {
        bail!(
            "{}: holds no marker observations ({} frames, {} point columns): nothing to import",
            args.file.display(),
            take.frames.len(),
            take.track_labels.len()
        );
    }
    let broken = args.break_tracks.map(|seed| {
        let params = BreakParams::default();
        let (frames, b) = break_take(&take.frames, take.rate_hz, &params, seed);
        take.frames = frames;
        take.track_labels = Vec::new();
        serde_json::json!({
            "seed": seed,
            "cuts_per_min": params.cuts_per_min,
            "ghosts_per_s": params.ghosts_per_s,
            "ghost_s": params.ghost_s,
            "reflections": params.reflections,
            "reflection_mm": params.reflection_mm,
            "stray_mm": params.stray_mm,
            "tracks": b.tracks,
            "cuts": b.cuts,
            "ghost_observations": b.ghost_observations,
        })
    });
    let config = serde_json::json!({
        "kind": "import",
        "format": match format { MocapFormat::C3d => "c3d", MocapFormat::MotiveCsv => "motive-csv" },
        "file": args.file.display().to_string(),
        "rate_hz": take.rate_hz,
        "track_labels": take.track_labels,
        "warnings": take.warnings,
        "broken_tracks": broken,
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
        warnings: take.warnings,
        ghost_observations: broken.as_ref().and_then(|b| b["ghost_observations"].as_u64()).unwrap_or(0) as usize,
        frames: n,
        rate_hz: take.rate_hz,
        seconds: last.0 as f64 * 1e-9,
        tracks: take.track_labels.len(),
        observations: markers,
    })
}

/// `frames` broken as [`break_tracks`] does, as mocap rows (markers no longer labeled).
fn break_take(frames: &[MocapFrame], rate_hz: f64, params: &BreakParams, seed: u64) -> (Vec<MocapFrame>, Broken) {
    let input: Vec<Vec<(i32, [f64; 3])>> = frames
        .iter()
        .map(|f| f.markers.iter().map(|m| (m.track_id, [m.x_mm, m.y_mm, m.z_mm].map(f64::from))).collect())
        .collect();
    let broken = break_tracks(&input, rate_hz, params, seed);
    let rows = frames
        .iter()
        .zip(&broken.frames)
        .map(|(f, obs)| MocapFrame {
            markers: obs
                .iter()
                .map(|o| match o.source {
                    // The file's own value, bit for bit, so a score can match it.
                    Some(k) => MocapMarker { track_id: o.track_id, labeled: false, ..f.markers[k] },
                    None => MocapMarker {
                        track_id: o.track_id,
                        x_mm: o.position_mm[0] as f32,
                        y_mm: o.position_mm[1] as f32,
                        z_mm: o.position_mm[2] as f32,
                        residual_mm: 0.0,
                        labeled: false,
                    },
                })
                .collect(),
            ..f.clone()
        })
        .collect();
    (rows, broken)
}

/// What an import made.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Imported {
    /// Deviations from the format the file has and the import tolerated.
    pub warnings: Vec<String>,
    /// Ghost observations added by `--break-tracks`.
    pub ghost_observations: usize,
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
