//! Room kept on the output disk for closing a session after the disk fills: a file of
//! zeros written when a session starts and deleted when a write fails, so that the last
//! flush, the compaction into segments and the manifest can still be written.

use std::io::Write;
use std::path::Path;

use crate::error::SessionError;

/// The ballast's file name in the session directory.
pub const BALLAST_FILE: &str = "ballast";

/// Writes `bytes` of zeros to the session's ballast (real blocks, not a sparse file) and
/// fsyncs them. A disk that cannot hold it is an error, and no ballast is left behind.
pub fn reserve(dir: &Path, bytes: u64) -> Result<(), SessionError> {
    let path = dir.join(BALLAST_FILE);
    let result = (|| {
        let mut file = std::fs::File::create(&path)?;
        let chunk = vec![0u8; 1 << 20];
        let mut left = bytes;
        while left > 0 {
            let n = left.min(chunk.len() as u64) as usize;
            file.write_all(&chunk[..n])?;
            left -= n as u64;
        }
        file.sync_all()
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&path);
        return Err(SessionError::Io { path, op: "writing the disk ballast", source: e });
    }
    Ok(())
}

/// Deletes the ballast, giving its room back; false if there was none.
pub fn release(dir: &Path) -> Result<bool, SessionError> {
    let path = dir.join(BALLAST_FILE);
    match std::fs::remove_file(&path) {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(SessionError::Io { path, op: "removing the disk ballast", source: e }),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_ballast_holds_its_bytes_until_released() {
        let dir = tempfile::tempdir().unwrap();
        reserve(dir.path(), 3 << 20).unwrap();
        assert_eq!(std::fs::metadata(dir.path().join(BALLAST_FILE)).unwrap().len(), 3 << 20);
        assert!(release(dir.path()).unwrap());
        assert!(!release(dir.path()).unwrap());
        assert!(!dir.path().join(BALLAST_FILE).exists());
    }
}
