//! Training and test rows from sessions: each synchronized round with a complete cell
//! vector, joined by round number with the labeler's row for it (markers in the sensor's
//! local frame). Every session must come from the same sensor.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use stretchcap_learn::{Dataset, SensorIdentity};
use stretchcap_schemas::StreamRecord;
use stretchcap_schemas::streams::{CellFrame, LabeledFrame, SyncQuality, SyncedFrame};
use stretchcap_sensor::Layout;
use stretchcap_sessions::{Manifest, SessionError, StreamReader, stream_names};

/// Why sessions could not be turned into rows.
#[derive(Debug, thiserror::Error)]
pub enum TrainingDataError {
    /// The session store failed.
    #[error("{path}: {source}")]
    Session {
        /// The session.
        path: String,
        /// The failure.
        source: SessionError,
    },
    /// A session is not usable as it is.
    #[error("{path}: {message}")]
    Unusable {
        /// The session.
        path: String,
        /// Why.
        message: String,
    },
    /// Rows could not be assembled.
    #[error("{0}")]
    Learn(#[from] stretchcap_learn::LearnError),
}

/// Rows from one or more sessions and the sensor they belong to.
#[derive(Debug)]
pub struct TrainingSet {
    /// The rows, in time order per session.
    pub rows: Dataset,
    /// The sensor.
    pub sensor: SensorIdentity,
    /// Its layout.
    pub layout: Layout,
    /// Each session's id (the manifest's `session_id`), in the order given.
    pub sessions: Vec<String>,
    /// Rounds considered in each session and rounds kept (good cells and a labeled frame).
    pub counts: Vec<(usize, usize)>,
    /// Each row's host time (the round's), ns.
    pub host_time_ns: Vec<u64>,
}

/// The layout a session was recorded or simulated with.
pub fn session_layout(dir: &Path, manifest: &Manifest) -> Result<Layout, TrainingDataError> {
    let path = dir.display().to_string();
    let text = manifest.config.get("layout_toml").and_then(|v| v.as_str()).ok_or_else(|| {
        TrainingDataError::Unusable { path: path.clone(), message: "its config has no layout (layout_toml)".into() }
    })?;
    Layout::from_toml(text, &format!("{path}: config.layout_toml"))
        .map_err(|e| TrainingDataError::Unusable { path, message: e.to_string() })
}

/// The identity a model trained on `layout` carries.
pub fn sensor_identity(layout: &Layout) -> SensorIdentity {
    SensorIdentity {
        layout_name: layout.name.clone(),
        layout_sha256: layout.layout_sha256(),
        markers_sha256: layout.markers_sha256(),
        cells: layout.cells.len(),
        markers: layout.markers.len(),
    }
}

/// Loads every session's rows. Sessions must have been labeled (`stretchcap label`).
pub fn load_training_set(dirs: &[PathBuf]) -> Result<TrainingSet, TrainingDataError> {
    let mut set: Option<TrainingSet> = None;
    for (index, dir) in dirs.iter().enumerate() {
        let path = dir.display().to_string();
        let session_err = |source| TrainingDataError::Session { path: path.clone(), source };
        let unusable = |message: String| TrainingDataError::Unusable { path: path.clone(), message };
        let manifest = Manifest::read(dir).map_err(session_err)?;
        let layout = session_layout(dir, &manifest)?;
        let sensor = sensor_identity(&layout);
        let streams = stream_names(dir).map_err(session_err)?;
        for needed in [SyncedFrame::STREAM, LabeledFrame::STREAM] {
            if !streams.contains(needed) {
                let hint = if needed == LabeledFrame::STREAM { " (run `stretchcap label` on it first)" } else { "" };
                return Err(unusable(format!("no {needed} stream{hint}")));
            }
        }
        let synced = StreamReader::<SyncedFrame>::open(dir).map_err(session_err)?.read_all().map_err(session_err)?;
        let labeled = StreamReader::<LabeledFrame>::open(dir).map_err(session_err)?.read_all().map_err(session_err)?;
        let set = match &mut set {
            Some(s) => {
                if s.sensor != sensor {
                    return Err(unusable(format!(
                        "recorded with layout {:?}, the first session with {:?}: one model is for one sensor",
                        sensor.layout_name, s.sensor.layout_name
                    )));
                }
                s
            }
            None => set.insert(TrainingSet {
                rows: Dataset::new(sensor.cells, sensor.markers),
                sensor: sensor.clone(),
                layout,
                sessions: Vec::new(),
                counts: Vec::new(),
                host_time_ns: Vec::new(),
            }),
        };
        let frame = set.layout.frame_marker_indices();
        let by_round: HashMap<u64, &LabeledFrame> = labeled.iter().filter(|l| l.kept).map(|l| (l.frame.0, l)).collect();
        let mut kept = 0;
        for s in &synced {
            if !matches!(s.quality, SyncQuality::Good | SyncQuality::Partial) || s.cells_pf.len() != sensor.cells {
                continue;
            }
            let Some(l) = by_round.get(&s.round_seq) else { continue };
            if l.local_mm.len() != sensor.markers || l.filled.len() != sensor.markers {
                return Err(unusable(format!(
                    "labeled round {} has {} markers, the layout {}",
                    s.round_seq,
                    l.local_mm.len(),
                    sensor.markers
                )));
            }
            let cells: Vec<f32> = s.cells_pf.iter().map(|&c| c as f32).collect();
            // A marker's local position is measured only if the three markers that define
            // the local frame are too.
            let frame_measured = frame.iter().all(|&k| l.filled.get(k).is_some_and(|f| !f));
            let observed: Vec<bool> = l.filled.iter().map(|f| !f && frame_measured).collect();
            set.rows.push(index as u32, s.round_seq, &cells, &l.local_mm, &observed)?;
            set.host_time_ns.push(s.host_time_ns.0);
            kept += 1;
        }
        set.sessions.push(manifest.session_id.clone());
        set.counts.push((synced.len(), kept));
    }
    let set =
        set.ok_or_else(|| TrainingDataError::Unusable { path: "(none)".into(), message: "no sessions given".into() })?;
    if set.rows.is_empty() {
        return Err(TrainingDataError::Unusable {
            path: dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", "),
            message: "no round has both complete cells and a labeled frame".into(),
        });
    }
    Ok(set)
}

