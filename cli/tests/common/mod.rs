//! Helpers shared by the CLI's end-to-end tests.

#![allow(dead_code)]

use stretchcap_schemas::streams::{SyncQuality, SyncedFrame, TruthMocapFrame};

/// Synchronized markers against the simulator's true markers: for every `good` or
/// `partial` round, each marker's distance to the nearest true marker interpolated at the
/// round's instant (`to_truth_ns` maps the round's host time onto the truth's timeline).
/// Distances over 10 mm (ghosts) are left out. Returns the mean distance and the count.
pub fn synced_marker_error(
    synced: &[SyncedFrame],
    truth: &[TruthMocapFrame],
    to_truth_ns: impl Fn(u64) -> f64,
) -> (f64, usize) {
    let room = |f: &TruthMocapFrame, m: usize| -> [f64; 3] {
        let (r, p) = (&f.limb_to_room, f.markers_mm[m].map(f64::from));
        [0, 1, 2].map(|i| r[4 * i] * p[0] + r[4 * i + 1] * p[1] + r[4 * i + 2] * p[2] + r[4 * i + 3])
    };
    let (mut sum, mut n) = (0.0, 0usize);
    for f in synced.iter().filter(|f| f.quality == SyncQuality::Good || f.quality == SyncQuality::Partial) {
        let t = to_truth_ns(f.host_time_ns.0);
        let i = truth.partition_point(|m| (m.host_time_ns.0 as f64) <= t);
        let (Some(a), Some(b)) = (i.checked_sub(1).and_then(|j| truth.get(j)), truth.get(i)) else {
            continue;
        };
        let u = (t - a.host_time_ns.0 as f64) / (b.host_time_ns.0 - a.host_time_ns.0) as f64;
        for s in &f.markers {
            let best = (0..a.markers_mm.len())
                .map(|m| {
                    let (p, q) = (room(a, m), room(b, m));
                    let x = [0, 1, 2].map(|k| p[k] + u * (q[k] - p[k]));
                    ((x[0] - f64::from(s.x_mm)).powi(2)
                        + (x[1] - f64::from(s.y_mm)).powi(2)
                        + (x[2] - f64::from(s.z_mm)).powi(2))
                    .sqrt()
                })
                .fold(f64::INFINITY, f64::min);
            if best < 10.0 {
                sum += best;
                n += 1;
            }
        }
    }
    (sum / n.max(1) as f64, n)
}

/// Complete cell frames against the true rounds at the same board-clock instant (not by
/// arrival: rounds a pty buffered arrive late). `board_us` maps a true round's host time
/// onto the board clock. Returns how many matched a true round within 20 ms, and the worst
/// cell error among them, pF.
pub fn matched_rounds(
    cells: &[stretchcap_schemas::streams::CellFrame],
    rounds: &[stretchcap_schemas::streams::TruthRound],
    board_us: impl Fn(u64) -> f64,
) -> (usize, f64) {
    let (mut matched, mut worst) = (0, 0.0f64);
    for c in cells.iter().filter(|c| c.complete) {
        let d = c.device_time_us.0 as f64;
        let Some(t) = rounds.iter().min_by_key(|t| (board_us(t.host_time_ns.0) - d).abs() as u64) else { continue };
        if (board_us(t.host_time_ns.0) - d).abs() > 20e3 {
            continue;
        }
        let e = c.cells_pf.iter().zip(&t.seen_pf).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        worst = worst.max(e);
        matched += 1;
    }
    (matched, worst)
}
