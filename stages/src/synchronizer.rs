//! The synchronizer: board rounds and mocap frames onto the host clock, and the mocap's
//! tracks sampled at each round's instant.
//!
//! Each source's clock is fitted to the lower envelope of its (device time, arrival) pairs:
//! the board's from every reading, the mocap's from each frame's transmit time (its delay to
//! the host is only the network's). A round's instant is the midpoint of its readings on the
//! board clock (see `stretchcap_acquire::RoundAssembler`).
//!
//! Its output depends only on the data, never on how the board's and the mocap's messages
//! interleave in its mailbox, so a replay reproduces a live run byte for byte: a round that
//! arrived at host time `a` is emitted once the mocap's arrivals have passed `a + margin`
//! (or, if the mocap stalls, once the board's have passed `a + wait`), using exactly the
//! samples and frames that arrived by `a + margin`. Fits are recorded as `clock_estimates`.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use kameo::actor::{Actor, ActorRef};
use kameo::message::{Context, Message};
use stretchcap_acquire::{ClockEstimator, TrackBuffer};
use stretchcap_schemas::HostTimeNs;
use stretchcap_schemas::streams::{
    BoardReading, CellFrame, ClockEstimate, EventKind, MocapFrame, SyncQuality, SyncedFrame, SyncedMarker,
};

use stretchcap_actors::{Drain, Edge, Rows, StageContext, fan_out};

/// Where the synchronizer sends what it makes.
#[derive(Clone, Debug)]
pub struct SyncOutputs {
    /// Synchronized frames, to every listed edge.
    pub synced: Vec<Edge<Rows<SyncedFrame>>>,
    /// Clock estimates.
    pub clocks: Edge<Rows<ClockEstimate>>,
}

/// Clock fits handed from one session's synchronizer to the next, so that a session the
/// capture service starts on a warm connection is synchronized from its first round
/// instead of after the first seconds of fitting. A source whose clock jumped in between
/// (a restart, a wrap) is detected on its first sample and fitted anew.
#[derive(Clone, Debug, Default)]
pub struct WarmClocks(Arc<Mutex<Option<SavedClocks>>>);

#[derive(Clone, Debug)]
struct SavedClocks {
    board: ClockEstimator,
    mocap: ClockEstimator,
    board_epoch: Option<u32>,
}

impl WarmClocks {
    fn take(&self) -> Option<SavedClocks> {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).take()
    }

    fn save(&self, saved: SavedClocks) {
        *self.0.lock().unwrap_or_else(|p| p.into_inner()) = Some(saved);
    }
}

/// How far behind the newest mocap frame frames are held while no round waits for them.
pub const MOCAP_BACKLOG_NS: u64 = 10_000_000_000;

/// The synchronizer's arguments.
#[derive(Clone, Debug)]
pub struct SynchronizerArgs {
    /// Its context.
    pub stage: StageContext,
    /// How long after a round's arrival the board may run on before the round is emitted
    /// without waiting further for a stalled mocap, ns.
    pub wait_ns: u64,
    /// How far past a round's arrival the mocap's arrivals must be before the round is
    /// emitted (covers the mocap's latency and the frame after the instant), ns.
    pub margin_ns: u64,
    /// Whether there is a mocap at all (a session without one emits at once).
    pub expect_mocap: bool,
    /// Start from the clock fits the previous session left here, and leave ours at the end.
    pub warm: Option<WarmClocks>,
    /// Outputs.
    pub out: SyncOutputs,
}

/// The `wait_ns` of a replay: no round is emitted for a stalled mocap, the take's end
/// flushes every round.
pub const WAIT_FOR_THE_END: u64 = u64::MAX;

impl SynchronizerArgs {
    /// Whether rounds wait for the take's end rather than for a stalled mocap (a replay).
    pub fn waits_for_the_end(&self) -> bool {
        self.wait_ns == WAIT_FOR_THE_END
    }
}

/// The synchronizer.
pub struct Synchronizer {
    args: SynchronizerArgs,
    board: ClockEstimator,
    mocap: ClockEstimator,
    board_epoch: Option<u32>,
    board_samples: VecDeque<(u32, u64, u64)>,
    mocap_frames: VecDeque<MocapFrame>,
    tracks: TrackBuffer,
    pending: VecDeque<CellFrame>,
    board_watermark: u64,
    mocap_watermark: u64,
    last_estimate_ns: Option<u64>,
}

impl Actor for Synchronizer {
    type Args = SynchronizerArgs;
    type Error = kameo::error::Infallible;

