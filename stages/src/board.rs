//! The board stage: raw serial bytes in; raw chunks, per-reading rows and per-round cell
//! frames out. It decodes the wire protocol (CRC-checked, resynchronizing after garbage),
//! counts every rejected byte run, recognises board resets as new epochs, and records gaps.

use kameo::actor::{Actor, ActorRef};
use kameo::message::{Context, Message};
use stretchcap_acquire::{RoundAssembler, RoundOutput};
use stretchcap_protocol::board::{BoardDecoder, Decoded};
use stretchcap_schemas::HostTimeNs;
use stretchcap_schemas::streams::{BoardReading, CellFrame, EventKind, RawSerialChunk};
use stretchcap_sensor::Readout;
use stretchcap_sensor::physics::Ne555;

use stretchcap_actors::{Drain, Edge, Rows, StageContext, fan_out};

/// Bytes read from the board's port (or replayed from `raw_serial`).
#[derive(Clone, Debug, PartialEq)]
pub struct SerialBytes {
    /// When they were read.
    pub host_time_ns: HostTimeNs,
    /// The bytes.
    pub bytes: Vec<u8>,
}

/// The port's state changed (sent by the serial source).
#[derive(Clone, Debug, PartialEq)]
pub enum PortEvent {
    /// The port is open.
    Opened {
        /// When.
        host_time_ns: HostTimeNs,
        /// How long it was closed, if it was open before.
        after_gap_ns: Option<u64>,
        /// Bytes that waited in the port when it was first opened, sent before the take
        /// and discarded unread.
        discarded_bytes: u64,
    },
    /// The port closed or failed.
    Lost {
        /// When.
        host_time_ns: HostTimeNs,
        /// Why.
        reason: String,
    },
}

/// Where the board stage sends what it makes.
#[derive(Clone, Debug)]
pub struct BoardOutputs {
    /// The raw chunks, as read (`raw_serial`); `None` when they are recorded already
    /// (deriving a simulated session's streams).
    pub raw: Option<Edge<Rows<RawSerialChunk>>>,
    /// Per-reading rows (`board_readings`), to every listed edge (the recorder, and the
    /// synchronizer, which fits the board's clock to them).
    pub readings: Vec<Edge<Rows<BoardReading>>>,
    /// Each finished round, to every listed edge (the recorder, the synchronizer).
    pub cells: Vec<Edge<Rows<CellFrame>>>,
}

/// The board stage's arguments (also its state after a restart).
#[derive(Clone, Debug)]
pub struct BoardStageArgs {
    /// Its context (epochs, events).
    pub stage: StageContext,
    /// The layout's readout.
    pub readout: Readout,
    /// The board's NE555 resistors.
    pub ne555: Ne555,
    /// Each cell's rest capacitance, pF.
    pub rest_pf: Vec<f64>,
    /// Outputs.
    pub out: BoardOutputs,
    /// The stage's own thread under `SCHED_FIFO` at this priority, when a live reconstructor
    /// waits for its rounds (spawn it with `Spawner::supervise_in_thread`); a refusal is
    /// recorded as an error event. `None`: the shared workers.
    pub realtime: Option<u8>,
}

/// The board stage.
pub struct BoardStage {
    args: BoardStageArgs,
    decoder: BoardDecoder,
    rounds: RoundAssembler,
    seq: u64,
    rejected_reported: u64,
}

impl Actor for BoardStage {
    type Args = BoardStageArgs;
    type Error = stretchcap_sensor::SolveError;

    async fn on_start(args: Self::Args, _: ActorRef<Self>) -> Result<Self, Self::Error> {
        args.stage.begin_epoch();
        let rounds = RoundAssembler::new(&args.readout, args.ne555, args.rest_pf.clone())?;
        if let Some(Err(e)) = args.realtime.map(stretchcap_actors::make_current_thread_realtime) {
            args.stage.emit(EventKind::Error, 1, format!("the board stage runs at normal priority: {e}"));
        }
        Ok(BoardStage { args, decoder: BoardDecoder::default(), rounds, seq: 0, rejected_reported: 0 })
    }

    stretchcap_actors::stage_hooks!(rebuild);
}

impl BoardStage {
    async fn emit_cells(&self, frames: Vec<CellFrame>) {
        if frames.is_empty() {
            return;
        }
        self.args.stage.meters().add("board.rounds", frames.len() as u64);
        fan_out(&self.args.out.cells, frames).await;
    }

