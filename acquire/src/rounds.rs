//! Board frames into rounds of cell capacitances.
//!
//! A round is every step of the layout's schedule, then (if the firmware reports it) the
//! parasitic-pad reading. A round ends at its parasitic frame, or when a frame of a later
//! round arrives. Its capacitances are the NE555 readings less the parasitic capacitance
//! (the round's own reading, else the latest one), solved by least squares; rows that never
//! arrived are left out of the solve, and the round is marked incomplete.
//!
//! The round's reference instant is the midpoint of its first and last readings on the board
//! clock: each cell is a least-squares mix of readings spread over the round, and the
//! midpoint is the instant with the smallest worst-case distance to all of them (and their
//! mean when steps take equal time), so it is where the mocap is sampled.

use stretchcap_protocol::board::{BoardFrame, FrameKind};
use stretchcap_schemas::streams::{BoardReading, CellFrame};
use stretchcap_schemas::{DeviceTimeUs, HostTimeNs};
use stretchcap_sensor::physics::{Ne555, area_ratio, subtract_parasitic};
use stretchcap_sensor::{CellSolver, Readout, SolveError};

use crate::unwrap::Unwrapper;

/// What the assembler made of a frame.
#[derive(Clone, Debug, PartialEq)]
pub enum RoundOutput {
    /// One row per channel of a reading frame.
    Readings(Vec<BoardReading>),
    /// A finished round.
    Cells(CellFrame),
    /// The board booted: a new epoch begins (the first boot is epoch 0).
    Boot {
        /// The new epoch.
        epoch: u32,
    },
    /// Rounds or steps were skipped between two frames.
    Gap {
        /// Rounds never seen.
        rounds: u64,
        /// Steps missing from the round just finished.
        steps: u64,
    },
    /// A frame that does not fit the layout (a step or channel count it does not have).
    Mismatch(String),
}

/// Counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AssemblerStats {
    /// Reading frames used.
    pub readings: u64,
    /// Rounds emitted.
    pub rounds: u64,
    /// Of which incomplete.
    pub incomplete: u64,
    /// Rounds that could not be solved (too few rows) and were dropped.
    pub unsolvable: u64,
    /// Board boots seen.
    pub boots: u64,
    /// Frames that did not fit the layout.
    pub mismatched: u64,
}

#[derive(Clone, Debug)]
struct Partial {
    round: u32,
    rows: Vec<Option<f64>>,
    parasitic: Option<f64>,
    first_us: u64,
    last_us: u64,
    last_host_ns: u64,
    steps_seen: usize,
}

/// Assembles rounds from decoded frames.
#[derive(Clone, Debug)]
pub struct RoundAssembler {
    steps: Vec<Vec<usize>>,
    rows: usize,
    solver: CellSolver,
    ne555: Ne555,
    rest_pf: Vec<f64>,
    epoch: Option<u32>,
    round_seq: u64,
    last_round: Option<u32>,
    partial: Option<Partial>,
    parasitic: Option<f64>,
    clock: Unwrapper,
    stats: AssemblerStats,
}

impl RoundAssembler {
    /// An assembler for `readout`, read with `ne555`; `rest_pf` gives each cell's rest
    /// capacitance for the area-ratio column.
    pub fn new(readout: &Readout, ne555: Ne555, rest_pf: Vec<f64>) -> Result<RoundAssembler, SolveError> {
        Ok(RoundAssembler {
            steps: readout.steps(),
            rows: readout.rows.len(),
            solver: CellSolver::new(readout)?,
            ne555,
            rest_pf,
            epoch: None,
            round_seq: 0,
            last_round: None,
            partial: None,
            parasitic: None,
            clock: Unwrapper::default(),
            stats: AssemblerStats::default(),
        })
    }

    /// Counters so far.
    pub fn stats(&self) -> AssemblerStats {
        self.stats
    }

    /// Takes one decoded frame that arrived at host time `host_ns`.
    pub fn push(&mut self, frame: &BoardFrame, host_ns: u64) -> Vec<RoundOutput> {
        let (mut readings, mut out) = (Vec::new(), Vec::new());
        self.push_into(frame, host_ns, &mut readings, &mut out);
        if !readings.is_empty() {
            // A reading frame's rows come after what its arrival finished.
            out.push(RoundOutput::Readings(readings));
        }
        out
    }

