//! The session manifest: what a recording is, written atomically as JSON.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::SessionError;
use crate::paths::sync_dir;
use crate::recovery::RecoveryReport;

/// The manifest's file name.
pub const MANIFEST_FILE: &str = "manifest.json";
/// The session directory format this build writes and the newest it reads.
pub const FORMAT_VERSION: u32 = 1;

/// Which software wrote the session.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SoftwareInfo {
    /// The program's name.
    pub name: String,
    /// Its version.
    pub version: String,
}

impl Default for SoftwareInfo {
    fn default() -> Self {
        Self { name: "stretchcap".into(), version: env!("CARGO_PKG_VERSION").into() }
    }
}

/// Where the session's host timeline sits: its origin on the wall clock, and the monotonic
/// reading when the session was created.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Anchors {
    /// Wall-clock time (ns since the Unix epoch) at which the monotonic host timeline is zero.
    pub wall_origin_ns: i64,
    /// The monotonic host time (ns) when the session was created.
    pub monotonic_start_ns: u64,
}

/// A stream's entry in the manifest.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct StreamInfo {
    /// The schema version it is written with.
    pub schema_version: u32,
}

/// Whether the session was closed cleanly.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SessionState {
    /// Being written, or the writer died before closing it.
    Open,
    /// Closed by its writer; every WAL was compacted.
    Closed,
}

/// The manifest of a session.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The session directory format version.
    pub format_version: u32,
    /// The session's id (its directory name unless given).
    pub session_id: String,
    /// Which software wrote it.
    pub software: SoftwareInfo,
    /// The host timeline's anchors.
    pub anchors: Anchors,
    /// The resolved session configuration, as JSON.
    pub config: serde_json::Value,
    /// The streams and their schema versions.
    pub streams: BTreeMap<String, StreamInfo>,
    /// Open or closed.
    pub state: SessionState,
    /// What the writer reported when it closed the session (per-stage final states).
    #[serde(default)]
    pub final_status: Option<serde_json::Value>,
    /// Every recovery that was run on the session, oldest first.
    #[serde(default)]
    pub recoveries: Vec<RecoveryReport>,
    /// Streams derived after recording (e.g. labels), by the step that made them: its
    /// settings, inputs and summary, so the session still describes itself.
    #[serde(default)]
    pub derived: BTreeMap<String, serde_json::Value>,
}

impl Manifest {
    /// Reads the manifest of the session at `dir`.
    pub fn read(dir: &Path) -> Result<Manifest, SessionError> {
        let path = dir.join(MANIFEST_FILE);
        let text = std::fs::read_to_string(&path).map_err(SessionError::io(&path, "reading the manifest"))?;
        let value: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| SessionError::Manifest { path: path.clone(), detail: e.to_string() })?;
        let version = value
            .get("format_version")
            .and_then(|v| v.as_u64())
            .ok_or_else(|| SessionError::Manifest { path: path.clone(), detail: "no `format_version`".into() })?;
        if version > u64::from(FORMAT_VERSION) {
            return Err(SessionError::Manifest {
                path,
                detail: format!(
                    "session format version {version} is newer than this build reads (up to {FORMAT_VERSION})"
                ),
            });
        }
        serde_json::from_value(value).map_err(|e| SessionError::Manifest { path, detail: e.to_string() })
    }

    /// Writes the manifest atomically: a temporary file, fsync, rename, directory fsync.
    pub fn write(&self, dir: &Path) -> Result<(), SessionError> {
        let path = dir.join(MANIFEST_FILE);
        let tmp = dir.join(format!("{MANIFEST_FILE}.tmp"));
        let text = serde_json::to_vec_pretty(self)
            .map_err(|e| SessionError::Manifest { path: path.clone(), detail: e.to_string() })?;
        {
            use std::io::Write;
            let mut f = std::fs::File::create(&tmp).map_err(SessionError::io(&tmp, "creating"))?;
            f.write_all(&text).map_err(SessionError::io(&tmp, "writing"))?;
            f.sync_all().map_err(SessionError::io(&tmp, "fsync"))?;
        }
        std::fs::rename(&tmp, &path).map_err(SessionError::io(&path, "renaming into place"))?;
        sync_dir(dir).map_err(SessionError::io(dir, "fsync of the session directory"))
    }
}
