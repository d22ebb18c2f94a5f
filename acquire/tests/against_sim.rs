//! Acquisition logic against the simulator's truth: rounds, clocks, synchronized markers.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use stretchcap_acquire::{ClockEstimator, RoundAssembler, RoundOutput, TrackBuffer};
use stretchcap_protocol::board::{BoardDecoder, Decoded};
use stretchcap_protocol::natnet::{Packet, decode_packet};
use stretchcap_sensor::mesh::{MeshParams, build_mesh};
use stretchcap_sensor::{Layout, Readout};
use stretchcap_sim::scenario::spec::ScenarioSpec;
use stretchcap_sim::{ByteFaults, FaultPlan, Scenario, World, WorldEvent, WorldParams};

fn scenario(name: &str, seed: u64, seconds: f64) -> (Scenario, Layout) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenarios");
    let text = std::fs::read_to_string(dir.join(format!("{name}.toml"))).unwrap();
    let spec: ScenarioSpec = toml::from_str(&text).unwrap();
    let layout_path = dir.join(&spec.layout);
    let layout = Layout::from_toml(&std::fs::read_to_string(&layout_path).unwrap(), "layout").unwrap();
    let mesh = build_mesh(&layout, MeshParams::default()).unwrap();
    (Scenario::new(spec, &layout, mesh, seed, seconds).unwrap(), layout)
}

#[test]
fn rounds_match_the_truth_and_resets_start_epochs() {
    let (s, layout) = scenario("elbow", 2, 8.0);
    let faults =
        FaultPlan { bytes: ByteFaults { corrupt: 5e-5, drop: 0.0 }, resets_s: vec![4.0], ..FaultPlan::default() };
    let params = WorldParams { faults, ..WorldParams::default() };
    let ne555 = params.board.ne555;
    let world = World::new(s, &layout, params, 2);
    let rest = world.physics().rest_pf().to_vec();
    let mut asm = RoundAssembler::new(&Readout::for_layout(&layout), ne555, rest).unwrap();
    let mut decoder = BoardDecoder::default();
    let (mut cells, mut truths, mut boots) = (vec![], vec![], vec![]);
    for e in world {
        match e {
            WorldEvent::Serial { host_time_ns, bytes, .. } => {
                for d in decoder.push(&bytes) {
                    if let Decoded::Frame(f) = d {
                        for o in asm.push(&f, host_time_ns) {
                            match o {
                                RoundOutput::Cells(c) => cells.push(c),
                                RoundOutput::Boot { epoch } => boots.push(epoch),
                                _ => {}
                            }
                        }
                    }
                }
            }
            WorldEvent::Round(r) => truths.push(r),
            _ => {}
        }
    }
    assert_eq!(boots, vec![0, 1]);
    assert!(decoder.stats().rejected > 0, "corruption must cost some frames");
    let incomplete = cells.iter().filter(|c| !c.complete).count();
    assert!(incomplete > 0 && incomplete < cells.len() / 4, "{incomplete} of {} incomplete", cells.len());
    // Match rounds by (epoch, host time of the last reading): each truth ends at that frame.
    let mut worst: f64 = 0.0;
    let mut matched = 0;
    for c in cells.iter().filter(|c| c.complete) {
        if let Some(t) = truths.iter().find(|t| t.end_ns == c.host_time_ns.0) {
            for (a, b) in c.cells_pf.iter().zip(&t.seen_pf) {
                worst = worst.max((a - b).abs());
            }
            matched += 1;
        }
    }
    assert!(matched > cells.len() / 2, "{matched} of {} rounds matched a truth", cells.len());
    assert!(worst < 1.0, "worst cell error {worst} pF");
    assert!(cells.windows(2).all(|w| w[1].round_seq == w[0].round_seq + 1), "round_seq runs on across epochs");
    assert!(cells.iter().any(|c| c.board_epoch == 1));
}

