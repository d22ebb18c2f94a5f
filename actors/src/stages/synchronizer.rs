//! The synchronizer: board rounds and mocap frames onto the host clock, and the mocap's
//! tracks sampled at each round's instant.
//!
//! Each source's clock is fitted continuously to the lower envelope of its (device time,
//! arrival) pairs: the board's from every reading, the mocap's from each frame's transmit
//! time (its delay to the host is only the network's). A round's instant is the midpoint of
//! its readings on the board clock (see `stretchcap_acquire::RoundAssembler`); a round is
//! emitted once the mocap has frames past that instant, or once the mocap is `wait` behind
//! (then with the markers it has, flagged). Fits are recorded as `clock_estimates`.

use std::collections::VecDeque;
use std::ops::ControlFlow;

use kameo::actor::{Actor, ActorRef, WeakActorRef};
use kameo::error::{ActorStopReason, PanicError};
use kameo::message::{Context, Message};
use stretchcap_acquire::{ClockEstimator, TrackBuffer};
use stretchcap_schemas::HostTimeNs;
use stretchcap_schemas::streams::{
    BoardReading, CellFrame, ClockEstimate, MocapFrame, SyncQuality, SyncedFrame, SyncedMarker,
};

use crate::{Drain, Edge, Rows, StageContext, restart_in_place};

/// Where the synchronizer sends what it makes.
#[derive(Clone, Debug)]
pub struct SyncOutputs {
    /// Synchronized frames, to every listed edge.
    pub synced: Vec<Edge<Rows<SyncedFrame>>>,
    /// Clock estimates.
    pub clocks: Edge<Rows<ClockEstimate>>,
}

/// The synchronizer's arguments.
#[derive(Clone, Debug)]
pub struct SynchronizerArgs {
    /// Its context.
    pub stage: StageContext,
    /// How long a round waits for the mocap to pass its instant, ns.
    pub wait_ns: u64,
    /// Whether there is a mocap at all (a live session without one emits at once).
    pub expect_mocap: bool,
    /// Outputs.
    pub out: SyncOutputs,
}

/// The synchronizer.
pub struct Synchronizer {
    args: SynchronizerArgs,
    board: ClockEstimator,
    mocap: ClockEstimator,
    board_epoch: Option<u32>,
    tracks: TrackBuffer,
    pending: VecDeque<CellFrame>,
    newest_arrival_ns: u64,
    last_estimate_ns: u64,
}

impl Actor for Synchronizer {
    type Args = SynchronizerArgs;
    type Error = kameo::error::Infallible;

    async fn on_start(args: Self::Args, _: ActorRef<Self>) -> Result<Self, Self::Error> {
        args.stage.begin_epoch();
        Ok(Synchronizer {
            args,
            board: ClockEstimator::new(1.0, 30, 3),
            mocap: ClockEstimator::new(1.0, 30, 3),
            board_epoch: None,
            tracks: TrackBuffer::new(10_000_000_000, 30_000_000),
            pending: VecDeque::new(),
            newest_arrival_ns: 0,
            last_estimate_ns: 0,
        })
    }

    async fn on_panic(
        &mut self,
        actor_ref: WeakActorRef<Self>,
        err: PanicError,
    ) -> Result<ControlFlow<ActorStopReason>, Self::Error> {
        let args = self.args.clone();
        let stage = self.args.stage.clone();
        restart_in_place(self, args, &stage, actor_ref, err).await
    }

    async fn on_stop(&mut self, _: WeakActorRef<Self>, reason: ActorStopReason) -> Result<(), Self::Error> {
        self.args.stage.note_stop(&reason);
        Ok(())
    }
}

impl Synchronizer {
    fn round_instant(&self, c: &CellFrame) -> Option<u64> {
        let fit = self.board.fit()?;
        Some(fit.host_ns(c.device_time_us.0 as f64).round().max(0.0) as u64)
    }

