//! The acquisition graph: board stage, mocap-ingest stage and synchronizer (and, if asked,
//! the online labeler) with a recorder for every stream they make, wired through typed
//! edges. Live sources (serial port, NatNet
//! client) and replay sources feed the same inputs.

use std::sync::Arc;

use kameo::actor::ActorRef;
use stretchcap_label::online::OnlineParams;
use stretchcap_label::{Corrections, LabelParams, MarkerModel};
use stretchcap_protocol::natnet::{self, NatNetVersion};
use stretchcap_schemas::streams::{
    BaselineCorrection, BoardReading, CellFrame, ClockEstimate, LabelAssignment, LabeledFrame, MocapFrame,
    ModelPrediction, RawDatagram, RawSerialChunk, ReconstructedMesh, ReconstructionLatency, SyncedFrame,
};
use stretchcap_schemas::{StreamRecord, board_stream};
use stretchcap_sensor::physics::{Ne555, plate_capacitance_pf};
use stretchcap_sensor::{Layout, Readout};
use stretchcap_sessions::Session;

use crate::board::{BoardOutputs, BoardStage, BoardStageArgs, PortEvent, SerialBytes};
use crate::labeler::{LabelerArgs, LabelerOutputs, LabelerStage};
use crate::mocap::{Datagram, MocapOutputs, MocapStage, MocapStageArgs, ServerAnnounced};
use crate::reconstructor::{
    ReconstructionModel, ReconstructorArgs, ReconstructorOutputs, ReconstructorStage, RezeroHandle,
};
use crate::synchronizer::{SyncOutputs, Synchronizer, SynchronizerArgs, WAIT_FOR_THE_END, WarmClocks};
use stretchcap_actors::{Drain, Edge, Rows, Spawner, own_threads_available};

/// What the graph needs to know about the sensor and the mocap.
#[derive(Clone, Debug)]
pub struct GraphSpec {
    /// The layout's readout.
    pub readout: Readout,
    /// The board's NE555 resistors.
    pub ne555: Ne555,
    /// Each cell's rest capacitance, pF (for the area-ratio column).
    pub rest_pf: Vec<f64>,
    /// Whether a mocap feeds the graph.
    pub mocap: bool,
    /// The NatNet version until the server announces one.
    pub natnet: NatNetVersion,
    /// The mocap's host-tick frequency until the server announces one, Hz.
    pub clock_frequency: u64,
    /// How long the board may run past a round before it is emitted without a stalled
    /// mocap, ns ([`WAIT_FOR_THE_END`] in a replay, whose end flushes everything).
    pub sync_wait_ns: u64,
    /// How far the mocap's arrivals must pass a round's arrival before it is emitted, ns.
    pub sync_margin_ns: u64,
    /// Whether to record the raw streams (not when they are in the session already).
    pub record_raw: bool,
    /// Label the mocap's tracks online, and every synchronized round with them.
    pub labeler: Option<OnlineLabeling>,
    /// Reconstruct every cell frame into a dense mesh.
    pub reconstruction: Option<LiveReconstruction>,
    /// Clock fits carried from session to session (the capture service).
    pub warm_clocks: Option<WarmClocks>,
    /// The rig's boards after the first (a lab with several sensors on one subject): each
    /// gets a board stage (`board.N`), a synchronizer (`synchronizer.N`) fed by the one
    /// mocap, and streams of its own (`KIND.boardN`, [`stretchcap_schemas::board_stream`]),
    /// N counted from 0 for the first board. The labeler and the reconstructor follow the
    /// first board.
    pub more_boards: Vec<BoardSpec>,
}

/// One board of a rig: what its stage needs to know of its sensor.
#[derive(Clone, Debug)]
pub struct BoardSpec {
    /// The layout's readout.
    pub readout: Readout,
    /// The board's NE555 resistors.
    pub ne555: Ne555,
    /// Each cell's rest capacitance, pF (for the area-ratio column).
    pub rest_pf: Vec<f64>,
}

