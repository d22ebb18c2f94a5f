//! Writes a mocap take as a C3D file, the format labs exchange mocap data in.
//!
//! Columns are track slots: a column holds one track while it is visible and is reused for a
//! later track only after at least one frame of gap, so each run of visible frames in a
//! column is exactly one track, as the mocap system reported it. Points are in mm.
//!
//! c3dio writes the file. Its writer packs the fourth word of a float point as
//! `[cameras, residual]` with at most 7 camera bits, so it cannot write the C3D mark for an
//! invalid point (the word as a negative number); [`write_c3d`] patches that word to −1 for
//! every point not seen, as the C3D specification asks and other readers expect.

use std::collections::HashMap;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;

use c3dio::{C3d, DataFormat, MarkerPoint};

/// A take being collected for C3D export.
#[derive(Clone, Debug, Default)]
pub struct C3dTake {
    rate_hz: f32,
    frames: Vec<Vec<Option<[f32; 3]>>>,
    slot_of: HashMap<i32, usize>,
    last_seen: Vec<Option<usize>>,
}

/// Why a C3D file could not be written.
#[derive(Debug, thiserror::Error)]
pub enum C3dExportError {
    /// C3D headers count frames in 16 bits.
    #[error("a C3D file holds at most 65535 frames; this take has {0}")]
    TooLong(usize),
    /// c3dio refused.
    #[error("{file}: writing C3D: {message}")]
    Write {
        /// The file.
        file: String,
        /// Why.
        message: String,
    },
    /// Patching the invalid-point marks failed.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
}

impl C3dTake {
    /// An empty take at `rate_hz`.
    pub fn new(rate_hz: f64) -> C3dTake {
        C3dTake { rate_hz: rate_hz as f32, ..C3dTake::default() }
    }

    /// Frames collected.
    pub fn frames(&self) -> usize {
        self.frames.len()
    }

    /// Columns (track slots) used.
    pub fn slots(&self) -> usize {
        self.last_seen.len()
    }

    /// Adds the next frame: `(track id, position in mm)` of every marker seen.
    pub fn push(&mut self, markers: &[(i32, [f64; 3])]) {
        let f = self.frames.len();
        // Free the slots of tracks not seen in this frame.
        let present: std::collections::HashSet<i32> = markers.iter().map(|m| m.0).collect();
        self.slot_of.retain(|id, _| present.contains(id));
        let mut row: Vec<Option<[f32; 3]>> = vec![None; self.last_seen.len()];
        for &(id, p) in markers {
            let slot = match self.slot_of.get(&id) {
                Some(&s) => s,
                None => {
                    let taken: std::collections::HashSet<usize> = self.slot_of.values().copied().collect();
                    let free = (0..self.last_seen.len())
                        .find(|&s| !taken.contains(&s) && self.last_seen[s].is_none_or(|l| l + 2 <= f));
                    let s = free.unwrap_or_else(|| {
                        self.last_seen.push(None);
                        row.push(None);
                        self.last_seen.len() - 1
                    });
                    self.slot_of.insert(id, s);
                    s
                }
            };
            row[slot] = Some(p.map(|v| v as f32));
            self.last_seen[slot] = Some(f);
        }
        self.frames.push(row);
    }

    /// Writes the take to `path` (which must end in `.c3d`).
    pub fn write(&self, path: &Path) -> Result<(), C3dExportError> {
        let file = path.display().to_string();
        let n = self.frames.len();
        if n > u16::MAX as usize {
            return Err(C3dExportError::TooLong(n));
        }
        let cols = self.last_seen.len();
        let mut c3d = C3d::new();
        // c3dio's writer looks these groups up and needs each to exist.
        for group in ["POINT", "ANALOG", "FORCE_PLATFORM", "EVENT", "EVENT_CONTEXT", "MANUFACTURER", "SEG"] {
            c3d.parameters.insert_group(group, String::new());
        }
        let mut grid = grid::Grid::new(n, cols);
        for (f, row) in self.frames.iter().enumerate() {
            for s in 0..cols {
                let point = match row.get(s).copied().flatten() {
                    Some(p) => MarkerPoint {
                        point: p,
                        residual: 0.2,
                        cameras: [true, true, false, false, false, false, false],
                    },
                    None => MarkerPoint { point: [0.0; 3], residual: -1.0, cameras: [false; 7] },
                };
                grid[(f, s)] = point;
            }
        }
        c3d.points.points = grid;
        c3d.points.labels = (0..cols).map(|s| format!("T{s:03}")).collect();
        c3d.points.descriptions = (0..cols).map(|_| "track slot".to_string()).collect();
        c3d.points.units = ['m', 'm', ' ', ' '];
        c3d.points.frame_rate = self.rate_hz;
        c3d.points.scale_factor = 0.1;
        c3d.points.first_frame = 1;
        c3d.points.last_frame = n.max(1) as u16;
        c3d.points.format = DataFormat::Float;
        c3d.write_path(path.to_path_buf())
            .map_err(|e| C3dExportError::Write { file: file.clone(), message: format!("{e:?}") })?;
        self.mark_invalid(path).map_err(|source| C3dExportError::Io { file, source })
    }

    fn mark_invalid(&self, path: &Path) -> std::io::Result<()> {
        let mut f = std::fs::OpenOptions::new().read(true).write(true).open(path)?;
        let mut header = [0u8; 512];
        f.read_exact(&mut header)?;
        let data_start = u16::from_le_bytes([header[16], header[17]]) as u64;
        let base = (data_start.max(1) - 1) * 512;
        let cols = self.last_seen.len() as u64;
        for (frame, row) in self.frames.iter().enumerate() {
            for s in 0..cols {
                if row.get(s as usize).copied().flatten().is_none() {
                    f.seek(SeekFrom::Start(base + (frame as u64 * cols + s) * 16 + 12))?;
                    f.write_all(&(-1.0f32).to_le_bytes())?;
                }
            }
        }
        f.sync_all()
    }
}