#[test]
fn clocks_and_synchronized_markers_match_the_truth() {
    let (s, layout) = scenario("wrist", 3, 30.0);
    let truth_scenario = s.clone();
    let params = WorldParams::default();
    let version = params.natnet;
    let world = World::new(s, &layout, params, 3);
    let (board_clock, mocap_clock) = (world.board_clock(), world.mocap_clock());
    let rest = world.physics().rest_pf().to_vec();
    let mut asm = RoundAssembler::new(&Readout::for_layout(&layout), params_ne555(), rest).unwrap();
    let mut decoder = BoardDecoder::default();
    let mut board_est = ClockEstimator::new(1.0, 30, 5);
    let mut mocap_est = ClockEstimator::new(1.0, 30, 5);
    let mut unwrap = stretchcap_acquire::Unwrapper::default();
    let mut tracks = TrackBuffer::new(60_000_000_000, 12_000_000);
    let mut rounds = vec![];
    let mut exposures = vec![];
    for e in world {
        match e {
            WorldEvent::Serial { host_time_ns, bytes, .. } => {
                for d in decoder.push(&bytes) {
                    if let Decoded::Frame(f) = d {
                        board_est.push(unwrap.unwrap(f.device_time_us) as f64, host_time_ns);
                        for o in asm.push(&f, host_time_ns) {
                            if let RoundOutput::Cells(c) = o {
                                rounds.push(c);
                            }
                        }
                    }
                }
            }
            WorldEvent::Natnet { host_time_ns, bytes, .. } => {
                let Packet::Frame(f) = decode_packet(&bytes, version).unwrap() else { panic!() };
                let to_us = |ticks: u64| ticks as f64 / (stretchcap_sim::mocap::CLOCK_FREQUENCY_HZ as f64 / 1e6);
                mocap_est.push(to_us(f.transmit_ticks), host_time_ns);
                exposures.push((to_us(f.mid_exposure_ticks), f));
            }
            _ => {}
        }
    }
    let (bfit, mfit) = (board_est.fit().unwrap(), mocap_est.fit().unwrap());
    // Offsets against the truth at the end of the take.
    let end_ns = 30e9;
    let board_err = bfit.host_ns(board_clock.device_us(end_ns as u64)) - end_ns;
    let mocap_err = mfit.host_ns(mocap_clock.device_us(end_ns as u64)) - end_ns;
    eprintln!("clock offset error: board {:.3} ms, mocap {:.3} ms", board_err * 1e-6, mocap_err * 1e-6);
    assert!(board_err.abs() < 1e6 && mocap_err.abs() < 1e6);
    for (device_us, f) in &exposures {
        let t = mfit.host_ns(*device_us).round().max(0.0) as u64;
        tracks.push(t, f.labeled_markers.iter().map(|m| (m.id, m.position.map(|v| v * 1e3))).collect());
    }
    // Where the true marker centres are: on their bases above the sheet.
    let centres = stretchcap_sim::MocapEmulator::new(
        &truth_scenario.spec.mocap,
        &truth_scenario.mesh,
        &truth_scenario.marker_vertices,
        0,
        0,
    );
    // Each round's instant (the midpoint, on the board clock) mapped to host time; sampled.
    let (mut sum, mut n) = (0.0, 0usize);
    for c in rounds.iter().filter(|c| c.host_time_ns.0 > 5_000_000_000) {
        let t = bfit.host_ns(c.device_time_us.0 as f64).round() as u64;
        let Some(sample) = tracks.sample(t) else { continue };
        let pose = truth_scenario.pose(t as f64 * 1e-9);
        let centres = centres.markers_local(&pose);
        for (_, p) in &sample.markers {
            // The nearest true marker centre (ghosts are far from all of them and skipped).
            let best = centres
                .iter()
                .map(|&(c, _)| {
                    let q = pose.limb_to_room.apply(c);
                    ((q[0] - f64::from(p[0])).powi(2)
                        + (q[1] - f64::from(p[1])).powi(2)
                        + (q[2] - f64::from(p[2])).powi(2))
                    .sqrt()
                })
                .fold(f64::INFINITY, f64::min);
            if best < 5.0 {
                sum += best;
                n += 1;
            }
        }
    }
    let mean = sum / n as f64;
    eprintln!("synchronized markers: mean error {mean:.3} mm over {n} marker samples");
    assert!(n > 1000);
    assert!(mean < 0.5, "mean synchronized marker error {mean} mm");
}

fn params_ne555() -> stretchcap_sensor::physics::Ne555 {
    WorldParams::default().board.ne555
}