impl BoardSpec {
    /// The board of a recorded or simulated take of `layout` (ε_r and dielectric thickness
    /// give the rest capacitances).
    pub fn of_layout(layout: &Layout, ne555: Ne555, epsilon_r: f64, dielectric_mm: f64) -> BoardSpec {
        BoardSpec {
            readout: Readout::for_layout(layout),
            ne555,
            rest_pf: layout.cells.iter().map(|c| plate_capacitance_pf(c.area_mm2, epsilon_r, dielectric_mm)).collect(),
        }
    }
}

/// The live reconstructor of a graph.
#[derive(Clone, Debug)]
pub struct LiveReconstruction {
    /// Sensor and model.
    pub model: ReconstructionModel,
    /// Rounds arrive now (latency from their arrival), not from a replay.
    pub live: bool,
    /// Further receivers of its rows (besides the recorders), e.g. a viewer.
    pub watchers: ReconstructorOutputs,
    /// Further receivers of the board's cell frames, e.g. a viewer.
    pub cell_watchers: Vec<Edge<Rows<CellFrame>>>,
    /// Further receivers of the online labeler's rounds (with mocap), e.g. a viewer.
    pub labeled_watchers: Vec<Edge<Rows<LabeledFrame>>>,
    /// Where re-zero requests reach the reconstructor once the graph runs.
    pub rezero: RezeroHandle,
    /// Run the live path on its own thread under real-time scheduling at this priority
    /// ([`ReconstructorArgs::realtime`]); `None` on the shared workers.
    pub realtime: Option<u8>,
}

/// The online labeler of a live graph.
#[derive(Clone, Debug)]
pub struct OnlineLabeling {
    /// The sensor.
    pub model: MarkerModel,
    /// The labeler's rules.
    pub params: LabelParams,
    /// How long it watches new tracks.
    pub online: OnlineParams,
    /// Fill missing markers of a round from the proxy.
    pub fill: bool,
}

impl GraphSpec {
    /// The graph for a recorded or simulated take of `layout` (ε_r and dielectric thickness
    /// give the rest capacitances), as `replay` runs it: a mocap, raw streams recorded,
    /// never giving up on a stalled mocap (the take's end flushes every round).
    pub fn replay(
        layout: &Layout,
        ne555: Ne555,
        epsilon_r: f64,
        dielectric_mm: f64,
        natnet: NatNetVersion,
    ) -> GraphSpec {
        let board = BoardSpec::of_layout(layout, ne555, epsilon_r, dielectric_mm);
        GraphSpec {
            readout: board.readout,
            ne555: board.ne555,
            rest_pf: board.rest_pf,
            mocap: true,
            natnet,
            clock_frequency: natnet::DEFAULT_CLOCK_FREQUENCY_HZ,
            sync_wait_ns: WAIT_FOR_THE_END,
            sync_margin_ns: 100_000_000,
            record_raw: true,
            labeler: None,
            reconstruction: None,
            warm_clocks: None,
            more_boards: Vec::new(),
        }
    }
}

/// Spawns stage `name` on a thread of its own if it runs under real-time scheduling, else
/// on the shared workers.
async fn supervise_live<A>(spawner: &Spawner, name: &str, args: A::Args, realtime: Option<u8>) -> ActorRef<A>
where
    A: kameo::Actor + kameo::message::Message<Drain, Reply = ()>,
    A::Args: Clone + Sync,
{
    match realtime {
        Some(_) => spawner.supervise_in_thread::<A>(name, args).await,
        None => spawner.supervise::<A>(name, args).await,
    }
}

/// The running graph.
pub struct AcquisitionGraph {
    spawner: Spawner,
    /// The board stages, the first board's first.
    boards: Vec<ActorRef<BoardStage>>,
    mocap: Option<ActorRef<MocapStage>>,
}

