//! The labeler stage, in one of two modes:
//!
//! * batch: a take's mocap frames (and synchronized rounds) in; asked [`LabelTake`], the
//!   labeler's assignments and labeled frames out, and its summary as the reply (a thin
//!   actor around [`crate::label_take::label_take`]);
//! * online (in the live graph): every mocap frame goes to the online labeler, each piece
//!   decided is recorded as it is decided, and every synchronized round is labeled with the
//!   labels known when it arrives.

use kameo::actor::{Actor, ActorRef};
use kameo::message::{Context, Message};
use stretchcap_label::online::{OnlineLabeler, OnlineParams};
use stretchcap_label::{Corrections, Frame, LabelError, LabelParams, Labeler, MarkerModel};
use stretchcap_schemas::streams::{EventKind, LabelAssignment, LabeledFrame, MocapFrame, SyncedFrame};
use stretchcap_schemas::{FrameIndex, HostTimeNs};

use crate::label_take::{LabelSummary, assignment_row, label_take, labeled_row};
use stretchcap_actors::heavy;
use stretchcap_actors::{Drain, Edge, Rows, StageContext};

/// Where the labeler sends what it makes.
#[derive(Clone, Debug)]
pub struct LabelerOutputs {
    /// One row per piece of track.
    pub assignments: Edge<Rows<LabelAssignment>>,
    /// One row per round (or mocap frame).
    pub frames: Edge<Rows<LabeledFrame>>,
    /// Further receivers of the rounds labeled online (e.g. a viewer).
    pub watchers: Vec<Edge<Rows<LabeledFrame>>>,
}

/// The labeler stage's arguments.
#[derive(Clone, Debug)]
pub struct LabelerArgs {
    /// Its context.
    pub stage: StageContext,
    /// The sensor.
    pub model: MarkerModel,
    /// The settings.
    pub params: LabelParams,
    /// The user's corrections.
    pub corrections: Corrections,
    /// Fill missing markers from the proxy.
    pub fill: bool,
    /// Outputs.
    pub out: LabelerOutputs,
    /// Online (frame by frame) instead of batch.
    pub online: Option<OnlineParams>,
}

/// The labeler stage.
pub struct LabelerStage {
    args: LabelerArgs,
    mode: Mode,
    mocap: Vec<MocapFrame>,
    synced: Vec<SyncedFrame>,
}

enum Mode {
    Batch(Box<Labeler>),
    Online {
        labeler: Box<OnlineLabeler>,
        /// The number and host time of every frame the labeler still holds, from its
        /// first held frame on.
        frames: std::collections::VecDeque<(FrameIndex, HostTimeNs)>,
        /// The session frame number of `frames[0]`.
        first: usize,
    },
}

impl Actor for LabelerStage {
    type Args = LabelerArgs;
    type Error = stretchcap_label::LabelError;

    async fn on_start(args: Self::Args, _: ActorRef<Self>) -> Result<Self, Self::Error> {
        args.stage.begin_epoch();
        let labeler = Labeler::new(args.model.clone(), args.params)?;
        let mode = match args.online {
            Some(p) => {
                Mode::Online { labeler: Box::new(OnlineLabeler::new(labeler, p)), frames: Default::default(), first: 0 }
            }
            None => Mode::Batch(Box::new(labeler)),
        };
        Ok(LabelerStage { args, mode, mocap: Vec::new(), synced: Vec::new() })
    }

    // Its buffers are only appended to: resume with them.
    stretchcap_actors::stage_hooks!(resume);
}

impl Message<Rows<MocapFrame>> for LabelerStage {
    type Reply = ();

