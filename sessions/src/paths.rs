//! File names inside a session directory.

use std::path::{Path, PathBuf};

/// The folder holding all streams.
pub const STREAMS_DIR: &str = "streams";
/// The folder (inside a stream's) for files recovery could not fully read.
pub const QUARANTINE_DIR: &str = "quarantine";
/// The session's lock file.
pub const LOCK_FILE: &str = ".lock";

/// The folder of stream `name`.
pub fn stream_dir(session: &Path, name: &str) -> PathBuf {
    session.join(STREAMS_DIR).join(name)
}

/// The WAL file with sequence number `seq`.
pub fn wal_path(stream_dir: &Path, seq: u64) -> PathBuf {
    stream_dir.join(format!("wal-{seq:06}.arrows"))
}

/// The segment file with sequence number `seq`.
pub fn segment_path(stream_dir: &Path, seq: u64) -> PathBuf {
    stream_dir.join(format!("seg-{seq:06}.parquet"))
}

/// What kind of session file a name is, with its sequence number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    /// `wal-NNNNNN.arrows`
    Wal(u64),
    /// `seg-NNNNNN.parquet`
    Segment(u64),
    /// `seg-NNNNNN.parquet.tmp`, an unfinished compaction
    PartialSegment(u64),
}

/// Classifies a file name in a stream directory.
pub fn classify(name: &str) -> Option<FileKind> {
    let seq = |s: &str| s.parse::<u64>().ok();
    if let Some(rest) = name.strip_prefix("wal-").and_then(|r| r.strip_suffix(".arrows")) {
        return seq(rest).map(FileKind::Wal);
    }
    if let Some(rest) = name.strip_prefix("seg-").and_then(|r| r.strip_suffix(".parquet.tmp")) {
        return seq(rest).map(FileKind::PartialSegment);
    }
    if let Some(rest) = name.strip_prefix("seg-").and_then(|r| r.strip_suffix(".parquet")) {
        return seq(rest).map(FileKind::Segment);
    }
    None
}

/// The files of a stream directory, classified, sorted by sequence number.
pub fn list_stream_files(dir: &Path) -> std::io::Result<Vec<(FileKind, PathBuf)>> {
    let mut out = Vec::new();
    if !dir.exists() {
        return Ok(out);
    }
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let name = entry.file_name();
        if let Some(kind) = name.to_str().and_then(classify) {
            out.push((kind, entry.path()));
        }
    }
    out.sort_by_key(|(kind, _)| match kind {
        FileKind::Wal(s) | FileKind::Segment(s) | FileKind::PartialSegment(s) => *s,
    });
    Ok(out)
}

/// fsync a directory so that renames and creations in it are durable.
pub fn sync_dir(dir: &Path) -> std::io::Result<()> {
    std::fs::File::open(dir)?.sync_all()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classifies_names() {
        assert_eq!(classify("wal-000012.arrows"), Some(FileKind::Wal(12)));
        assert_eq!(classify("seg-000003.parquet"), Some(FileKind::Segment(3)));
        assert_eq!(classify("seg-000003.parquet.tmp"), Some(FileKind::PartialSegment(3)));
        assert_eq!(classify("notes.txt"), None);
        assert_eq!(classify("wal-x.arrows"), None);
    }
}
