//! The `sessions` table: one row per pushed session, written after all its streams.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use deltalake::arrow::array::{ArrayRef, Float64Array, Int32Array, Int64Array, RecordBatch, StringArray};
use deltalake::arrow::datatypes::{DataType, Field, Schema, SchemaRef};
use serde::Serialize;
use stretchcap_sessions::{Manifest, SessionState, SessionSummary};

use crate::error::{ArchiveError, Result};

/// One session's row.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SessionRow {
    /// The session's id (its directory name unless given).
    pub session_id: String,
    /// The rig that recorded it (`push --rig`, default the host's name).
    pub rig: String,
    /// `recording`, `simulation`, `import`, ... (the config's `kind`), if it says.
    pub kind: Option<String>,
    /// Who wore the sensor (`annotations.json`, set through `serve`).
    pub subject: Option<String>,
    /// The placement photo's path (annotations).
    pub placement_photo: Option<String>,
    /// Free notes (annotations).
    pub notes: Option<String>,
    /// The sensor layout's name, if the session holds its layout.
    pub layout_name: Option<String>,
    /// SHA-256 of the layout's specification (the hash a model card carries).
    pub layout_sha256: Option<String>,
    /// Wall-clock time (ns since the epoch) of the session's host time zero.
    pub wall_origin_ns: i64,
    /// Earliest host time of any row (ns on the session's timeline).
    pub first_ns: Option<i64>,
    /// Latest host time of any row.
    pub last_ns: Option<i64>,
    /// `last_ns - first_ns`, seconds.
    pub duration_s: Option<f64>,
    /// Rows of every stream.
    pub rows_total: i64,
    /// Rows per stream, as a JSON object (`{"raw_serial": 1200, ...}`).
    pub rows_per_stream: String,
    /// `closed`, or `recovered` (closed by a recovery after its writer died).
    pub state: String,
    /// The software version that recorded it.
    pub software_version: String,
    /// The session directory format version.
    pub format_version: i32,
    /// The stretchcap version that pushed it.
    pub pushed_by: String,
    /// The session's whole manifest (resolved config, layout, streams and their schema
    /// versions, software), as JSON: what `train --archive` rebuilds a session from.
    pub manifest_json: String,
}

impl SessionRow {
    /// The row of the session at `dir`, from its manifest, its summary and its annotations.
    pub fn of(dir: &Path, manifest: &Manifest, summary: &SessionSummary, rig: &str) -> Result<SessionRow> {
        let annotations = read_annotations(dir)?;
        let (layout_name, layout_sha256) = match manifest.config.get("layout_toml").and_then(|v| v.as_str()) {
            Some(text) => {
                let layout =
                    stretchcap_sensor::Layout::from_toml(text, &format!("{}: config.layout_toml", dir.display()))
                        .map_err(|e| ArchiveError::Session { path: dir.into(), detail: e.to_string() })?;
                (Some(layout.name.clone()), Some(layout.layout_sha256()))
            }
            None => (None, None),
        };
        let rows: BTreeMap<&str, u64> = summary.streams.iter().map(|s| (s.name.as_str(), s.rows)).collect();
        let first = summary.streams.iter().filter_map(|s| s.first_ns).min().map(to_i64);
        let last = summary.streams.iter().filter_map(|s| s.last_ns).max().map(to_i64);
        let state = match (manifest.state, summary.closed_by_recovery) {
            (SessionState::Closed, true) => "recovered",
            (SessionState::Closed, false) => "closed",
            (SessionState::Open, _) => "open",
        };
        Ok(SessionRow {
            session_id: manifest.session_id.clone(),
            rig: rig.to_string(),
            kind: manifest.config.get("kind").and_then(|v| v.as_str()).map(str::to_string),
            subject: annotations.subject,
            placement_photo: annotations.placement_photo,
            notes: annotations.notes,
            layout_name,
            layout_sha256,
            wall_origin_ns: manifest.anchors.wall_origin_ns,
            first_ns: first,
            last_ns: last,
            duration_s: first.zip(last).map(|(a, b)| (b - a) as f64 * 1e-9),
            rows_total: to_i64(rows.values().sum()),
            rows_per_stream: serde_json::to_string(&rows).unwrap_or_default(),
            state: state.into(),
            software_version: manifest.software.version.clone(),
            format_version: i32::try_from(manifest.format_version).unwrap_or(i32::MAX),
            pushed_by: env!("CARGO_PKG_VERSION").into(),
            manifest_json: serde_json::to_string(manifest).map_err(|e| ArchiveError::Session {
                path: dir.into(),
                detail: format!("writing its manifest as JSON: {e}"),
            })?,
        })
    }
}

fn to_i64(v: u64) -> i64 {
    i64::try_from(v).unwrap_or(i64::MAX)
}

fn read_annotations(dir: &Path) -> Result<stretchcap_api::Annotations> {
    let path = dir.join("annotations.json");
    match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str(&text)
            .map_err(|e| ArchiveError::Session { path: path.clone(), detail: format!("not valid annotations: {e}") }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Default::default()),
        Err(e) => Err(ArchiveError::Session { path, detail: format!("reading: {e}") }),
    }
}

/// The sessions table's schema.
pub fn sessions_schema() -> SchemaRef {
    let s = |name: &str, nullable| Field::new(name, DataType::Utf8, nullable);
    let i = |name: &str, nullable| Field::new(name, DataType::Int64, nullable);
    Arc::new(Schema::new(vec![
        s("session_id", false),
        s("rig", false),
        s("kind", true),
        s("subject", true),
        s("placement_photo", true),
        s("notes", true),
        s("layout_name", true),
        s("layout_sha256", true),
        i("wall_origin_ns", false),
        i("first_ns", true),
        i("last_ns", true),
        Field::new("duration_s", DataType::Float64, true),
        i("rows_total", false),
        s("rows_per_stream", false),
        s("state", false),
        s("software_version", false),
        Field::new("format_version", DataType::Int32, false),
        s("pushed_by", false),
        s("manifest_json", false),
    ]))
}

/// `row` as a one-row batch of [`sessions_schema`].
pub fn session_batch(row: &SessionRow) -> Result<RecordBatch> {
    let s = |v: &str| Arc::new(StringArray::from(vec![v])) as ArrayRef;
    let o = |v: &Option<String>| Arc::new(StringArray::from(vec![v.as_deref()])) as ArrayRef;
    let i = |v: Option<i64>| Arc::new(Int64Array::from(vec![v])) as ArrayRef;
    let columns = vec![
        s(&row.session_id),
        s(&row.rig),
        o(&row.kind),
        o(&row.subject),
        o(&row.placement_photo),
        o(&row.notes),
        o(&row.layout_name),
        o(&row.layout_sha256),
        i(Some(row.wall_origin_ns)),
        i(row.first_ns),
        i(row.last_ns),
        Arc::new(Float64Array::from(vec![row.duration_s])) as ArrayRef,
        i(Some(row.rows_total)),
        s(&row.rows_per_stream),
        s(&row.state),
        s(&row.software_version),
        Arc::new(Int32Array::from(vec![row.format_version])) as ArrayRef,
        s(&row.pushed_by),
        s(&row.manifest_json),
    ];
    RecordBatch::try_new(sessions_schema(), columns).map_err(|e| ArchiveError::Session {
        path: row.session_id.clone().into(),
        detail: format!("building its catalog row: {e}"),
    })
}