/// A further board's synchronizer (board `board`, from 1), recording its own
/// `synced_frames` and `clock_estimates`.
async fn spawn_more_synchronizer(
    spawner: &Spawner,
    session: &Arc<Session>,
    spec: &GraphSpec,
    board: usize,
) -> ActorRef<Synchronizer> {
    let name = format!("synchronizer.{board}");
    let synced = spawner.named_recorder::<SyncedFrame>(session, &board_stream(SyncedFrame::STREAM, board)).await;
    let clocks = spawner.named_recorder::<ClockEstimate>(session, &board_stream(ClockEstimate::STREAM, board)).await;
    let args = SynchronizerArgs {
        stage: spawner.stage_context(&name),
        wait_ns: spec.sync_wait_ns,
        margin_ns: spec.sync_margin_ns,
        expect_mocap: spec.mocap,
        warm: None,
        out: SyncOutputs {
            synced: vec![spawner.edge(&format!("{name}->{}", synced_name(board)), "recorder", &synced)],
            clocks: spawner.edge(
                &format!("{name}->{}", board_stream(ClockEstimate::STREAM, board)),
                "recorder",
                &clocks,
            ),
        },
    };
    spawner.supervise::<Synchronizer>(&name, args).await
}

fn synced_name(board: usize) -> String {
    board_stream(SyncedFrame::STREAM, board)
}

/// A further board's stage (board `board`, from 1), recording its own `raw_serial` (if
/// asked), `board_readings` and `cell_frames`, its rounds and readings to `sync`.
async fn spawn_more_board(
    spawner: &Spawner,
    session: &Arc<Session>,
    spec: &BoardSpec,
    record_raw: bool,
    board: usize,
    sync: &ActorRef<Synchronizer>,
) -> ActorRef<BoardStage> {
    let name = format!("board.{board}");
    let raw = if record_raw {
        let stream = board_stream(RawSerialChunk::STREAM, board);
        let rec = spawner.named_recorder::<RawSerialChunk>(session, &stream).await;
        Some(spawner.edge(&format!("{name}->{stream}"), "recorder", &rec))
    } else {
        None
    };
    let readings_stream = board_stream(BoardReading::STREAM, board);
    let cells_stream = board_stream(CellFrame::STREAM, board);
    let readings = spawner.named_recorder::<BoardReading>(session, &readings_stream).await;
    let cells = spawner.named_recorder::<CellFrame>(session, &cells_stream).await;
    let sync_name = format!("synchronizer.{board}");
    let args = BoardStageArgs {
        stage: spawner.stage_context(&name),
        readout: spec.readout.clone(),
        ne555: spec.ne555,
        rest_pf: spec.rest_pf.clone(),
        out: BoardOutputs {
            raw,
            readings: vec![
                spawner.edge(&format!("{name}->{readings_stream}"), "recorder", &readings),
                spawner.edge(&format!("{name}->{sync_name}.clock"), "synchronizer", sync),
            ],
            cells: vec![
                spawner.edge(&format!("{name}->{cells_stream}"), "recorder", &cells),
                spawner.edge(&format!("{name}->{sync_name}"), "synchronizer", sync),
            ],
        },
        realtime: None,
    };
    spawner.supervise::<BoardStage>(&name, args).await
}

