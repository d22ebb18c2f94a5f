//! The sensor board's firmware, emulated.
//!
//! Per round, the firmware switches through every step of the schedule (`Readout::steps`),
//! then reads the parasitic pads once. Per step it waits `settle_us` for the switches,
//! then times `periods` periods of each channel's NE555 with an input-capture timer at
//! `timer_hz`. A channel is a sub-sensor, read in parallel (the step ends when the slowest
//! channel is done) or, with `parallel_channels` off, one after another through one NE555,
//! each after its own settling time. The capacitance a channel sees is the sum of the cells
//! the step's row measures, plus the circuit's parasitic capacitance, plus Gaussian reading
//! noise.
//!
//! Default parameters, with their sources:
//! * R1 = 470 kΩ, R2 = 47 kΩ (paper, Appendix B);
//! * `timer_hz` = 90 MHz: an STM32F446 timer clock, the paper's Nucleo board;
//! * `periods` = 16, `settle_us` = 100 (assumption): with the paper's resistors this gives
//!   the paper's ~8 Hz round rate on the 92-cell prototype (see `sim/tests/board.rs`);
//! * `parasitic_pf` = 15 pF, `noise_pf` = 0.05 pF (assumptions: the paper subtracts a
//!   parasitic reading but reports no values).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use stretchcap_protocol::board::{BoardFrame, FrameKind};
use stretchcap_sensor::physics::Ne555;
use stretchcap_sensor::{Layout, Readout};

use crate::device_clock::DeviceClock;

/// The board's electrical and firmware parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoardParams {
    /// The NE555's charging resistors.
    pub ne555: Ne555,
    /// The input-capture timer's frequency, Hz.
    pub timer_hz: u32,
    /// NE555 periods timed per reading.
    pub periods: u16,
    /// Settling time after switching, before a reading, µs.
    pub settle_us: f64,
    /// The circuit's parasitic capacitance, added to every reading, pF.
    pub parasitic_pf: f64,
    /// Standard deviation of a reading's noise, pF.
    pub noise_pf: f64,
    /// The time the firmware takes to boot, µs.
    pub boot_us: f64,
    /// The board's clock.
    pub clock: DeviceClock,
    /// Whether each round ends with a reading of the parasitic pads (switch off to test a
    /// board that never reports its parasitic capacitance).
    pub parasitic_reading: bool,
    /// Whether a step times its channels at once, each on its own NE555 (true), or one
    /// after another through one NE555, each after its own settling time.
    pub parallel_channels: bool,
}

impl Default for BoardParams {
    fn default() -> Self {
        BoardParams {
            ne555: Ne555::default(),
            timer_hz: 90_000_000,
            periods: 16,
            settle_us: 100.0,
            parasitic_pf: 15.0,
            noise_pf: 0.05,
            boot_us: 1_000.0,
            clock: DeviceClock { offset_us: 3_600_000_000.0, drift_ppm: 20.0 },
            parasitic_reading: true,
            parallel_channels: true,
        }
    }
}

/// One frame the board sent, with the truth behind it.
#[derive(Clone, Debug, PartialEq)]
pub struct Emitted {
    /// The frame.
    pub frame: BoardFrame,
    /// Host time at which the frame's last byte left the board (end of the reading), ns.
    pub host_time_ns: u64,
    /// The capacitance each channel truly had (cells + parasitic, before noise), pF.
    pub true_pf: Vec<f64>,
}

/// The board firmware, stepping through its schedule.
#[derive(Clone, Debug)]
pub struct BoardEmulator {
    readout: Readout,
    steps: Vec<Vec<usize>>,
    groups: usize,
    params: BoardParams,
    rng: ChaCha8Rng,
    noise_pf: f64,
    now_ns: u64,
    round: u32,
    step: usize,
    booted: bool,
}

