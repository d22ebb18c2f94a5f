//! Creating, opening (with recovery) and closing a session directory.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};

use stretchcap_schemas::StreamRecord;

use crate::error::SessionError;
use crate::flush::FlushPolicy;
use crate::lease::ActiveStreams;
use crate::lock::SessionLock;
use crate::manifest::{Anchors, FORMAT_VERSION, Manifest, SessionState, SoftwareInfo, StreamInfo};
use crate::paths::{STREAMS_DIR, stream_dir};
use crate::recovery::{RecoveryReport, recover_stream};
use crate::writer::StreamWriter;

/// A session open for writing by this process (it holds the session's lock).
#[derive(Debug)]
pub struct Session {
    dir: PathBuf,
    policy: FlushPolicy,
    manifest: Mutex<Manifest>,
    active: ActiveStreams,
    lock: Arc<SessionLock>,
}

/// Where [`Session::set_aside_stream`] keeps a stream being replaced.
pub const REPLACED_DIR: &str = "replaced";

/// A stream moved aside by [`Session::set_aside_stream`]; give it to
/// [`Session::restore_stream`] or [`Session::discard_set_aside`].
#[derive(Debug)]
#[must_use = "a set-aside stream is restored or discarded"]
pub struct SetAside {
    name: String,
    info: Option<StreamInfo>,
    path: PathBuf,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl Session {
    /// Creates a new session at `dir`, which must not exist or be empty.
    pub fn create(
        dir: &Path,
        config: serde_json::Value,
        anchors: Anchors,
        policy: FlushPolicy,
    ) -> Result<Arc<Session>, SessionError> {
        if dir.join(crate::manifest::MANIFEST_FILE).exists() {
            return Err(SessionError::Busy {
                path: dir.to_path_buf(),
                detail: "a session already exists here; open it instead".into(),
            });
        }
        std::fs::create_dir_all(dir.join(STREAMS_DIR)).map_err(SessionError::io(dir, "creating the session"))?;
        let lock = SessionLock::acquire(dir)?;
        let session_id = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let manifest = Manifest {
            format_version: FORMAT_VERSION,
            session_id,
            software: SoftwareInfo::default(),
            anchors,
            config,
            streams: Default::default(),
            state: SessionState::Open,
            final_status: None,
            recoveries: Vec::new(),
            derived: Default::default(),
        };
        manifest.write(dir)?;
        Ok(Arc::new(Session {
            dir: dir.to_path_buf(),
            policy,
            manifest: Mutex::new(manifest),
            active: ActiveStreams::default(),
            lock: Arc::new(lock),
        }))
    }

    /// Opens an existing session for writing, recovering every stream's leftover WALs.
    ///
    /// The report says what was recovered; it is also appended to the manifest.
    pub fn open(dir: &Path, policy: FlushPolicy) -> Result<(Arc<Session>, RecoveryReport), SessionError> {
        let lock = SessionLock::acquire(dir)?;
        let mut manifest = Manifest::read(dir)?;
        // A writer that died left its ballast: the room is the disk's again.
        crate::ballast::release(dir)?;
        let mut report = RecoveryReport::default();
        for name in stream_names(dir)? {
            report.merge(recover_stream(&name, &stream_dir(dir, &name))?);
        }
        if !report.is_empty() {
            manifest.recoveries.push(report.clone());
            manifest.write(dir)?;
        }
        let session = Session {
            dir: dir.to_path_buf(),
            policy,
            manifest: Mutex::new(manifest),
            active: ActiveStreams::default(),
            lock: Arc::new(lock),
        };
        Ok((Arc::new(session), report))
    }

    /// Keeps `bytes` of the output disk for closing this session if the disk fills (see
    /// [`Session::release_ballast`]).
    pub fn reserve_ballast(&self, bytes: u64) -> Result<(), SessionError> {
        crate::ballast::reserve(&self.dir, bytes)
    }

    /// Gives the ballast's room back (a write failed: the close needs it); false if there
    /// was none.
    pub fn release_ballast(&self) -> Result<bool, SessionError> {
        crate::ballast::release(&self.dir)
    }

    /// The session directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The flush policy new writers get.
    pub fn policy(&self) -> FlushPolicy {
        self.policy
    }

    /// A copy of the current manifest.
    pub fn manifest(&self) -> Manifest {
        lock(&self.manifest).clone()
    }

    /// Opens the single writer of stream `R` (recovering what a previous writer left).
    pub fn writer<R: StreamRecord>(self: &Arc<Self>) -> Result<StreamWriter<R>, SessionError> {
        self.writer_with_policy(self.policy)
    }

    /// Like [`Session::writer`], with a stream-specific flush policy.
    pub fn writer_with_policy<R: StreamRecord>(
        self: &Arc<Self>,
        policy: FlushPolicy,
    ) -> Result<StreamWriter<R>, SessionError> {
        self.named_writer_with_policy(R::STREAM, policy)
    }

    /// Opens the single writer of the stream `name` of kind `R`: `R`'s own name, or another
    /// stream of its kind (`KIND.SUFFIX`, e.g. a further board's, see
    /// [`stretchcap_schemas::board_stream`]).
    pub fn named_writer<R: StreamRecord>(self: &Arc<Self>, name: &str) -> Result<StreamWriter<R>, SessionError> {
        self.named_writer_with_policy(name, self.policy)
    }

    /// Like [`Session::named_writer`], with a stream-specific flush policy.
    pub fn named_writer_with_policy<R: StreamRecord>(
        self: &Arc<Self>,
        name: &str,
        policy: FlushPolicy,
    ) -> Result<StreamWriter<R>, SessionError> {
        let dir = stream_dir(&self.dir, name);
        check_stream_name::<R>(name, &dir)?;
        let Some(lease) = self.active.lease(name, &self.lock) else {
            return Err(SessionError::Busy { path: dir, detail: format!("stream `{name}` already has a writer") });
        };
        self.prepare_stream::<R>(name, &dir)?;
        StreamWriter::new(lease, dir, policy, name)
    }

    fn prepare_stream<R: StreamRecord>(&self, name: &str, dir: &Path) -> Result<(), SessionError> {
        std::fs::create_dir_all(dir).map_err(SessionError::io(dir, "creating the stream folder"))?;
        let report = recover_stream(name, dir)?;
        let mut manifest = lock(&self.manifest);
        let known = manifest.streams.get(name).map(|s| s.schema_version);
        if known != Some(R::VERSION) || !report.is_empty() {
            manifest.streams.insert(name.to_string(), StreamInfo { schema_version: R::VERSION });
            if !report.is_empty() {
                manifest.recoveries.push(report);
            }
            manifest.write(&self.dir)?;
        }
        Ok(())
    }

    /// Notes in the manifest how the streams of step `step` (e.g. `label`) were derived,
    /// replacing an earlier note of the same step.
    pub fn note_derived(&self, step: &str, note: serde_json::Value) -> Result<(), SessionError> {
        let mut manifest = lock(&self.manifest);
        manifest.derived.insert(step.to_string(), note);
        manifest.write(&self.dir)
    }

    /// Moves stream `name` out of the way (to `SESSION/replaced/NAME`, where neither readers
    /// nor recovery look) so that a derived stream can be made again without losing the old
    /// one if making it fails: [`Session::restore_stream`] puts it back,
    /// [`Session::discard_set_aside`] deletes it. A crash in between leaves the old stream
    /// in `replaced/`. `None` if there was no such stream. Refused while it has a writer.
    pub fn set_aside_stream(&self, name: &str) -> Result<Option<SetAside>, SessionError> {
        let dir = stream_dir(&self.dir, name);
        if self.active.contains(name) {
            return Err(SessionError::Busy { path: dir, detail: format!("stream `{name}` has a writer") });
        }
        let mut manifest = lock(&self.manifest);
        if !dir.exists() && !manifest.streams.contains_key(name) {
            return Ok(None);
        }
        let parent = self.dir.join(REPLACED_DIR);
        let path = parent.join(name);
        std::fs::create_dir_all(&parent)
            .map_err(SessionError::io(&parent, "creating the folder for replaced streams"))?;
        if path.exists() {
            // Left by a run that crashed after setting it aside: the stream in `streams/`
            // (set aside again now) is the newer one.
            std::fs::remove_dir_all(&path).map_err(SessionError::io(&path, "removing an old replaced stream"))?;
        }
        if dir.exists() {
            std::fs::rename(&dir, &path).map_err(SessionError::io(&dir, "setting the stream aside"))?;
        }
        let info = manifest.streams.remove(name);
        manifest.write(&self.dir)?;
        Ok(Some(SetAside { name: name.to_string(), info, path }))
    }

    /// Puts a set-aside stream back, replacing whatever was made in its place.
    pub fn restore_stream(&self, aside: SetAside) -> Result<(), SessionError> {
        self.remove_stream(&aside.name)?;
        let dir = stream_dir(&self.dir, &aside.name);
        if aside.path.exists() {
            std::fs::rename(&aside.path, &dir).map_err(SessionError::io(&aside.path, "restoring the stream"))?;
        }
        // The folder goes when the last set-aside stream has (it is refused while not empty).
        let _ = std::fs::remove_dir(self.dir.join(REPLACED_DIR));
        let mut manifest = lock(&self.manifest);
        if let Some(info) = aside.info {
            manifest.streams.insert(aside.name, info);
        }
        manifest.write(&self.dir)
    }

    /// Deletes a set-aside stream for good (its replacement was made).
    pub fn discard_set_aside(&self, aside: SetAside) -> Result<(), SessionError> {
        if aside.path.exists() {
            std::fs::remove_dir_all(&aside.path)
                .map_err(SessionError::io(&aside.path, "removing the replaced stream"))?;
        }
        let _ = std::fs::remove_dir(self.dir.join(REPLACED_DIR));
        Ok(())
    }

    /// Removes stream `name` (its folder and manifest entry) so that a derived stream (e.g.
    /// labels after a corrected re-run) can be made again; refused while it has a writer.
    /// Returns whether there was such a stream.
    pub fn remove_stream(&self, name: &str) -> Result<bool, SessionError> {
        let dir = stream_dir(&self.dir, name);
        if self.active.contains(name) {
            return Err(SessionError::Busy { path: dir, detail: format!("stream `{name}` has a writer") });
        }
        let existed = dir.exists();
        if existed {
            std::fs::remove_dir_all(&dir).map_err(SessionError::io(&dir, "removing the stream"))?;
        }
        let mut manifest = lock(&self.manifest);
        if manifest.streams.remove(name).is_some() || existed {
            manifest.write(&self.dir)?;
        }
        Ok(existed)
    }

    /// Marks the session closed with the writer's final status. Writers should be closed first.
    pub fn close(&self, final_status: serde_json::Value) -> Result<(), SessionError> {
        crate::ballast::release(&self.dir)?;
        let mut manifest = lock(&self.manifest);
        manifest.state = SessionState::Closed;
        manifest.final_status = Some(final_status);
        manifest.write(&self.dir)
    }
}

/// The names of the streams with a folder in the session at `dir`.
pub fn stream_names(dir: &Path) -> Result<BTreeSet<String>, SessionError> {
    let streams = dir.join(STREAMS_DIR);
    let mut names = BTreeSet::new();
    if !streams.exists() {
        return Ok(names);
    }
    for entry in std::fs::read_dir(&streams).map_err(SessionError::io(&streams, "listing streams"))? {
        let entry = entry.map_err(SessionError::io(&streams, "listing streams"))?;
        if entry.path().is_dir() {
            names.insert(entry.file_name().to_string_lossy().into_owned());
        }
    }
    Ok(names)
}

/// Refuses a stream name that is not of kind `R` ([`stretchcap_schemas::is_stream_of`]).
pub(crate) fn check_stream_name<R: StreamRecord>(name: &str, dir: &Path) -> Result<(), SessionError> {
    if stretchcap_schemas::is_stream_of(name, R::STREAM) {
        return Ok(());
    }
    Err(SessionError::StreamName {
        path: dir.to_path_buf(),
        detail: format!(
            "`{name}` is not a stream of kind `{kind}`: expected `{kind}` or `{kind}.SUFFIX` (lowercase letters, digits, `_`)",
            kind = R::STREAM
        ),
    })
}
