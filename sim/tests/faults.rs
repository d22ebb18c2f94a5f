//! Fault-injected board streams: no corrupt frame accepted, every fault visible, resets seen.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use stretchcap_protocol::board::{BoardDecoder, BoardFrame, Decoded, FrameKind};
use stretchcap_sensor::physics::plate_capacitance_pf;
use stretchcap_sensor::{Layout, generate};
use stretchcap_sim::{BoardEmulator, BoardParams, ByteFaults, FaultInjector};

fn board_stream(frames: usize, reset_at: Option<usize>) -> Vec<BoardFrame> {
    let l = Layout::from_spec(generate::prototype_92(), "t.toml").unwrap();
    let cells: Vec<f64> = l.cells.iter().map(|c| plate_capacitance_pf(c.area_mm2, 2.8, 0.2)).collect();
    let mut b = BoardEmulator::new(&l, BoardParams::default(), 0, 5);
    (0..frames)
        .map(|i| {
            if Some(i) == reset_at {
                b.reset();
            }
            b.next(&cells).frame
        })
        .collect()
}

#[test]
fn corrupted_and_dropped_bytes_never_yield_a_frame_that_was_not_sent() {
    let sent = board_stream(20_000, None);
    let wire: Vec<u8> = sent.iter().flat_map(BoardFrame::encode).collect();
    let mut inject = FaultInjector::new(ByteFaults { corrupt: 2e-4, drop: 2e-4 }, 11);
    let damaged = inject.apply(&wire);
    let log = inject.log();
    assert!(log.corrupted > 50 && log.dropped > 50, "{log:?}");

    let mut dec = BoardDecoder::new();
    let mut got = Vec::new();
    for chunk in damaged.chunks(61) {
        for d in dec.push(chunk) {
            if let Decoded::Frame(f) = d {
                got.push(f);
            }
        }
    }
    // Every accepted frame is one that was sent, in order.
    let mut it = sent.iter();
    for f in &got {
        assert!(it.any(|s| s == f), "accepted a frame that was never sent: {f:?}");
    }
    // A fault costs its frame, and a fault on a delimiter merges two frames: at most two.
    let lost = sent.len() - got.len();
    let faults = log.corrupted + log.dropped;
    assert!(lost > 0 && lost as u64 <= 2 * faults, "lost {lost} for {log:?}");
    assert!(dec.stats().rejected > 0, "the damage is counted");
}

#[test]
fn a_board_reset_restarts_the_counters_after_a_boot_frame() {
    let frames = board_stream(400, Some(300));
    assert_eq!(frames[0].kind, FrameKind::Boot);
    assert_eq!(frames[300].kind, FrameKind::Boot);
    assert!(frames[299].round >= 1);
    assert_eq!((frames[301].round, frames[301].step), (0, 0));
}
