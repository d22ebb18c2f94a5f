//! The output disk: free space (with the reserve the service keeps) and how much a session
//! has written.

use std::path::Path;
use std::sync::Arc;

/// Reads the free space, in bytes, of the file system holding a path. Injected so tests can
/// play a disk that fills.
pub type FreeSpace = Arc<dyn Fn(&Path) -> std::io::Result<u64> + Send + Sync>;

/// The free space an unprivileged writer may use on `path`'s file system.
pub fn available_bytes(path: &Path) -> std::io::Result<u64> {
    let s = nix::sys::statvfs::statvfs(path).map_err(std::io::Error::from)?;
    Ok(s.blocks_available() as u64 * s.fragment_size() as u64)
}

/// The real disk.
pub fn system_free_space() -> FreeSpace {
    Arc::new(available_bytes)
}

/// The bytes of every file under `dir`.
pub fn tree_bytes(dir: &Path) -> u64 {
    let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
    entries
        .flatten()
        .map(|e| match e.file_type() {
            Ok(t) if t.is_dir() => tree_bytes(&e.path()),
            Ok(_) => e.metadata().map_or(0, |m| m.len()),
            Err(_) => 0,
        })
        .sum()
}

/// What the disk watch decides on each look.
#[derive(Debug, PartialEq, Eq)]
pub enum DiskVerdict {
    /// Enough room.
    Fine,
    /// Below the reserve: close the open session, refuse new ones (with this reason).
    Full(String),
}

/// Decides from the free bytes and the reserve.
pub fn judge(free: u64, reserve: u64) -> DiskVerdict {
    if free < reserve {
        DiskVerdict::Full(format!(
            "the output disk has {:.0} MB free, below the reserve of {:.0} MB ([serve] disk_reserve_mb)",
            free as f64 / 1e6,
            reserve as f64 / 1e6
        ))
    } else {
        DiskVerdict::Fine
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn the_real_disk_has_some_room_and_trees_are_summed() {
        let dir = tempfile::tempdir().unwrap();
        assert!(available_bytes(dir.path()).unwrap() > 0);
        std::fs::create_dir(dir.path().join("a")).unwrap();
        std::fs::write(dir.path().join("a/x"), [0u8; 100]).unwrap();
        std::fs::write(dir.path().join("y"), [0u8; 23]).unwrap();
        assert_eq!(tree_bytes(dir.path()), 123);
        assert_eq!(judge(2_000_000, 1_000_000), DiskVerdict::Fine);
        let DiskVerdict::Full(why) = judge(400_000, 1_000_000) else { panic!() };
        assert!(why.contains("0 MB free") && why.contains("reserve of 1 MB"), "{why}");
    }
}
