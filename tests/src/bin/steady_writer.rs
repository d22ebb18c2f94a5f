//! Fixture for the crash test: records mocap frames into a new session at a steady rate and
//! prints `durable N` after every flush (write + fsync), until it is killed.
//!
//! Usage: `steady-writer SESSION_DIR RATE_HZ FLUSH_INTERVAL_MS`

use std::io::Write;
use std::time::Duration;

use stretchcap_schemas::{Clock, SystemClock};
use stretchcap_sessions::{Anchors, FlushPolicy, Session};
use stretchcap_tests::mocap_frame;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dir = args.next().ok_or("missing SESSION_DIR")?;
    let rate: u64 = args.next().ok_or("missing RATE_HZ")?.parse()?;
    let interval_ms: u64 = args.next().ok_or("missing FLUSH_INTERVAL_MS")?.parse()?;
    let clock = SystemClock::new();
    let policy = FlushPolicy { rows: usize::MAX, interval_ms, segment_rows: 500, ..FlushPolicy::default() };
    let anchors = Anchors { wall_origin_ns: clock.origin_wall().0, monotonic_start_ns: clock.now().0 };
    let session =
        Session::create(std::path::Path::new(&dir), serde_json::json!({"fixture": "steady-writer"}), anchors, policy)?;
    let mut writer = session.writer()?;
    let period = Duration::from_nanos(1_000_000_000 / rate.max(1));
    let mut out = std::io::stdout().lock();
    for i in 0.. {
        if let Some(report) = writer.append(mocap_frame(i, 21), clock.now())? {
            writeln!(out, "durable {}", report.durable_rows)?;
            out.flush()?;
        }
        std::thread::sleep(period);
    }
    Ok(())
}