    /// [`RoundAssembler::push`] appending to the caller's lists: a reading frame's rows to
    /// `readings` (never as [`RoundOutput::Readings`]), everything else to `out`. The board
    /// stage's path, which batches both over many frames without a list per frame.
    pub fn push_into(
        &mut self,
        frame: &BoardFrame,
        host_ns: u64,
        readings: &mut Vec<BoardReading>,
        out: &mut Vec<RoundOutput>,
    ) {
        if frame.kind == FrameKind::Boot {
            self.finish(out);
            let epoch = self.epoch.map_or(0, |e| e + 1);
            self.epoch = Some(epoch);
            self.last_round = None;
            self.parasitic = None;
            self.clock.reset();
            self.stats.boots += 1;
            out.push(RoundOutput::Boot { epoch });
            return;
        }
        // Data without a boot frame first (the host connected mid-stream): epoch 0.
        let epoch = *self.epoch.get_or_insert(0);
        let device_us = self.clock.unwrap(frame.device_time_us);
        if self.partial.as_ref().is_some_and(|p| p.round != frame.round) {
            self.finish(out);
        }
        if self.partial.is_none() {
            if let Some(last) = self.last_round {
                let skipped = u64::from(frame.round.wrapping_sub(last)).saturating_sub(1);
                if skipped > 0 && skipped < u64::from(u32::MAX / 2) {
                    out.push(RoundOutput::Gap { rounds: skipped, steps: 0 });
                }
            }
            self.partial = Some(Partial {
                round: frame.round,
                rows: vec![None; self.rows],
                parasitic: None,
                first_us: device_us,
                last_us: device_us,
                last_host_ns: host_ns,
                steps_seen: 0,
            });
        }
        let (ne555, steps) = (self.ne555, &self.steps);
        let Some(p) = self.partial.as_mut() else { return };
        match frame.kind {
            FrameKind::Parasitic => {
                let c = frame.frequency_hz(0).map(|f| ne555.capacitance_pf(f));
                p.parasitic = c;
                p.last_host_ns = host_ns;
                self.parasitic = c.or(self.parasitic);
                self.finish(out);
            }
            FrameKind::Reading => {
                let Some(rows) = steps.get(frame.step as usize) else {
                    self.stats.mismatched += 1;
                    out.push(RoundOutput::Mismatch(format!("step {} of a {}-step schedule", frame.step, steps.len())));
                    return;
                };
                if frame.counts.len() != rows.len() {
                    self.stats.mismatched += 1;
                    out.push(RoundOutput::Mismatch(format!(
                        "step {} has {} channels, the layout's schedule {}",
                        frame.step,
                        frame.counts.len(),
                        rows.len()
                    )));
                    return;
                }
                let parasitic = self.parasitic.unwrap_or(0.0);
                readings.reserve(rows.len());
                for (ch, &row) in rows.iter().enumerate() {
                    let f = frame.frequency_hz(ch).unwrap_or(0.0);
                    let c = if f > 0.0 { ne555.capacitance_pf(f) } else { f64::NAN };
                    p.rows[row] = c.is_finite().then_some(c);
                    readings.push(BoardReading {
                        board_epoch: epoch,
                        round_seq: u64::from(frame.round),
                        combination: row as u16,
                        device_time_us: DeviceTimeUs(device_us),
                        host_time_ns: HostTimeNs(host_ns),
                        raw_count: frame.counts[ch],
                        frequency_hz: f,
                        capacitance_pf: subtract_parasitic(c, parasitic),
                    });
                }
                p.steps_seen += 1;
                p.last_us = device_us;
                p.last_host_ns = host_ns;
                self.stats.readings += 1;
            }
            FrameKind::Boot => {}
        }
    }

    /// Finishes the round in progress, if any.
    pub fn flush(&mut self) -> Vec<RoundOutput> {
        let mut out = Vec::new();
        self.finish(&mut out);
        out
    }

    fn finish(&mut self, out: &mut Vec<RoundOutput>) {
        let Some(p) = self.partial.take() else { return };
        self.last_round = Some(p.round);
        let missing: Vec<usize> = (0..p.rows.len()).filter(|&i| p.rows[i].is_none()).collect();
        if missing.len() == p.rows.len() {
            return;
        }
        let parasitic = p.parasitic.or(self.parasitic);
        let measured: Vec<f64> =
            p.rows.iter().map(|r| subtract_parasitic(r.unwrap_or(0.0), parasitic.unwrap_or(0.0))).collect();
        let steps_missing = (self.steps.len() - p.steps_seen.min(self.steps.len())) as u64;
        if steps_missing > 0 {
            out.push(RoundOutput::Gap { rounds: 0, steps: steps_missing });
        }
        let cells = match self.solver.solve_with_missing(&measured, &missing) {
            Ok(c) => c,
            Err(_) => {
                self.stats.unsolvable += 1;
                return;
            }
        };
        let complete = missing.is_empty() && p.parasitic.is_some();
        self.stats.rounds += 1;
        self.stats.incomplete += u64::from(!complete);
        let area = cells.iter().zip(&self.rest_pf).map(|(&c, &c0)| area_ratio(c, c0)).collect();
        out.push(RoundOutput::Cells(CellFrame {
            board_epoch: self.epoch.unwrap_or(0),
            round_seq: self.round_seq,
            device_time_us: DeviceTimeUs(p.first_us + (p.last_us - p.first_us) / 2),
            host_time_ns: HostTimeNs(p.last_host_ns),
            complete,
            missing_rows: missing.len() as u16,
            cells_pf: cells,
            area_ratio: area,
        }));
        self.round_seq += 1;
    }
}