    async fn on_start(args: Self::Args, _: ActorRef<Self>) -> Result<Self, Self::Error> {
        args.stage.begin_epoch();
        let saved = args.warm.as_ref().and_then(WarmClocks::take);
        let (board, mocap, board_epoch) = match saved {
            Some(s) => (s.board, s.mocap, s.board_epoch),
            None => (ClockEstimator::new(1.0, 30, 3), ClockEstimator::new(1.0, 30, 3), None),
        };
        Ok(Synchronizer {
            args,
            board,
            mocap,
            board_epoch,
            board_samples: VecDeque::new(),
            mocap_frames: VecDeque::new(),
            tracks: TrackBuffer::new(10_000_000_000, 30_000_000),
            pending: VecDeque::new(),
            board_watermark: 0,
            mocap_watermark: 0,
            last_estimate_ns: None,
        })
    }

    // Its queues are only appended to and popped from, so they are consistent after a
    // panic: resume with them rather than rebuild, and no pending round is lost.
    stretchcap_actors::stage_hooks!(resume);
}

impl Synchronizer {
    /// A source's clock jumped (a restarted server, a reset): its fit starts over.
    fn clock_jumped(&self, source: &str) {
        self.args.stage.meters().add(&format!("clock.{source}.jumps"), 1);
        self.args.stage.emit(EventKind::Gap, 1, format!("{source} clock jumped: its fit starts over"));
    }

    /// Feeds the clock fits and the track buffer every sample that arrived by `board_by`
    /// (board) and `mocap_by` (mocap), in arrival order.
    fn advance(&mut self, board_by: u64, mocap_by: u64) {
        self.advance_board(board_by);
        self.advance_mocap(mocap_by);
    }

    /// With no round waiting (the board unplugged, for hours perhaps), mocap frames would pile
    /// up for a round to take them in: those more than [`MOCAP_BACKLOG_NS`] behind the newest
    /// are fed to the mocap fit and the track buffer now. A round arriving that far behind
    /// the mocap is not expected live; the backlog is a gauge, `sync.mocap_backlog`. A replay
    /// ([`WAIT_FOR_THE_END`]: the take's end flushes every round) never bounds it: fed at
    /// full speed in batches, the mocap runs far ahead of the slower board stage, and feeding
    /// its frames early would make the rounds' markers depend on the race, not the data.
    fn bound_mocap_backlog(&mut self) {
        if self.pending.is_empty() && !self.args.waits_for_the_end() {
            self.advance_mocap(self.mocap_watermark.saturating_sub(MOCAP_BACKLOG_NS));
        }
        self.args.stage.meters().set("sync.mocap_backlog", self.mocap_frames.len() as f64);
    }

    fn advance_board(&mut self, board_by: u64) {
        while let Some(&(epoch, device_us, host_ns)) = self.board_samples.front() {
            if host_ns > board_by {
                break;
            }
            self.board_samples.pop_front();
            if self.board_epoch != Some(epoch) {
                // A reset restarts the board's clock: the old fit no longer applies.
                self.board.reset();
                self.board_epoch = Some(epoch);
            }
            if self.board.push(device_us as f64, host_ns) {
                self.clock_jumped("board");
            }
        }
    }

    fn advance_mocap(&mut self, mocap_by: u64) {
        while self.mocap_frames.front().is_some_and(|f| f.host_time_ns.0 <= mocap_by) {
            let Some(f) = self.mocap_frames.pop_front() else { break };
            if self.mocap.push(f.transmit_time_s * 1e6, f.host_time_ns.0) {
                self.clock_jumped("mocap");
            }
            if let Some(fit) = self.mocap.fit() {
                let t = fit.host_ns(f.mocap_time_s * 1e6).round().max(0.0) as u64;
                self.tracks.push(t, f.markers.iter().map(|m| (m.track_id, [m.x_mm, m.y_mm, m.z_mm])).collect());
            }
        }
    }

    fn synced(&self, c: CellFrame) -> SyncedFrame {
        let instant = self.board.fit().map(|fit| fit.host_ns(c.device_time_us.0 as f64).round().max(0.0) as u64);
        let mocap_ready = self.mocap.fit().is_some();
        let (t, quality, markers) = match instant {
            None => (c.host_time_ns.0, SyncQuality::Unconverged, vec![]),
            Some(t) => {
                let sample = if mocap_ready { self.tracks.sample(t) } else { None };
                let markers: Vec<SyncedMarker> = sample
                    .as_ref()
                    .map(|s| {
                        s.markers
                            .iter()
                            .map(|&(id, p)| SyncedMarker { track_id: id, x_mm: p[0], y_mm: p[1], z_mm: p[2] })
                            .collect()
                    })
                    .unwrap_or_default();
                let quality = if !c.complete {
                    SyncQuality::IncompleteRound
                } else if !self.args.expect_mocap || sample.as_ref().is_some_and(|s| s.one_sided == 0) {
                    SyncQuality::Good
                } else if !mocap_ready {
                    SyncQuality::Unconverged
                } else {
                    SyncQuality::Partial
                };
                (t, quality, markers)
            }
        };
        SyncedFrame { round_seq: c.round_seq, host_time_ns: HostTimeNs(t), quality, cells_pf: c.cells_pf, markers }
    }