impl AcquisitionGraph {
    /// Spawns the graph under `spawner`, recording into `session`.
    pub async fn spawn(spawner: Spawner, session: &Arc<Session>, spec: GraphSpec) -> AcquisitionGraph {
        spawner.record_events(session).await;
        // The live path's stages get real-time threads of their own where a thread of
        // their own can be had; raised on a shared thread, the priority would be everyone's.
        let realtime = spec.reconstruction.as_ref().and_then(|r| r.realtime).filter(|_| own_threads_available());
        let labeler = match &spec.labeler {
            Some(l) => {
                let assignments = spawner.recorder::<LabelAssignment>(session).await;
                let frames = spawner.recorder::<LabeledFrame>(session).await;
                let args = LabelerArgs {
                    stage: spawner.stage_context("labeler"),
                    model: l.model.clone(),
                    params: l.params,
                    corrections: Corrections::default(),
                    fill: l.fill,
                    out: LabelerOutputs {
                        assignments: spawner.edge("labeler->label_assignments", "recorder", &assignments),
                        frames: spawner.edge("labeler->labeled_frames", "recorder", &frames),
                        watchers: spec.reconstruction.iter().flat_map(|r| r.labeled_watchers.iter().cloned()).collect(),
                    },
                    online: Some(l.online),
                };
                Some(spawner.supervise::<LabelerStage>("labeler", args).await)
            }
            None => None,
        };
        let synced = spawner.recorder::<SyncedFrame>(session).await;
        let clocks = spawner.recorder::<ClockEstimate>(session).await;
        let sync = spawner
            .supervise::<Synchronizer>(
                "synchronizer",
                SynchronizerArgs {
                    stage: spawner.stage_context("synchronizer"),
                    wait_ns: spec.sync_wait_ns,
                    margin_ns: spec.sync_margin_ns,
                    expect_mocap: spec.mocap,
                    warm: spec.warm_clocks.clone(),
                    out: SyncOutputs {
                        synced: std::iter::once(spawner.edge("synchronizer->synced_frames", "recorder", &synced))
                            .chain(labeler.iter().map(|l| spawner.edge("synchronizer->labeler", "labeler", l)))
                            .collect(),
                        clocks: spawner.edge("synchronizer->clock_estimates", "recorder", &clocks),
                    },
                },
            )
            .await;
        let mut more_syncs = Vec::new();
        for board in 1..=spec.more_boards.len() {
            more_syncs.push(spawn_more_synchronizer(&spawner, session, &spec, board).await);
        }
        let mocap = if spec.mocap {
            let raw = if spec.record_raw {
                let rec = spawner.recorder::<RawDatagram>(session).await;
                Some(spawner.edge("mocap-ingest->raw_natnet", "recorder", &rec))
            } else {
                None
            };
            let frames = spawner.recorder::<MocapFrame>(session).await;
            Some(
                spawner
                    .supervise::<MocapStage>(
                        "mocap-ingest",
                        MocapStageArgs {
                            stage: spawner.stage_context("mocap-ingest"),
                            version: spec.natnet,
                            clock_frequency: spec.clock_frequency,
                            out: MocapOutputs {
                                raw,
                                frames: [
                                    spawner.edge("mocap-ingest->mocap_frames", "recorder", &frames),
                                    spawner.edge("mocap-ingest->synchronizer", "synchronizer", &sync),
                                ]
                                .into_iter()
                                .chain(labeler.iter().map(|l| spawner.edge("mocap-ingest->labeler", "labeler", l)))
                                .chain(more_syncs.iter().enumerate().map(|(i, s)| {
                                    spawner.edge(&format!("mocap-ingest->synchronizer.{}", i + 1), "synchronizer", s)
                                }))
                                .collect(),
                            },
                        },
                    )
                    .await,
            )
        } else {
            None
        };
        let raw = if spec.record_raw {
            let rec = spawner.recorder::<RawSerialChunk>(session).await;
            Some(spawner.edge("board->raw_serial", "recorder", &rec))
        } else {
            None
        };
        let reconstructor = match &spec.reconstruction {
            Some(r) => {
                let predictions = spawner.recorder::<ModelPrediction>(session).await;
                let meshes = spawner.recorder::<ReconstructedMesh>(session).await;
                let latency = spawner.recorder::<ReconstructionLatency>(session).await;
                let corrections = spawner.recorder::<BaselineCorrection>(session).await;
                let mut out = ReconstructorOutputs {
                    predictions: vec![spawner.edge("reconstructor->model_predictions", "recorder", &predictions)],
                    meshes: vec![spawner.edge("reconstructor->reconstructed_meshes", "recorder", &meshes)],
                    latency: vec![spawner.edge("reconstructor->reconstruction_latency", "recorder", &latency)],
                    corrections: vec![spawner.edge("reconstructor->baseline_corrections", "recorder", &corrections)],
                };
                out.predictions.extend(r.watchers.predictions.iter().cloned());
                out.meshes.extend(r.watchers.meshes.iter().cloned());
                out.latency.extend(r.watchers.latency.iter().cloned());
                out.corrections.extend(r.watchers.corrections.iter().cloned());
                let args = ReconstructorArgs {
                    stage: spawner.stage_context("reconstructor"),
                    model: r.model.clone(),
                    live: r.live,
                    out,
                    realtime,
                    // A live path with real-time threads of its own also keeps them warm.
                    warm: realtime.is_some(),
                };
                let stage = supervise_live::<ReconstructorStage>(&spawner, "reconstructor", args, realtime).await;
                r.rezero.connect(stage.clone(), r.model.baseline.window_s);
                Some(stage)
            }
            None => None,
        };
        let readings = spawner.recorder::<BoardReading>(session).await;
        let cells = spawner.recorder::<CellFrame>(session).await;
        let board_args = BoardStageArgs {
            stage: spawner.stage_context("board"),
            readout: spec.readout,
            ne555: spec.ne555,
            rest_pf: spec.rest_pf,
            out: BoardOutputs {
                raw,
                readings: vec![
                    spawner.edge("board->board_readings", "recorder", &readings),
                    spawner.edge("board->synchronizer.clock", "synchronizer", &sync),
                ],
                // The live path first: the board sends to its edges in turn, so a
                // recorder busy opening its files does not hold a round back from
                // the reconstructor (it did: the first second of a take queued rounds
                // for up to 20 ms).
                cells: reconstructor
                    .iter()
                    .map(|r| spawner.edge("board->reconstructor", "reconstructor", r))
                    .chain([
                        spawner.edge("board->cell_frames", "recorder", &cells),
                        spawner.edge("board->synchronizer", "synchronizer", &sync),
                    ])
                    .chain(spec.reconstruction.iter().flat_map(|r| r.cell_watchers.iter().cloned()))
                    .collect(),
            },
            realtime,
        };
        // A live reconstructor's rounds come from the board stage: it takes a core when bytes
        // come as the reconstructor does, or a round waits for a worker behind a recorder.
        let mut boards = vec![supervise_live::<BoardStage>(&spawner, "board", board_args, realtime).await];
        for (i, (more, sync)) in spec.more_boards.iter().zip(&more_syncs).enumerate() {
            boards.push(spawn_more_board(&spawner, session, more, spec.record_raw, i + 1, sync).await);
        }
        AcquisitionGraph { spawner, boards, mocap }
    }

