//! Mocap data captured elsewhere, from a C3D file (read with c3dio), as `mocap_frames` rows.
//!
//! A point is seen in a frame when its residual is not negative (the C3D mark for an
//! invalid point). Every run of frames in which a column is seen becomes one track, as a
//! mocap system reports a marker that reappears under a new id; a file's labels are kept
//! per track id in the returned label list. Units follow `POINT:UNITS` (`mm`, `cm`, `m`).
//! The host timeline is the file's: frame `i` at `i / rate`.
//!
//! Tolerated, each with a warning in [`ImportedTake::warnings`], as ezc3d and the Python
//! `c3d` package tolerate them: what the patched c3dio tolerates (`vendor/c3dio/PATCHES.md`);
//! no `POINT:UNITS` (the unit is then read off the data: metres if the points span less
//! than 10 units, else millimetres, the two units real files use); and every point of the
//! file marked invalid while holding coordinates (a writer that left the residual words
//! unset): the points are then taken as seen where they are finite and not all zero.

use std::path::Path;

use stretchcap_schemas::streams::{MocapFrame, MocapMarker};
use stretchcap_schemas::{FrameIndex, HostTimeNs};

/// Why a C3D file could not be imported.
#[derive(Debug, thiserror::Error)]
pub enum C3dImportError {
    /// It could not be read.
    #[error("{file}: {source}")]
    Read {
        /// The file.
        file: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// c3dio could not parse it.
    #[error("{file}: not a readable C3D file: {message}")]
    Parse {
        /// The file.
        file: String,
        /// c3dio's reason.
        message: String,
    },
    /// A value the import cannot use.
    #[error("{file}: {message}")]
    Value {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
}

/// An imported take.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportedTake {
    /// One row per frame.
    pub frames: Vec<MocapFrame>,
    /// For track id `k` (from 1), the label of the column it came from: `labels[k - 1]`.
    pub track_labels: Vec<String>,
    /// The frame rate, Hz.
    pub rate_hz: f64,
    /// Deviations from the format that the import tolerated, one line each.
    pub warnings: Vec<String>,
}

/// Reads `path`.
pub fn import_c3d(path: &Path) -> Result<ImportedTake, C3dImportError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| C3dImportError::Read { file: file.clone(), source })?;
    parse_c3d(&bytes, &file)
}

/// Reads a C3D file's bytes (`file` names it in errors).
pub fn parse_c3d(bytes: &[u8], file: &str) -> Result<ImportedTake, C3dImportError> {
    let file = file.to_string();
    let c3d = c3dio::C3d::from_bytes(bytes)
        .map_err(|e| C3dImportError::Parse { file: file.clone(), message: format!("{e:?}") })?;
    let p = &c3d.points;
    let rate = f64::from(p.frame_rate);
    if !(rate.is_finite() && rate > 0.0) {
        return Err(C3dImportError::Value { file, message: format!("POINT:RATE is {rate}, not a frame rate") });
    }
    let mut warnings: Vec<String> = c3d.points.warnings.iter().chain(&c3d.analog.warnings).cloned().collect();
    let (rows, cols) = (p.rows(), p.cols());
    let finite = |f: usize, c: usize| {
        let q = &p[(f, c)].point;
        q.iter().all(|v| v.is_finite()) && q.iter().any(|&v| v != 0.0)
    };
    let flagged_invalid = (0..rows).all(|f| (0..cols).all(|c| p[(f, c)].residual < 0.0));
    let with_coordinates =
        (0..rows).flat_map(|f| (0..cols).map(move |c| (f, c))).filter(|&(f, c)| finite(f, c)).count();
    let ignore_residuals = flagged_invalid && with_coordinates > 0;
    if ignore_residuals {
        warnings.push(format!(
            "every point is marked invalid (negative residual word), yet {with_coordinates} of {} hold coordinates: taken as seen where finite and not all zero",
            rows * cols
        ));
    }
    let seen = |f: usize, c: usize| {
        let point = &p[(f, c)];
        if ignore_residuals { finite(f, c) } else { point.residual >= 0.0 && point.point.iter().all(|v| v.is_finite()) }
    };
    let units: String = p.units.iter().collect::<String>().trim().to_lowercase();
    let to_mm = match units.as_str() {
        "mm" => 1.0,
        "cm" => 10.0,
        "m" => 1000.0,
        "" => {
            let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
            for f in 0..rows {
                for c in (0..cols).filter(|&c| seen(f, c)) {
                    for k in 0..3 {
                        lo[k] = lo[k].min(p[(f, c)].point[k]);
                        hi[k] = hi[k].max(p[(f, c)].point[k]);
                    }
                }
            }
            let span = (0..3).map(|k| hi[k] - lo[k]).fold(0.0f32, f32::max);
            let (unit, scale) = if span < 10.0 { ("m", 1000.0) } else { ("mm", 1.0) };
            // This says more than c3dio's own note of the missing parameter.
            warnings.retain(|w| !w.starts_with("POINT:UNITS"));
            warnings.push(format!("POINT:UNITS is missing or blank; the points span {span:.3} units, taken as {unit}"));
            scale
        }
        other => {
            return Err(C3dImportError::Value { file, message: format!("POINT:UNITS {other:?} is not mm, cm or m") });
        }
    };
    let mut current: Vec<Option<i32>> = vec![None; cols];
    let mut labels = Vec::new();
    let mut frames = Vec::with_capacity(rows);
    for f in 0..rows {
        let t_s = (f64::from(p.first_frame.max(1)) - 1.0 + f as f64) / rate;
        let mut markers = Vec::new();
        for (c, track) in current.iter_mut().enumerate() {
            let point = &p[(f, c)];
            if !seen(f, c) {
                *track = None;
                continue;
            }
            let id = *track.get_or_insert_with(|| {
                labels.push(p.labels.get(c).cloned().unwrap_or_else(|| format!("column {c}")).trim().to_string());
                labels.len() as i32
            });
            markers.push(MocapMarker {
                track_id: id,
                x_mm: point.point[0] * to_mm as f32,
                y_mm: point.point[1] * to_mm as f32,
                z_mm: point.point[2] * to_mm as f32,
                residual_mm: point.residual.max(0.0) * to_mm as f32,
                labeled: true,
            });
        }
        frames.push(MocapFrame {
            frame: FrameIndex(f as u64),
            mocap_time_s: t_s,
            transmit_time_s: t_s,
            host_time_ns: HostTimeNs((f as f64 * 1e9 / rate).round() as u64),
            markers,
        });
    }
    Ok(ImportedTake { frames, track_labels: labels, rate_hz: rate, warnings })
}