    async fn handle(&mut self, msg: Rows<MocapFrame>, _: &mut Context<Self, ()>) {
        let Mode::Online { labeler, frames, first } = &mut self.mode else {
            self.mocap.extend(msg.0);
            return;
        };
        let mut rows = Vec::new();
        for f in msg.0 {
            frames.push_back((f.frame, f.host_time_ns));
            let frame = Frame {
                markers: f.markers.iter().map(|m| (m.track_id, [m.x_mm, m.y_mm, m.z_mm].map(f64::from))).collect(),
            };
            match heavy(|| labeler.push(&frame)) {
                Ok(decided) => {
                    let at = |t: usize| {
                        t.checked_sub(*first)
                            .and_then(|i| frames.get(i).copied())
                            .unwrap_or((FrameIndex(t as u64), HostTimeNs(0)))
                    };
                    rows.extend(
                        decided.iter().map(|d| assignment_row(d.piece, &d.label, &self.args.model.marker_vertices, at)),
                    );
                }
                Err(e) => self.args.stage.emit(EventKind::Error, 1, format!("online labeling: {e}")),
            }
            while *first < labeler.first_held_frame() && frames.pop_front().is_some() {
                *first += 1;
            }
        }
        if !rows.is_empty() {
            self.args.stage.meters().add("labeler.decided", rows.len() as u64);
            let _ = self.args.out.assignments.send(Rows(rows)).await;
        }
    }
}

impl Message<Rows<SyncedFrame>> for LabelerStage {
    type Reply = ();

    async fn handle(&mut self, msg: Rows<SyncedFrame>, _: &mut Context<Self, ()>) {
        let Mode::Online { labeler, .. } = &mut self.mode else {
            self.synced.extend(msg.0);
            return;
        };
        let n = self.args.model.marker_vertices.len();
        let mut rows = Vec::new();
        for s in msg.0 {
            let mut seen = vec![None; n];
            for m in &s.markers {
                if let Some(k) = labeler.marker_of_track(m.track_id).filter(|&k| k < n) {
                    seen[k] = Some([m.x_mm, m.y_mm, m.z_mm].map(f64::from));
                }
            }
            match heavy(|| {
                labeled_row(labeler.labeler_mut(), FrameIndex(s.round_seq), s.host_time_ns, &seen, self.args.fill)
            }) {
                Ok(row) => rows.push(row),
                Err(e) => self.args.stage.emit(EventKind::Error, 1, format!("labeling round {}: {e}", s.round_seq)),
            }
        }
        if !rows.is_empty() {
            for w in &self.args.out.watchers {
                let _ = w.send(Rows(rows.clone())).await;
            }
            let _ = self.args.out.frames.send(Rows(rows)).await;
        }
    }
}

/// Asks a batch labeler to label the take it has been sent; replies with the summary once
/// every row has gone to its outputs. An online labeler has no take to label.
#[derive(Clone, Copy, Debug)]
pub struct LabelTake;

/// Why a batch labeling failed.
#[derive(Debug, thiserror::Error)]
pub enum LabelTakeError {
    /// The labeler runs online.
    #[error("the labeler runs online: it labels frames as they come, not a take")]
    Online,
    /// The labeling itself failed.
    #[error(transparent)]
    Label(#[from] LabelError),
}

impl Message<LabelTake> for LabelerStage {
    type Reply = Result<LabelSummary, LabelTakeError>;

    async fn handle(&mut self, _: LabelTake, _: &mut Context<Self, Self::Reply>) -> Self::Reply {
        let Mode::Batch(labeler) = &mut self.mode else { return Err(LabelTakeError::Online) };
        let (mocap, synced, corrections, fill) = (&self.mocap, &self.synced, &self.args.corrections, self.args.fill);
        let take = match heavy(|| label_take(labeler, mocap, synced, corrections, fill)) {
            Ok(take) => take,
            Err(e) => {
                self.args.stage.emit(EventKind::Error, 1, format!("labeling failed: {e}"));
                return Err(e.into());
            }
        };
        self.args.stage.meters().add("labeler.pieces", take.summary.pieces as u64);
        for chunk in take.assignments.chunks(1024) {
            let _ = self.args.out.assignments.send(Rows(chunk.to_vec())).await;
        }
        for chunk in take.frames.chunks(1024) {
            let _ = self.args.out.frames.send(Rows(chunk.to_vec())).await;
        }
        Ok(take.summary)
    }
}

impl Message<Drain> for LabelerStage {
    type Reply = ();

    async fn handle(&mut self, _: Drain, _: &mut Context<Self, ()>) {}
}
