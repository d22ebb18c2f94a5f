//! A lab archive on an open table format: sessions published into Delta Lake tables, which
//! DataFusion (here), Spark, Polars and DuckDB read in place.
//!
//! Layout under an archive's root (a local folder or `s3://bucket/prefix`):
//! * `streams/<stream>/`: one Delta table per stream (`raw_serial`, `cell_frames`,
//!   `labeled_frames`, ...), partitioned by `session_id`, its columns the stream's in Delta's
//!   types ([`compat`]), its configuration the stream's schema name, version, time column
//!   and units (`stretchcap.*`);
//! * `sessions/`: one row per session ([`catalog::SessionRow`]), appended after all its
//!   streams landed, so a session in the catalog is whole in every stream table.
//!
//! Each session lands in each table in one commit carrying a Delta application transaction
//! named after the session ([`table`]), so a session pushed twice lands once and two pushes
//! at once both land. The session directory is only ever read.
//!
//! Why Delta Lake: delta-rs is a maintained native Rust implementation that writes (not only
//! reads) with the protocol's optimistic concurrency and application transactions, has a
//! DataFusion table provider, and its Python binding (`deltalake`), Polars, DuckDB's `delta`
//! extension and Spark read the tables; the Rust Iceberg crate needs a catalog service
//! for concurrent commits, which a lab with a shared folder or a bucket does not run.

pub mod catalog;
pub mod compat;
pub mod error;
pub mod export;
pub mod location;
pub mod push;
pub mod query;
pub mod stream;
pub mod table;

pub use catalog::SessionRow;
pub use error::{ArchiveError, Result};
pub use export::{ArchivedSession, export_stream, select_sessions};
pub use location::Archive;
pub use push::{SessionPush, default_rig, push_session};
pub use query::{json_rows, list_tables, query, text_table};
pub use stream::StreamPush;
