//! `stretchcap export xdf SESSION --out F.xdf`: a session's cell, synchronized and mocap
//! streams as one XDF file (Lab Streaming Layer's format), for labs whose tools read XDF
//! (pyxdf, MATLAB's load_xdf, MNE, SigViewer).
//!
//! Timestamps are the session's host clock in seconds (`host_time_ns / 1e9`), the same
//! clock for every stream, so the clock offsets are zero; each header's `<desc>` carries the
//! session id and the wall-clock time of host time zero (`wall_origin_ns`). Every channel is
//! `double64`. A frame's markers vary in number and id, XDF's channels do not: mocap and
//! synchronized frames have as many marker slots as the fullest frame, each slot
//! `track_id, x, y, z` (mm) in the frame's order, NaN where a frame has fewer markers.

use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::Context;
use stretchcap_formats::{XdfChannel, XdfStreamInfo, XdfWriter};
use stretchcap_schemas::StreamRecord;
use stretchcap_schemas::streams::{CellFrame, MocapFrame, SyncedFrame};
use stretchcap_sessions::{Manifest, StreamReader};

/// Arguments of `export xdf`.
#[derive(Debug)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct XdfSpec {
    /// The session to export.
    pub session: PathBuf,
    /// The XDF file to write.
    #[cfg_attr(feature = "clap", arg(long))]
    pub out: PathBuf,
    /// Print the summary as JSON.
    #[cfg_attr(feature = "clap", arg(long))]
    pub json: bool,
}

/// What an export wrote: samples per stream.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Exported {
    /// The file written.
    pub out: PathBuf,
    /// Each stream's name, samples and channels.
    pub streams: Vec<ExportedStream>,
}

/// One exported stream.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ExportedStream {
    /// The XDF stream's name (the session stream's).
    pub name: String,
    /// Samples written.
    pub samples: u64,
    /// Channels.
    pub channels: usize,
}

/// Rows per sample chunk.
const CHUNK: usize = 1024;

fn channel(label: String, unit: &str, kind: &str) -> XdfChannel {
    XdfChannel { label, unit: unit.into(), kind: kind.into() }
}

fn marker_channels(slots: usize) -> Vec<XdfChannel> {
    (0..slots)
        .flat_map(|m| {
            [
                channel(format!("m{m}_track_id"), "", "TrackId"),
                channel(format!("m{m}_x"), "mm", "PositionX"),
                channel(format!("m{m}_y"), "mm", "PositionY"),
                channel(format!("m{m}_z"), "mm", "PositionZ"),
            ]
        })
        .collect()
}

fn cell_channels(cells: usize) -> Vec<XdfChannel> {
    (0..cells).map(|c| channel(format!("cell_{c}"), "pF", "Capacitance")).collect()
}

/// Marker slots: `track_id, x, y, z` each, NaN-padded to `slots`.
fn slots(out: &mut Vec<f64>, markers: impl Iterator<Item = (i32, f32, f32, f32)>, slots: usize) {
    let start = out.len();
    for (id, x, y, z) in markers.take(slots) {
        out.extend([f64::from(id), f64::from(x), f64::from(y), f64::from(z)]);
    }
    out.resize(start + 4 * slots, f64::NAN);
}

/// Reads every row of stream `R` in order, batch by batch.
fn each_batch<R: StreamRecord>(session: &Path, mut f: impl FnMut(Vec<R>) -> crate::Result<()>) -> crate::Result<()> {
    let reader = StreamReader::<R>::open(session).with_context(|| format!("reading {}", R::STREAM))?;
    for batch in reader {
        f(batch.with_context(|| format!("reading {}", R::STREAM))?)?;
    }
    Ok(())
}

/// Writes every row of stream `R` as samples of XDF stream `id` (`values` makes a row's
/// channels), [`CHUNK`] rows a chunk; returns the samples written.
fn write_stream<R: StreamRecord, W: std::io::Write>(
    xdf: &mut XdfWriter<W>,
    session: &Path,
    id: u32,
    out_err: &dyn Fn() -> String,
    values: impl Fn(&R) -> Vec<f64>,
) -> crate::Result<u64> {
    let mut n = 0u64;
    each_batch::<R>(session, |rows| {
        for chunk in rows.chunks(CHUNK) {
            let samples: Vec<(f64, Vec<f64>)> = chunk.iter().map(|r| (seconds(r.host_time_ns()), values(r))).collect();
            n += samples.len() as u64;
            xdf.samples(id, &samples).with_context(out_err)?;
        }
        Ok(())
    })?;
    Ok(n)
}

fn seconds(host_time_ns: u64) -> f64 {
    host_time_ns as f64 * 1e-9
}

