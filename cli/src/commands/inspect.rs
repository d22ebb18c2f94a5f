//! `stretchcap inspect SESSION [--json]`.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use stretchcap_sessions::{SessionSummary, inspect};

use crate::commands::stdout::emit;

/// Arguments of `inspect`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The session directory.
    session: PathBuf,
    /// Print JSON (a stable interface for scripts) instead of a table.
    #[arg(long)]
    json: bool,
}

/// Runs `inspect`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let summary = inspect(&args.session).with_context(|| format!("inspecting {}", args.session.display()))?;
    if args.json { emit(&format!("{}\n", serde_json::to_string_pretty(&summary)?)) } else { emit(&table(&summary)) }
}

fn seconds(ns: Option<u64>) -> String {
    ns.map_or("-".into(), |t| format!("{:.3}", t as f64 * 1e-9))
}

fn table(s: &SessionSummary) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "session {}  (format {}, stretchcap {}, {:?}{})",
        s.session_id,
        s.format_version,
        s.software_version,
        s.state,
        if s.busy { ", being written by another process" } else { "" }
    );
    let _ = writeln!(
        t,
        "{:<24} {:>10} {:>8} {:>12} {:>12} {:>7}",
        "stream", "rows", "segments", "first_s", "last_s", "schema"
    );
    for st in &s.streams {
        let _ = writeln!(
            t,
            "{:<24} {:>10} {:>8} {:>12} {:>12} {:>7}",
            st.name,
            st.rows,
            st.segments,
            seconds(st.first_ns),
            seconds(st.last_ns),
            st.schema_version.map_or("-".into(), |v| format!("v{v}"))
        );
        for broken in &st.broken_segments {
            let _ = writeln!(t, "  ! {broken}");
        }
        if st.open_wals > 0 {
            let _ = writeln!(t, "  {} write-ahead log(s) still open", st.open_wals);
        }
    }
    if s.recovery.is_empty() {
        let _ = writeln!(t, "recovery: nothing to do ({} recoveries in the session's history)", s.recoveries_total);
    } else {
        let _ = writeln!(t, "recovery: {} rows recovered", s.recovered_rows);
        for w in &s.recovery.wals {
            let _ = writeln!(
                t,
                "  {}/{}: {} rows{}{}",
                w.stream,
                w.file,
                w.rows,
                if w.discarded_bytes > 0 {
                    format!(", {} torn bytes discarded", w.discarded_bytes)
                } else {
                    String::new()
                },
                w.quarantined.as_ref().map_or(String::new(), |q| format!(", original kept at {q}"))
            );
        }
    }
    t
}
