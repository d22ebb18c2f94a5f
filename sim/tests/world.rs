//! The whole world: same seed same bytes, what the board and mocap send decodes back to
//! the truth, and each fault does what it says.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

mod common;

use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};

use stretchcap_protocol::board::{BoardDecoder, Decoded, FrameKind};
use stretchcap_protocol::natnet::{Packet, decode_packet};
use stretchcap_sim::{ByteFaults, FaultKind, FaultPlan, WorldEvent, WorldParams};

/// A digest of everything a world emits: bytes, truths, faults.
fn digest(name: &str, seed: u64, seconds: f64) -> (u64, usize) {
    let mut h = DefaultHasher::new();
    let mut n = 0;
    for e in common::world(name, seed, seconds, WorldParams::default()) {
        n += 1;
        match e {
            WorldEvent::Serial { host_time_ns, bytes, .. } => (0u8, host_time_ns, bytes).hash(&mut h),
            WorldEvent::Natnet { host_time_ns, bytes, .. } => (1u8, host_time_ns, bytes).hash(&mut h),
            WorldEvent::Mocap(m) => {
                (2u8, m.sample.exposure_ns).hash(&mut h);
                for p in &m.markers_local {
                    p.map(f64::to_bits).hash(&mut h);
                }
            }
            WorldEvent::Round(r) => {
                (3u8, r.round, r.mid_ns).hash(&mut h);
                r.seen_pf.iter().map(|v| v.to_bits()).collect::<Vec<_>>().hash(&mut h);
            }
            WorldEvent::Fault { host_time_ns, .. } => (4u8, host_time_ns).hash(&mut h),
        }
    }
    (h.finish(), n)
}

#[test]
fn same_seed_same_bytes_other_seed_other_bytes() {
    for name in ["elbow", "poke"] {
        let a = digest(name, 11, 4.0);
        assert_eq!(a, digest(name, 11, 4.0), "{name}: the same seed must give the same take");
        assert_ne!(a.0, digest(name, 12, 4.0).0, "{name}: another seed must give another take");
        assert!(a.1 > 1000, "{name}: {} events in 4 s", a.1);
    }
}

#[test]
fn board_frames_decode_to_rounds_whose_cells_match_the_truth() {
    let (s, layout) = common::scenario("elbow", 5, 6.0);
    let params = WorldParams::default();
    let noise = params.board.noise_pf;
    let world = stretchcap_sim::World::new(s, &layout, params, 5);
    let (solved, truths) = common::solved_rounds(world, &layout);
    assert!(solved.len() >= 40, "{} rounds in 6 s", solved.len());
    assert_eq!(solved.len(), truths.len());
    let mut worst: f64 = 0.0;
    for ((round, cells), truth) in solved.iter().zip(&truths) {
        assert_eq!(*round, truth.round);
        for (c, t) in cells.iter().zip(&truth.seen_pf) {
            worst = worst.max((c - t).abs());
        }
    }
    // Noise on rows and the parasitic reading, amplified by the solve, plus the motion within
    // a round (the truth is the round's middle): under 1 pF on cells of tens of pF.
    eprintln!("worst cell error against the round's mid-time truth: {worst:.3} pF (noise {noise} pF per reading)");
    assert!(worst < 1.0, "worst cell error {worst} pF");
}

#[test]
fn natnet_packets_decode_back_to_the_frames_sent() {
    let mut frames = 0;
    for e in common::world("wrist", 6, 2.0, WorldParams::default()) {
        if let WorldEvent::Mocap(m) = e {
            let bytes = stretchcap_protocol::natnet::encode_frame(&m.sample.frame, WorldParams::default().natnet);
            let Packet::Frame(f) = decode_packet(&bytes, WorldParams::default().natnet).unwrap() else { panic!() };
            assert_eq!(*f, m.sample.frame);
            // Positions are sent in metres.
            for (lm, o) in f.labeled_markers.iter().zip(&m.sample.observed) {
                assert_eq!(lm.id, o.track_id);
                assert!((f64::from(lm.position[0]) * 1e3 - o.position_mm[0]).abs() < 1e-3);
            }
            frames += 1;
        }
    }
    assert_eq!(frames, 200, "2 s at the shipped 100 Hz");
}

#[test]
fn faults_happen_when_and_as_planned() {
    let faults = FaultPlan {
        bytes: ByteFaults { corrupt: 1e-4, drop: 1e-4 },
        resets_s: vec![2.0],
        disconnects_s: vec![[3.0, 3.5]],
        udp_loss: 0.02,
        udp_duplicate: 0.02,
        udp_reorder: 0.02,
    };
    let params = WorldParams { faults, ..WorldParams::default() };
    let mut decoder = BoardDecoder::default();
    let (mut boots, mut serial_in_outage, mut accepted) = (0, 0, 0);
    let (mut lost, mut dup, mut late) = (0, 0, 0);
    let mut frame_numbers = vec![];
    let mut sent = std::collections::HashSet::new();
    for e in common::world("forearm", 8, 5.0, params) {
        match e {
            WorldEvent::Serial { host_time_ns, bytes, emitted } => {
                sent.insert(emitted.frame.encode());
                if (3.0e9 as u64..3.5e9 as u64).contains(&host_time_ns) {
                    serial_in_outage += 1;
                }
                for d in decoder.push(&bytes) {
                    if let Decoded::Frame(f) = d {
                        assert!(sent.contains(&f.encode()), "a corrupted frame was accepted: {f:?}");
                        accepted += 1;
                        boots += usize::from(f.kind == FrameKind::Boot);
                    }
                }
            }
            WorldEvent::Natnet { frame_number, .. } => frame_numbers.push(frame_number),
            WorldEvent::Fault { kind: FaultKind::UdpLost, .. } => lost += 1,
            WorldEvent::Fault { kind: FaultKind::UdpDuplicated, .. } => dup += 1,
            WorldEvent::Fault { kind: FaultKind::UdpReordered, .. } => late += 1,
            _ => {}
        }
    }
    assert_eq!(boots, 2, "the first boot and one reset");
    assert_eq!(serial_in_outage, 0, "nothing crosses a downed link");
    assert!(accepted > 5_000);
    assert!(decoder.stats().rejected > 0, "byte faults must show up as rejected chunks");
    assert!(lost > 0 && dup > 0 && late > 0, "lost {lost} dup {dup} late {late}");
    assert_eq!(frame_numbers.len(), 500 - lost + dup, "5 s at 100 Hz");
    let out_of_order = frame_numbers.windows(2).filter(|w| w[1] < w[0]).count();
    // Each late packet arrives after its successor, unless that successor was lost.
    assert!(out_of_order <= late && out_of_order + 3 >= late, "{out_of_order} out of order, {late} late");
}
