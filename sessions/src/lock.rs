//! The session's writer lock: one writing process at a time.

use std::fs::{File, TryLockError};
use std::path::Path;

use crate::error::SessionError;
use crate::paths::LOCK_FILE;

/// An exclusive advisory lock on a session directory, released on drop.
#[derive(Debug)]
pub struct SessionLock {
    _file: File,
}

impl SessionLock {
    /// Takes the lock, or says that another process holds it.
    pub fn acquire(dir: &Path) -> Result<SessionLock, SessionError> {
        let path = dir.join(LOCK_FILE);
        let file = File::options()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(SessionError::io(&path, "opening the lock file"))?;
        match file.try_lock() {
            Ok(()) => Ok(SessionLock { _file: file }),
            Err(TryLockError::WouldBlock) => Err(SessionError::Busy {
                path: dir.to_path_buf(),
                detail: "another process is writing this session".into(),
            }),
            Err(TryLockError::Error(e)) => Err(SessionError::Io { path, op: "locking", source: e }),
        }
    }
}
