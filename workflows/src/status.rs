//! The live status line of `record` (and later `serve`): rates, drops, gaps and clock
//! offsets, computed from the graph's meters once a second.

use std::collections::BTreeMap;

/// Formats successive meter snapshots as one status line each.
#[derive(Debug, Default)]
pub struct StatusLine {
    previous: BTreeMap<String, f64>,
    previous_ns: Option<u64>,
}

fn sum_matching(m: &BTreeMap<String, f64>, pred: impl Fn(&str) -> bool) -> f64 {
    m.iter().filter(|(k, _)| pred(k)).fold(0.0, |s, (_, v)| s + v)
}

impl StatusLine {
    /// The line for `meters` read at host time `now_ns`, `elapsed_s` into the recording.
    pub fn line(&mut self, meters: BTreeMap<String, f64>, now_ns: u64, elapsed_s: f64) -> String {
        let dt = self.previous_ns.map_or(0.0, |p| now_ns.saturating_sub(p) as f64 * 1e-9);
        let get = |k: &str| meters.get(k).copied().unwrap_or(0.0);
        let rate = |k: &str| {
            if dt > 0.0 { (get(k) - self.previous.get(k).copied().unwrap_or(0.0)) / dt } else { 0.0 }
        };
        let queue_drops = sum_matching(&meters, |k| k.contains("->") && k.ends_with(".drop"));
        let waits = sum_matching(&meters, |k| k.ends_with(".backpressure"));
        let restarts = sum_matching(&meters, |k| k.ends_with(".restart"));
        let clock = |source: &str| match (
            meters.get(&format!("clock.{source}.offset_ms")),
            meters.get(&format!("clock.{source}.drift_ppm")),
        ) {
            (Some(o), Some(d)) => format!("{:.3} s {d:+.1} ppm", o * 1e-3),
            _ => "-".to_string(),
        };
        let synced = get("sync.frames");
        let good = if synced > 0.0 { 100.0 * get("sync.good") / synced } else { 0.0 };
        let line = format!(
            "{elapsed_s:.0} s | board {:.1} Hz, {:.0} rejected, {:.0} gaps | mocap {:.0} Hz, {:.0} dropped | synced {:.1} Hz, {good:.0}% good | offset board {} mocap {} | queues {queue_drops:.0} dropped, {waits:.0} waits | restarts {restarts:.0}",
            rate("board.rounds"),
            get("board.drop"),
            get("board.gap"),
            rate("mocap.frames"),
            get("mocap-ingest.drop"),
            rate("sync.frames"),
            clock("board"),
            clock("mocap"),
        );
        self.previous = meters;
        self.previous_ns = Some(now_ns);
        line
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meters(pairs: &[(&str, f64)]) -> BTreeMap<String, f64> {
        pairs.iter().map(|(k, v)| (k.to_string(), *v)).collect()
    }

    #[test]
    fn rates_come_from_differences_between_snapshots() {
        let mut s = StatusLine::default();
        let first = s.line(meters(&[("board.rounds", 10.0), ("mocap.frames", 100.0)]), 1_000_000_000, 1.0);
        assert!(first.contains("board 0.0 Hz"), "{first}");
        let second = s.line(
            meters(&[
                ("board.rounds", 18.0),
                ("mocap.frames", 580.0),
                ("board.drop", 2.0),
                ("board.gap", 1.0),
                ("mocap-ingest.drop", 3.0),
                ("board->cell_frames.drop", 4.0),
                ("sync.frames", 8.0),
                ("sync.good", 6.0),
                ("clock.mocap.offset_ms", 125_000.5),
                ("clock.mocap.drift_ppm", 15.0),
            ]),
            3_000_000_000,
            3.0,
        );
        assert!(second.contains("board 4.0 Hz, 2 rejected, 1 gaps"), "{second}");
        assert!(second.contains("mocap 240 Hz, 3 dropped"), "{second}");
        assert!(second.contains("75% good"), "{second}");
        assert!(second.contains("offset board - mocap 125.001 s +15.0 ppm"), "{second}");
        assert!(second.contains("queues 4 dropped"), "{second}");
    }
}