    async fn try_emit(&mut self, flush: bool) {
        let mut out = Vec::new();
        while let Some(c) = self.pending.front() {
            let instant = self.round_instant(c);
            let mocap_ready = self.mocap.fit().is_some();
            let newest = self.tracks.newest_ns();
            let passed = matches!((instant, newest), (Some(t), Some(n)) if n > t);
            let waited = c.host_time_ns.0 + self.args.wait_ns <= self.newest_arrival_ns;
            if !(flush || passed || waited || (!self.args.expect_mocap && instant.is_some())) {
                break;
            }
            let Some(c) = self.pending.pop_front() else { break };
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
                    } else if !mocap_ready && self.args.expect_mocap {
                        SyncQuality::Unconverged
                    } else if sample.as_ref().is_some_and(|s| s.one_sided == 0) || !self.args.expect_mocap {
                        SyncQuality::Good
                    } else {
                        SyncQuality::Partial
                    };
                    (t, quality, markers)
                }
            };
            out.push(SyncedFrame {
                round_seq: c.round_seq,
                host_time_ns: HostTimeNs(t),
                quality,
                cells_pf: c.cells_pf,
                markers,
            });
        }
        if !out.is_empty() {
            for e in &self.args.out.synced {
                let _ = e.send(Rows(out.clone())).await;
            }
        }
    }

    async fn record_estimates(&mut self, now_ns: u64) {
        if now_ns < self.last_estimate_ns + 1_000_000_000 {
            return;
        }
        self.last_estimate_ns = now_ns;
        let mut rows = Vec::new();
        for (source, est, epoch) in [("board", &self.board, self.board_epoch.unwrap_or(0)), ("mocap", &self.mocap, 0)] {
            if let Some(fit) = est.fit() {
                // The device reading at `now`: invert the fit near its anchor.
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
        if !rows.is_empty() {
            let _ = self.args.out.clocks.send(Rows(rows)).await;
        }
    }
}

impl Message<Rows<BoardReading>> for Synchronizer {
    type Reply = ();

    async fn handle(&mut self, rows: Rows<BoardReading>, _: &mut Context<Self, ()>) {
        for r in &rows.0 {
            if self.board_epoch != Some(r.board_epoch) {
                // A reset restarts the board's clock: the old fit no longer applies.
                self.board.reset();
                self.board_epoch = Some(r.board_epoch);
            }
            self.board.push(r.device_time_us.0 as f64, r.host_time_ns.0);
            self.newest_arrival_ns = self.newest_arrival_ns.max(r.host_time_ns.0);
        }
        if let Some(last) = rows.0.last() {
            self.record_estimates(last.host_time_ns.0).await;
        }
        self.try_emit(false).await;
    }
}

impl Message<Rows<MocapFrame>> for Synchronizer {
    type Reply = ();

    async fn handle(&mut self, rows: Rows<MocapFrame>, _: &mut Context<Self, ()>) {
        for f in rows.0 {
            self.mocap.push(f.transmit_time_s * 1e6, f.host_time_ns.0);
            self.newest_arrival_ns = self.newest_arrival_ns.max(f.host_time_ns.0);
            if let Some(fit) = self.mocap.fit() {
                let t = fit.host_ns(f.mocap_time_s * 1e6).round().max(0.0) as u64;
                self.tracks.push(t, f.markers.iter().map(|m| (m.track_id, [m.x_mm, m.y_mm, m.z_mm])).collect());
            }
        }
        self.try_emit(false).await;
    }
}

impl Message<Rows<CellFrame>> for Synchronizer {
    type Reply = ();

    async fn handle(&mut self, rows: Rows<CellFrame>, _: &mut Context<Self, ()>) {
        for c in rows.0 {
            self.newest_arrival_ns = self.newest_arrival_ns.max(c.host_time_ns.0);
            self.pending.push_back(c);
        }
        self.try_emit(false).await;
    }
}

impl Message<Drain> for Synchronizer {
    type Reply = ();

    async fn handle(&mut self, _: Drain, _: &mut Context<Self, ()>) {
        self.try_emit(true).await;
    }
}