    /// Sends `readings` and the rounds among `outputs`, and records the rest as events.
    async fn handle_outputs(&mut self, mut readings: Vec<BoardReading>, outputs: Vec<RoundOutput>) {
        let mut cells = Vec::new();
        for o in outputs {
            match o {
                RoundOutput::Readings(r) => readings.extend(r),
                RoundOutput::Cells(c) => cells.push(c),
                RoundOutput::Boot { epoch } => {
                    if epoch > 0 {
                        self.args.stage.emit(
                            EventKind::Restart,
                            u64::from(epoch),
                            format!("board reset: epoch {epoch}"),
                        );
                    }
                }
                RoundOutput::Gap { rounds, steps } => {
                    self.args.stage.emit(
                        EventKind::Gap,
                        rounds.max(steps),
                        format!("{rounds} rounds, {steps} steps missing"),
                    );
                }
                RoundOutput::Mismatch(m) => {
                    self.args.stage.emit(EventKind::Error, 1, format!("frame does not fit the layout: {m}"))
                }
            }
        }
        fan_out(&self.args.out.readings, readings).await;
        self.emit_cells(cells).await;
    }
}

impl Message<SerialBytes> for BoardStage {
    type Reply = ();

    async fn handle(&mut self, msg: SerialBytes, _: &mut Context<Self, ()>) {
        self.ingest(vec![msg]).await;
    }
}

/// Many reads at once (a replay at full speed): one message to each output for the lot.
impl Message<Rows<SerialBytes>> for BoardStage {
    type Reply = ();

    async fn handle(&mut self, msg: Rows<SerialBytes>, _: &mut Context<Self, ()>) {
        self.ingest(msg.0).await;
    }
}

impl BoardStage {
    /// Decodes `reads` in order and sends what they make, one batch per output.
    async fn ingest(&mut self, reads: Vec<SerialBytes>) {
        let mut raw = Vec::with_capacity(reads.len());
        let (mut readings, mut outputs) = (Vec::new(), Vec::new());
        for read in reads {
            let (rounds, host_ns) = (&mut self.rounds, read.host_time_ns.0);
            self.decoder.push_each(&read.bytes, |d| {
                if let Decoded::Frame(f) = d {
                    rounds.push_into(&f, host_ns, &mut readings, &mut outputs);
                }
            });
            raw.push(RawSerialChunk { host_time_ns: read.host_time_ns, seq: self.seq, bytes: read.bytes });
            self.seq += 1;
        }
        if let Some(edge) = &self.args.out.raw {
            let _ = edge.send(Rows(raw)).await;
        }
        let rejected = self.decoder.stats().rejected;
        if rejected > self.rejected_reported {
            let bytes = self.decoder.stats().rejected_bytes;
            self.args.stage.emit(
                EventKind::Drop,
                rejected - self.rejected_reported,
                format!("rejected byte runs (CRC or framing); {bytes} bytes so far"),
            );
            self.rejected_reported = rejected;
        }
        self.handle_outputs(readings, outputs).await;
    }
}

impl Message<PortEvent> for BoardStage {
    type Reply = ();

    async fn handle(&mut self, msg: PortEvent, _: &mut Context<Self, ()>) {
        match msg {
            PortEvent::Opened { after_gap_ns, discarded_bytes, .. } => {
                if let Some(gap) = after_gap_ns {
                    self.args.stage.emit(
                        EventKind::Recovered,
                        gap,
                        format!("serial port reopened after {:.3} s", gap as f64 * 1e-9),
                    );
                }
                if discarded_bytes > 0 {
                    self.args.stage.emit(
                        EventKind::Drop,
                        discarded_bytes,
                        format!(
                            "{discarded_bytes} bytes waited in the serial port when the recording opened it: sent before the take, discarded unread"
                        ),
                    );
                }
            }
            PortEvent::Lost { reason, .. } => {
                // The partial round can no longer complete: emit what it has.
                let out = self.rounds.flush();
                self.handle_outputs(Vec::new(), out).await;
                self.args.stage.emit(EventKind::Gap, 1, format!("serial port lost: {reason}"));
            }
        }
    }
}

impl Message<Drain> for BoardStage {
    type Reply = ();

    async fn handle(&mut self, _: Drain, _: &mut Context<Self, ()>) {
        let out = self.rounds.flush();
        self.handle_outputs(Vec::new(), out).await;
    }
}