/// A take of the rest pose (no mocap needed): each cell's median reading over its first
/// seconds.
#[derive(Clone, Debug, PartialEq)]
pub struct RestTake {
    /// The take's session id.
    pub session_id: String,
    /// The sensor it was recorded with.
    pub sensor: SensorIdentity,
    /// Each cell's median capacitance over the rounds used, pF.
    pub cells_pf: Vec<f64>,
    /// Complete rounds used.
    pub rounds: usize,
    /// Their span from the take's first complete round, s.
    pub seconds: f64,
}

/// The rest readings of `dir` over its first `seconds` of complete rounds
/// (`cell_frames`); refused with fewer than `min_rounds` such rounds.
pub fn load_rest_take(dir: &Path, seconds: f64, min_rounds: usize) -> Result<RestTake, TrainingDataError> {
    let path = dir.display().to_string();
    let session_err = |source| TrainingDataError::Session { path: path.clone(), source };
    let unusable = |message: String| TrainingDataError::Unusable { path: path.clone(), message };
    let manifest = Manifest::read(dir).map_err(session_err)?;
    let sensor = sensor_identity(&session_layout(dir, &manifest)?);
    if !stream_names(dir).map_err(session_err)?.contains(CellFrame::STREAM) {
        return Err(unusable(format!("no {} stream: the take has no board readings", CellFrame::STREAM)));
    }
    let frames = StreamReader::<CellFrame>::open(dir).map_err(session_err)?.read_all().map_err(session_err)?;
    let complete: Vec<&CellFrame> = frames.iter().filter(|f| f.complete && f.cells_pf.len() == sensor.cells).collect();
    let Some(first) = complete.first().map(|f| f.host_time_ns.0) else {
        return Err(unusable("no complete round".into()));
    };
    let limit = first.saturating_add((seconds.max(0.0) * 1e9) as u64);
    let used: Vec<&&CellFrame> = complete.iter().take_while(|f| f.host_time_ns.0 <= limit).collect();
    if used.len() < min_rounds {
        return Err(unusable(format!(
            "{} complete rounds in its first {seconds} s; a rest calibration needs at least {min_rounds}",
            used.len()
        )));
    }
    let span = used.last().map_or(0, |f| f.host_time_ns.0 - first) as f64 * 1e-9;
    let cells_pf = (0..sensor.cells)
        .map(|j| {
            let mut v: Vec<f64> = used.iter().map(|f| f.cells_pf[j]).collect();
            stretchcap_learn::calibrate::median(&mut v)
        })
        .collect();
    Ok(RestTake { session_id: manifest.session_id, sensor, cells_pf, rounds: used.len(), seconds: span })
}
