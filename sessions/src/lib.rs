//! The session store: a session is a directory with a manifest and one folder per stream.
//!
//! ```text
//! SESSION/
//!   manifest.json            format version, software version, resolved config, anchors,
//!                            stream schema versions, recoveries, final status
//!   .lock                    held by the process writing the session
//!   ballast                  zeros that make room to close the session if the disk fills
//!   streams/NAME/
//!     wal-000003.arrows      the open write-ahead log: an Arrow IPC stream, fsynced per flush
//!     seg-000001.parquet     compacted, immutable segments (zstd)
//!     seg-000002.parquet
//!     quarantine/            files recovery could not fully read, kept for inspection
//! ```
//!
//! Rows are buffered in memory and written to the WAL as one IPC batch per flush (every
//! N rows or T ms, see [`FlushPolicy`]), followed by an fsync; a crash loses at most what
//! arrived since the last flush. Full WALs are compacted into Parquet segments by writing a
//! temporary file, fsyncing and renaming it, and only then deleting the WAL. Opening a
//! session ([`Session::open`]) recovers any WAL left behind into a segment and says what
//! it recovered.

mod ballast;
mod error;
mod flush;
mod inspect;
mod lease;
mod lock;
mod manifest;
mod paths;
mod reader;
mod recovery;
mod segment;
mod session;
mod wal;
mod writer;

pub use ballast::BALLAST_FILE;
pub use error::SessionError;
pub use flush::FlushPolicy;
pub use inspect::{SessionSummary, StreamSummary, inspect, peek};
pub use manifest::{Anchors, FORMAT_VERSION, MANIFEST_FILE, Manifest, SessionState, SoftwareInfo, StreamInfo};
pub use reader::{SegmentInfo, StreamReader, list_segments};
pub use recovery::{RecoveredWal, RecoveryReport};
pub use segment::ROW_GROUP_ROWS;
pub use session::{REPLACED_DIR, Session, SetAside, stream_names};
pub use writer::{FlushReport, SEGMENT_BYTES, StreamStats, StreamWriter};