/// Writes the session `spec.session` as the XDF file `spec.out`.
pub fn export_xdf(spec: &XdfSpec) -> crate::Result<Exported> {
    let session = spec.session.as_path();
    let manifest = Manifest::read(session).with_context(|| format!("reading session {}", session.display()))?;
    // Sizes first: cells per round, and the most markers in any frame.
    let (mut cells, mut mocap_slots, mut synced_slots) = (0usize, 0usize, 0usize);
    each_batch::<CellFrame>(session, |rows| {
        cells = rows.iter().map(|r| r.cells_pf.len()).fold(cells, usize::max);
        Ok(())
    })?;
    each_batch::<MocapFrame>(session, |rows| {
        mocap_slots = rows.iter().map(|r| r.markers.len()).fold(mocap_slots, usize::max);
        Ok(())
    })?;
    each_batch::<SyncedFrame>(session, |rows| {
        synced_slots = rows.iter().map(|r| r.markers.len()).fold(synced_slots, usize::max);
        Ok(())
    })?;
    let file = std::fs::File::create(&spec.out).with_context(|| format!("creating {}", spec.out.display()))?;
    let datetime = wall_iso8601(manifest.anchors.wall_origin_ns);
    let mut xdf = XdfWriter::new(BufWriter::new(file), &datetime).context("writing the XDF header")?;
    let desc = |stream: &str| {
        vec![
            ("session_id".to_string(), manifest.session_id.clone()),
            ("stream".to_string(), stream.to_string()),
            ("wall_origin_ns".to_string(), manifest.anchors.wall_origin_ns.to_string()),
            ("clock".to_string(), "session host time, s".to_string()),
        ]
    };
    let info = |name: &str, kind: &str, channels: Vec<XdfChannel>| XdfStreamInfo {
        name: name.into(),
        kind: kind.into(),
        source_id: format!("stretchcap:{}:{name}", manifest.session_id),
        nominal_srate: 0.0,
        channels,
        desc: desc(name),
    };
    let mut exported = Vec::new();
    let out_err = || format!("writing {}", spec.out.display());

    let cells_of = |pf: &[f64]| {
        let mut v = pf.to_vec();
        v.resize(cells, f64::NAN);
        v
    };
    let id = xdf.add_stream(info(CellFrame::STREAM, "Capacitance", cell_channels(cells))).with_context(out_err)?;
    let n = write_stream::<CellFrame, _>(&mut xdf, session, id, &out_err, |r| cells_of(&r.cells_pf))?;
    exported.push(ExportedStream { name: CellFrame::STREAM.into(), samples: n, channels: cells });

    let mut channels = cell_channels(cells);
    channels.extend(marker_channels(synced_slots));
    let width = channels.len();
    let id = xdf.add_stream(info(SyncedFrame::STREAM, "Mocap", channels)).with_context(out_err)?;
    let n = write_stream::<SyncedFrame, _>(&mut xdf, session, id, &out_err, |r| {
        let mut v = cells_of(&r.cells_pf);
        slots(&mut v, r.markers.iter().map(|m| (m.track_id, m.x_mm, m.y_mm, m.z_mm)), synced_slots);
        v
    })?;
    exported.push(ExportedStream { name: SyncedFrame::STREAM.into(), samples: n, channels: width });

    let id = xdf.add_stream(info(MocapFrame::STREAM, "Mocap", marker_channels(mocap_slots))).with_context(out_err)?;
    let n = write_stream::<MocapFrame, _>(&mut xdf, session, id, &out_err, |r| {
        let mut v = Vec::with_capacity(4 * mocap_slots);
        slots(&mut v, r.markers.iter().map(|m| (m.track_id, m.x_mm, m.y_mm, m.z_mm)), mocap_slots);
        v
    })?;
    exported.push(ExportedStream { name: MocapFrame::STREAM.into(), samples: n, channels: 4 * mocap_slots });
    xdf.finish().with_context(out_err)?;
    Ok(Exported { out: spec.out.clone(), streams: exported })
}

/// `ns` since the Unix epoch as an ISO 8601 UTC time (seconds precision).
fn wall_iso8601(ns: i64) -> String {
    chrono::DateTime::from_timestamp_nanos(ns).to_rfc3339_opts(chrono::SecondsFormat::Secs, true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wall_times_are_civil_dates() {
        assert_eq!(wall_iso8601(0), "1970-01-01T00:00:00Z");
        assert_eq!(wall_iso8601(1_765_929_600_000_000_000), "2025-12-17T00:00:00Z");
        assert_eq!(wall_iso8601(951_782_400_000_000_000 + 3_723_000_000_000), "2000-02-29T01:02:03Z");
    }

    #[test]
    fn marker_slots_are_padded_with_nan() {
        let mut v = vec![1.0];
        slots(&mut v, [(7, 1.0, 2.0, 3.0)].into_iter(), 2);
        assert_eq!(&v[..5], &[1.0, 7.0, 1.0, 2.0, 3.0]);
        assert!(v[5..].iter().all(|x| x.is_nan()) && v.len() == 9);
    }
}
