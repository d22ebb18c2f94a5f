//! `stretchcap archive push SESSION... --to URL` and `stretchcap query --archive URL "SQL"`.

use std::fmt::Write as _;

use stretchcap_workflows::archive::{PushSpec, QuerySpec, push, query};

use crate::commands::stdout::emit;

/// What can be done with a lab archive.
#[derive(clap::Subcommand, Debug)]
pub enum ArchiveCommand {
    /// Publish closed sessions into an archive of Delta Lake tables (one per stream, plus
    /// `sessions`), partitioned by session; a session already there is left as it is.
    Push(PushSpec),
}

/// Runs `archive`.
pub fn run(cmd: ArchiveCommand) -> anyhow::Result<()> {
    let ArchiveCommand::Push(spec) = cmd;
    let done = push(&spec)?;
    if spec.json {
        return emit(&format!("{}\n", serde_json::to_string_pretty(&done)?));
    }
    let mut out = String::new();
    for s in &done {
        let streams = s.streams.iter().filter(|t| t.written).count();
        if s.already_archived {
            let _ = writeln!(out, "{}: already in the archive, left as it is", s.session_id);
        } else {
            let _ = writeln!(out, "{}: {} rows in {streams} streams", s.session_id, s.rows_written());
        }
    }
    emit(&out)
}

/// Runs `query`.
pub fn run_query(spec: QuerySpec) -> anyhow::Result<()> {
    let out = query(&spec)?;
    if spec.json {
        emit(&format!("{}\n", serde_json::to_string_pretty(&out.rows)?))
    } else {
        emit(&format!("{}\n", out.table))
    }
}