    /// The spawner (for events and stage status).
    pub fn spawner(&self) -> &Spawner {
        &self.spawner
    }

    /// Where the (first) board's bytes go.
    pub fn serial_input(&self) -> Edge<SerialBytes> {
        self.spawner.edge("source->board", "board", &self.boards[0])
    }

    /// Where batches of the (first) board's reads go (a replay: one message for many reads).
    pub fn serial_batch_input(&self) -> Edge<Rows<SerialBytes>> {
        self.spawner.edge("source->board", "board", &self.boards[0])
    }

    /// Where batches of each board's reads go, the first board's first.
    pub fn serial_batch_inputs(&self) -> Vec<Edge<Rows<SerialBytes>>> {
        let name = |i: usize| if i == 0 { "source->board".to_string() } else { format!("source->board.{i}") };
        self.boards.iter().enumerate().map(|(i, b)| self.spawner.edge(&name(i), "board", b)).collect()
    }

    /// Where the (first) board's serial port's state changes go.
    pub fn port_events(&self) -> Edge<PortEvent> {
        self.spawner.edge("source->board.port", "board", &self.boards[0])
    }

    /// Where the mocap's datagrams go, if the graph has a mocap.
    pub fn datagram_input(&self) -> Option<Edge<Datagram>> {
        self.mocap.as_ref().map(|m| self.spawner.edge("source->mocap-ingest", "mocap-ingest", m))
    }

    /// Where batches of the mocap's datagrams go, if the graph has a mocap.
    pub fn datagram_batch_input(&self) -> Option<Edge<Rows<Datagram>>> {
        self.mocap.as_ref().map(|m| self.spawner.edge("source->mocap-ingest", "mocap-ingest", m))
    }

    /// Where the mocap server's announcement goes, if the graph has a mocap.
    pub fn server_input(&self) -> Option<Edge<ServerAnnounced>> {
        self.mocap.as_ref().map(|m| self.spawner.edge("source->mocap-ingest.server", "mocap-ingest", m))
    }

    /// Drains every stage and recorder; returns the final status for the manifest.
    pub async fn shutdown(self) -> serde_json::Value {
        self.spawner.shutdown().await
    }
}
