//! The labeler stage: a take's mocap frames (and synchronized rounds) in; on drain, the
//! labeler's assignments and labeled frames out, and its summary kept for the caller. A
//! thin actor around [`crate::stages::label_take::label_take`].

use std::ops::ControlFlow;
use std::sync::{Arc, Mutex};

use kameo::actor::{Actor, ActorRef, WeakActorRef};
use kameo::error::{ActorStopReason, PanicError};
use kameo::message::{Context, Message};
use stretchcap_label::{Corrections, LabelParams, Labeler, MarkerModel};
use stretchcap_schemas::streams::{EventKind, LabelAssignment, LabeledFrame, MocapFrame, SyncedFrame};

use crate::stages::label_take::{LabelSummary, label_take};
use crate::{Drain, Edge, Rows, StageContext, resume_after_panic};

/// Where the labeler sends what it makes.
#[derive(Clone, Debug)]
pub struct LabelerOutputs {
    /// One row per piece of track.
    pub assignments: Edge<Rows<LabelAssignment>>,
    /// One row per round (or mocap frame).
    pub frames: Edge<Rows<LabeledFrame>>,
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
    /// Where the summary (or the error) of the last labeling is left.
    pub summary: Arc<Mutex<Option<Result<LabelSummary, String>>>>,
}

/// The labeler stage.
pub struct LabelerStage {
    args: LabelerArgs,
    labeler: Labeler,
    mocap: Vec<MocapFrame>,
    synced: Vec<SyncedFrame>,
}

impl Actor for LabelerStage {
    type Args = LabelerArgs;
    type Error = stretchcap_label::LabelError;

    async fn on_start(args: Self::Args, _: ActorRef<Self>) -> Result<Self, Self::Error> {
        args.stage.begin_epoch();
        let labeler = Labeler::new(args.model.clone(), args.params)?;
        Ok(LabelerStage { args, labeler, mocap: Vec::new(), synced: Vec::new() })
    }

    async fn on_panic(
        &mut self,
        _: WeakActorRef<Self>,
        err: PanicError,
    ) -> Result<ControlFlow<ActorStopReason>, Self::Error> {
        // Its buffers are only appended to: resume with them.
        Ok(resume_after_panic(&self.args.stage, err))
    }

    async fn on_stop(&mut self, _: WeakActorRef<Self>, reason: ActorStopReason) -> Result<(), Self::Error> {
        self.args.stage.note_stop(&reason);
        Ok(())
    }
}

impl Message<Rows<MocapFrame>> for LabelerStage {
    type Reply = ();

    async fn handle(&mut self, msg: Rows<MocapFrame>, _: &mut Context<Self, ()>) {
        self.mocap.extend(msg.0);
    }
}

impl Message<Rows<SyncedFrame>> for LabelerStage {
    type Reply = ();

    async fn handle(&mut self, msg: Rows<SyncedFrame>, _: &mut Context<Self, ()>) {
        self.synced.extend(msg.0);
    }
}

impl Message<Drain> for LabelerStage {
    type Reply = ();

    async fn handle(&mut self, _: Drain, _: &mut Context<Self, ()>) {
        let result = label_take(&mut self.labeler, &self.mocap, &self.synced, &self.args.corrections, self.args.fill);
        let outcome = match result {
            Ok(take) => {
                self.args.stage.meters().add("labeler.pieces", take.summary.pieces as u64);
                for chunk in take.assignments.chunks(1024) {
                    let _ = self.args.out.assignments.send(Rows(chunk.to_vec())).await;
                }
                for chunk in take.frames.chunks(1024) {
                    let _ = self.args.out.frames.send(Rows(chunk.to_vec())).await;
                }
                Ok(take.summary)
            }
            Err(e) => {
                self.args.stage.emit(EventKind::Error, 1, format!("labeling failed: {e}"));
                Err(e.to_string())
            }
        };
        *self.args.summary.lock().unwrap_or_else(|p| p.into_inner()) = Some(outcome);
    }
}