    async fn try_emit(&mut self, flush: bool) {
        let mut out = Vec::new();
        let mut estimates = Vec::new();
        while let Some(arrival) = self.pending.front().map(|c| c.host_time_ns.0) {
            let mocap_by = arrival.saturating_add(self.args.margin_ns);
            let ready = flush
                || !self.args.expect_mocap
                || self.mocap_watermark > mocap_by
                || self.board_watermark >= arrival.saturating_add(self.args.wait_ns);
            if !ready {
                break;
            }
            let Some(c) = self.pending.pop_front() else { break };
            // The same cutoff however the round became ready, so the result depends on the
            // data alone.
            self.advance(arrival, mocap_by);
            if self.last_estimate_ns.is_none_or(|t| arrival >= t + 1_000_000_000) {
                self.last_estimate_ns = Some(arrival);
                estimates.extend(self.estimates(arrival));
            }
            out.push(self.synced(c));
        }
        if !out.is_empty() {
            let meters = self.args.stage.meters();
            meters.add("sync.frames", out.len() as u64);
            meters.add("sync.good", out.iter().filter(|f| f.quality == SyncQuality::Good).count() as u64);
            fan_out(&self.args.out.synced, out).await;
        }
        if !estimates.is_empty() {
            for e in &estimates {
                self.args.stage.meters().set(&format!("clock.{}.offset_ms", e.source), e.offset_ns * 1e-6);
                self.args.stage.meters().set(&format!("clock.{}.drift_ppm", e.source), e.drift_ppm);
            }
            let _ = self.args.out.clocks.send(Rows(estimates)).await;
        }
    }

    fn estimates(&self, now_ns: u64) -> Vec<ClockEstimate> {
        let mut rows = Vec::new();
        for (source, est, epoch) in [("board", &self.board, self.board_epoch.unwrap_or(0)), ("mocap", &self.mocap, 0)] {
            if let Some(fit) = est.fit() {
                // The device reading at `now`: the fit inverted.
                let device_us =
                    fit.anchor_device_us + (now_ns as f64 - fit.anchor_host_ns) / (1e3 * (1.0 + fit.drift_ppm * 1e-6));
                rows.push(ClockEstimate {
                    host_time_ns: HostTimeNs(now_ns),
                    source: source.into(),
                    epoch,
                    device_time_us: device_us,
                    offset_ns: fit.offset_ns(device_us),
                    drift_ppm: fit.drift_ppm,
                    windows: fit.windows as u32,
                });
            }
        }
        rows
    }
}

impl Message<Rows<BoardReading>> for Synchronizer {
    type Reply = ();

    async fn handle(&mut self, rows: Rows<BoardReading>, _: &mut Context<Self, ()>) {
        for r in &rows.0 {
            self.board_samples.push_back((r.board_epoch, r.device_time_us.0, r.host_time_ns.0));
            self.board_watermark = self.board_watermark.max(r.host_time_ns.0);
        }
        self.try_emit(false).await;
    }
}

impl Message<Rows<MocapFrame>> for Synchronizer {
    type Reply = ();

    async fn handle(&mut self, rows: Rows<MocapFrame>, _: &mut Context<Self, ()>) {
        for f in rows.0 {
            self.mocap_watermark = self.mocap_watermark.max(f.host_time_ns.0);
            self.mocap_frames.push_back(f);
        }
        self.try_emit(false).await;
        self.bound_mocap_backlog();
    }
}

impl Message<Rows<CellFrame>> for Synchronizer {
    type Reply = ();

    async fn handle(&mut self, rows: Rows<CellFrame>, _: &mut Context<Self, ()>) {
        for c in rows.0 {
            self.board_watermark = self.board_watermark.max(c.host_time_ns.0);
            self.pending.push_back(c);
        }
        self.try_emit(false).await;
    }
}

impl Message<Drain> for Synchronizer {
    type Reply = ();

    async fn handle(&mut self, _: Drain, _: &mut Context<Self, ()>) {
        self.try_emit(true).await;
        if let Some(w) = &self.args.warm {
            w.save(SavedClocks { board: self.board.clone(), mocap: self.mocap.clone(), board_epoch: self.board_epoch });
        }
    }
}

/// A fault fixture: makes the synchronizer panic once while handling it (tests check that
/// it resumes and loses nothing).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InjectPanic;

impl Message<InjectPanic> for Synchronizer {
    type Reply = ();

    #[allow(clippy::panic)] // the fixture's whole point
    async fn handle(&mut self, _: InjectPanic, _: &mut Context<Self, ()>) {
        panic!("injected fault");
    }
}