impl BoardEmulator {
    /// A board for `layout` that boots at host time `start_ns`, with noise from `seed`.
    pub fn new(layout: &Layout, params: BoardParams, start_ns: u64, seed: u64) -> BoardEmulator {
        let readout = Readout::for_layout(layout);
        let steps = readout.steps();
        let noise_pf = if params.noise_pf.is_finite() { params.noise_pf.max(0.0) } else { 0.0 };
        BoardEmulator {
            readout,
            steps,
            groups: layout.groups().len(),
            params,
            rng: ChaCha8Rng::seed_from_u64(seed),
            noise_pf,
            now_ns: start_ns,
            round: 0,
            step: 0,
            booted: false,
        }
    }

    /// The readout the firmware follows.
    pub fn readout(&self) -> &Readout {
        &self.readout
    }

    /// Reading steps in a round (the parasitic reading not counted).
    pub fn steps_per_round(&self) -> usize {
        self.steps.len()
    }

    /// The round in progress and the step that comes next.
    pub fn position(&self) -> (u32, usize) {
        (self.round, self.step)
    }

    /// The current host time of the board, ns.
    pub fn now_ns(&self) -> u64 {
        self.now_ns
    }

    /// Simulates a reset: the firmware boots again and its counters restart.
    pub fn reset(&mut self) {
        self.booted = false;
        self.round = 0;
        self.step = 0;
    }

    fn advance_us(&mut self, us: f64) {
        self.now_ns += (us * 1e3).round().max(0.0) as u64;
    }

    /// Times `periods` NE555 periods of a channel that truly has `true_pf`; returns the
    /// timer ticks and how long it took, µs.
    fn time_channel(&mut self, true_pf: f64) -> (u32, f64) {
        let z: f64 = self.rng.sample(StandardNormal);
        let seen = (true_pf + self.noise_pf * z).max(1e-3);
        let duration_s = f64::from(self.params.periods) / self.params.ne555.frequency_hz(seen);
        let ticks = (duration_s * f64::from(self.params.timer_hz)).round().clamp(1.0, f64::from(u32::MAX));
        (ticks as u32, duration_s * 1e6)
    }

    fn frame(&self, kind: FrameKind, step: u16, counts: Vec<u32>) -> BoardFrame {
        BoardFrame {
            kind,
            device_time_us: self.params.clock.device_us_u32(self.now_ns),
            round: self.round,
            step,
            timer_hz: self.params.timer_hz,
            periods: self.params.periods,
            counts,
        }
    }

    /// The next frame, for cells whose true capacitances are `cells_pf` during it: a boot
    /// frame first, then each step of a round, then the round's parasitic reading.
    pub fn next(&mut self, cells_pf: &[f64]) -> Emitted {
        if !self.booted {
            self.booted = true;
            self.advance_us(self.params.boot_us);
            let frame = self.frame(FrameKind::Boot, 0, vec![]);
            return Emitted { frame, host_time_ns: self.now_ns, true_pf: vec![] };
        }
        if self.step >= self.steps.len() && !self.params.parasitic_reading {
            self.step = 0;
            self.round = self.round.wrapping_add(1);
        }
        let (kind, step, truths): (FrameKind, u16, Vec<f64>) = if self.step < self.steps.len() {
            let rows = self.steps[self.step].clone();
            let truths = rows
                .iter()
                .map(|&r| {
                    self.readout.rows[r].cells.iter().map(|&c| cells_pf[c]).sum::<f64>() + self.params.parasitic_pf
                })
                .collect();
            (FrameKind::Reading, self.step as u16, truths)
        } else {
            (FrameKind::Parasitic, self.step as u16, vec![self.params.parasitic_pf; self.groups])
        };
        let timed: Vec<(u32, f64)> = truths.iter().map(|&c| self.time_channel(c)).collect();
        if self.params.parallel_channels {
            self.advance_us(self.params.settle_us);
            self.advance_us(timed.iter().map(|t| t.1).fold(0.0, f64::max));
        } else {
            self.advance_us(timed.iter().map(|t| self.params.settle_us + t.1).sum());
        }
        let frame = self.frame(kind, step, timed.iter().map(|t| t.0).collect());
        if self.step < self.steps.len() {
            self.step += 1;
        } else {
            self.step = 0;
            self.round = self.round.wrapping_add(1);
        }
        Emitted { frame, host_time_ns: self.now_ns, true_pf: truths }
    }
}
