//! The board emulator against known answers: readings, round rate, clock, determinism.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use stretchcap_protocol::board::{BoardDecoder, Decoded, FrameKind};
use stretchcap_sensor::physics::plate_capacitance_pf;
use stretchcap_sensor::{Layout, generate};
use stretchcap_sim::{BoardEmulator, BoardParams, DeviceClock};

fn layout(i: usize) -> Layout {
    Layout::from_spec(generate::shipped().remove(i).1, "t.toml").unwrap()
}

/// Rest capacitances: ε_r 2.8 silicone, 0.2 mm dielectric between the electrode layers.
fn rest_pf(l: &Layout) -> Vec<f64> {
    l.cells.iter().map(|c| plate_capacitance_pf(c.area_mm2, 2.8, 0.2)).collect()
}

#[test]
fn readings_decode_to_the_true_capacitance_within_the_noise() {
    let l = layout(1);
    let cells = rest_pf(&l);
    let params = BoardParams::default();
    let mut board = BoardEmulator::new(&l, params, 0, 1);
    assert_eq!(board.next(&cells).frame.kind, FrameKind::Boot);
    let mut worst: f64 = 0.0;
    for _ in 0..board.readout().rows.len() {
        let e = board.next(&cells);
        assert_eq!(e.frame.kind, FrameKind::Reading);
        let c = params.ne555.capacitance_pf(e.frame.frequency_hz(0).unwrap());
        worst = worst.max((c - e.true_pf[0]).abs());
    }
    // 5 σ of the reading noise plus a timer tick's worth of quantization.
    assert!(worst < 5.0 * params.noise_pf + 0.01, "worst reading error {worst} pF");
    let parasitic = board.next(&cells);
    assert_eq!(parasitic.frame.kind, FrameKind::Parasitic);
    let c = params.ne555.capacitance_pf(parasitic.frame.frequency_hz(0).unwrap());
    assert!((c - params.parasitic_pf).abs() < 5.0 * params.noise_pf);
    assert_eq!(board.next(&cells).frame.round, 1, "the round counter advances after the parasitic reading");
}

/// The biceps sheet's four sub-sensors: timed at once they give a round in a quarter of the
/// time they take one after another through one NE555, which is the paper's biceps rate
/// (its 2305 kept frames in 6 min and 1224 in 2 min, about 8 and 13 Hz before the ~20 % it
/// discarded); the readings themselves are the same either way.
#[test]
fn the_biceps_board_read_one_sub_sensor_after_another_scans_at_the_papers_rate() {
    let l = layout(2);
    let cells = rest_pf(&l);
    let rate = |parallel_channels: bool| {
        let params = BoardParams { parallel_channels, ..BoardParams::default() };
        let mut board = BoardEmulator::new(&l, params, 0, 4);
        board.next(&cells);
        let steps = board.readout().steps().len() + 1;
        let start = board.now_ns();
        let counts: Vec<Vec<u32>> = (0..steps * 10).map(|_| board.next(&cells).frame.counts).collect();
        (10.0 / ((board.now_ns() - start) as f64 * 1e-9), counts, steps)
    };
    let ((parallel, a, steps), (serial, b, _)) = (rate(true), rate(false));
    eprintln!(
        "biceps-144 round rate at rest: {parallel:.1} Hz in parallel, {serial:.2} Hz one after another ({steps} steps)"
    );
    assert_eq!(a, b, "the same readings either way");
    assert!((3.5..4.2).contains(&(parallel / serial)), "{parallel} / {serial}");
    assert!((6.0..9.5).contains(&serial), "{serial} Hz");
}

/// The paper reports about 8 Hz with R1 = 470 kΩ, R2 = 47 kΩ on its 92-cell sensor.
#[test]
fn the_prototype_scans_at_about_8_hz() {
    let l = layout(1);
    let cells = rest_pf(&l);
    let mut board = BoardEmulator::new(&l, BoardParams::default(), 0, 2);
    board.next(&cells);
    let steps = board.readout().steps().len() + 1;
    let start = board.now_ns();
    for _ in 0..steps * 10 {
        board.next(&cells);
    }
    let hz = 10.0 / ((board.now_ns() - start) as f64 * 1e-9);
    eprintln!("prototype-92 round rate at rest: {hz:.2} Hz ({steps} steps per round)");
    assert!((6.5..9.5).contains(&hz), "{hz} Hz");
    // Stretch raises capacitance and slows the scan: at 2x area everywhere (4x C) it drops.
    let stretched: Vec<f64> = cells.iter().map(|c| c * 4.0).collect();
    let t0 = board.now_ns();
    for _ in 0..steps {
        board.next(&stretched);
    }
    assert!(1.0 / ((board.now_ns() - t0) as f64 * 1e-9) < hz);
}

#[test]
fn board_clock_has_its_offset_and_drift_and_wraps_at_32_bits() {
    let l = layout(0);
    let cells = rest_pf(&l);
    let clock = DeviceClock { offset_us: 4_294_000_000.0, drift_ppm: 50.0 };
    let mut board = BoardEmulator::new(&l, BoardParams { clock, ..BoardParams::default() }, 0, 3);
    let first = board.next(&cells);
    let mut last = first.clone();
    let mut wrapped = false;
    for _ in 0..5_000 {
        let e = board.next(&cells);
        wrapped |= e.frame.device_time_us < last.frame.device_time_us;
        last = e;
    }
    assert!(wrapped, "the 32-bit µs counter wraps after 4294.97 s of board time");
    let host_us = (last.host_time_ns - first.host_time_ns) as f64 * 1e-3;
    let device_us = clock.device_us(last.host_time_ns) - clock.device_us(first.host_time_ns);
    assert!((device_us / host_us - 1.000_050).abs() < 1e-9);
}

#[test]
fn same_seed_same_bytes_and_the_codec_reads_them() {
    let l = layout(2);
    let cells = rest_pf(&l);
    let run = |seed| {
        let mut b = BoardEmulator::new(&l, BoardParams::default(), 0, seed);
        (0..500).flat_map(|_| b.next(&cells).frame.encode()).collect::<Vec<u8>>()
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
    let frames = BoardDecoder::new().push(&run(7));
    assert_eq!(frames.len(), 500);
    assert!(frames.iter().all(|d| matches!(d, Decoded::Frame(_))));
    // The biceps board reads its four sub-sensors in parallel: four channels per step.
    assert!(frames.iter().skip(1).all(|d| matches!(d, Decoded::Frame(f) if f.counts.len() == 4)));
}
