//! The live reconstructor stage: every cell frame from the board → the trained model → local
//! marker positions → the dense sensor mesh (a thin actor around
//! [`stretchcap_reconstruct::Reconstructor`]). It records `model_predictions`,
//! `reconstructed_meshes` and `reconstruction_latency` and sends the same rows on to
//! whoever watches (the viewer).

use std::ops::ControlFlow;
use std::sync::Arc;

use kameo::actor::{Actor, ActorRef, WeakActorRef};
use kameo::error::{ActorStopReason, PanicError};
use kameo::message::{Context, Message};
use stretchcap_deform::TriMesh;
use stretchcap_learn::Regressor;
use stretchcap_reconstruct::{ReconstructError, ReconstructParams, Reconstructor};
use stretchcap_schemas::streams::{CellFrame, EventKind, ModelPrediction, ReconstructedMesh, ReconstructionLatency};

use stretchcap_actors::heavy;
use stretchcap_actors::{Drain, Edge, Rows, StageContext, resume_after_panic};

/// Where the reconstructor sends what it makes.
#[derive(Clone, Debug, Default)]
pub struct ReconstructorOutputs {
    /// Predicted local marker positions, one row per round.
    pub predictions: Vec<Edge<Rows<ModelPrediction>>>,
    /// Dense meshes, one row per round.
    pub meshes: Vec<Edge<Rows<ReconstructedMesh>>>,
    /// Timing, one row per round.
    pub latency: Vec<Edge<Rows<ReconstructionLatency>>>,
}

/// The sensor and model a reconstructor works with (shared, read-only).
#[derive(Clone)]
pub struct ReconstructionModel {
    /// The trained regressor (its sensor already checked against the layout).
    pub regressor: Arc<Regressor>,
    /// The rest mesh in the sensor's local frame.
    pub mesh: Arc<TriMesh>,
    /// The marker vertices, in the model's output order.
    pub marker_vertices: Vec<u32>,
    /// How the mesh is made from the markers.
    pub params: ReconstructParams,
}

impl std::fmt::Debug for ReconstructionModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReconstructionModel")
            .field("kind", &self.regressor.kind())
            .field("vertices", &self.mesh.len())
            .field("markers", &self.marker_vertices.len())
            .field("params", &self.params)
            .finish()
    }
}

/// The reconstructor stage's arguments.
#[derive(Clone, Debug)]
pub struct ReconstructorArgs {
    /// Its context (its event sink's clock times the rounds).
    pub stage: StageContext,
    /// Sensor and model.
    pub model: ReconstructionModel,
    /// Rounds arrive now (live): latency counts from each round's host time. In a replay
    /// it counts from taking the round up.
    pub live: bool,
    /// Outputs.
    pub out: ReconstructorOutputs,
}

/// The live reconstructor stage.
pub struct ReconstructorStage {
    args: ReconstructorArgs,
    reconstructor: Reconstructor,
    board_epoch: Option<u32>,
}

impl Actor for ReconstructorStage {
    type Args = ReconstructorArgs;
    type Error = ReconstructError;

    async fn on_start(args: Self::Args, _: ActorRef<Self>) -> Result<Self, Self::Error> {
        args.stage.begin_epoch();
        let m = &args.model;
        let reconstructor = Reconstructor::new(m.regressor.clone(), &m.mesh, &m.marker_vertices, m.params)?;
        Ok(ReconstructorStage { args, reconstructor, board_epoch: None })
    }

    async fn on_panic(
        &mut self,
        _: WeakActorRef<Self>,
        err: PanicError,
    ) -> Result<ControlFlow<ActorStopReason>, Self::Error> {
        // The warm start may be half-updated: start the next frame from the rest mesh.
        self.reconstructor.reset();
        Ok(resume_after_panic(&self.args.stage, err))
    }

    async fn on_stop(&mut self, _: WeakActorRef<Self>, reason: ActorStopReason) -> Result<(), Self::Error> {
        self.args.stage.note_stop(&reason);
        Ok(())
    }
}

/// Sends a copy of `rows` down every edge but the last, which gets the rows themselves.
async fn fan_out<R: Clone + Send + 'static>(edges: &[Edge<Rows<R>>], rows: Vec<R>) {
    if rows.is_empty() {
        return;
    }
    if let Some((last, rest)) = edges.split_last() {
        for e in rest {
            let _ = e.send(Rows(rows.clone())).await;
        }
        let _ = last.send(Rows(rows)).await;
    }
}

impl ReconstructorStage {
    /// One round through the model and the deformation, timed on the stage's clock.
    fn reconstruct(
        &mut self,
        c: &CellFrame,
    ) -> Result<(ModelPrediction, ReconstructedMesh, ReconstructionLatency), ReconstructError> {
        let clock = self.args.stage.events().clock().clone();
        let start = clock.now().0;
        if self.board_epoch.is_some_and(|e| e != c.board_epoch) {
            self.reconstructor.reset();
        }
        self.board_epoch = Some(c.board_epoch);
        let markers = heavy(|| self.reconstructor.predict(&c.cells_pf))?;
        let predicted = clock.now().0;
        let vertices = heavy(|| self.reconstructor.deform(&markers))?;
        let done = clock.now().0;
        let from = if self.args.live { c.host_time_ns.0.min(start) } else { start };
        let f32s = |v: &[[f64; 3]]| v.iter().map(|p| p.map(|x| x as f32)).collect::<Vec<_>>();
        Ok((
            ModelPrediction { round_seq: c.round_seq, host_time_ns: c.host_time_ns, markers_mm: f32s(&markers) },
            ReconstructedMesh { round_seq: c.round_seq, host_time_ns: c.host_time_ns, vertices_mm: f32s(&vertices) },
            ReconstructionLatency {
                round_seq: c.round_seq,
                host_time_ns: c.host_time_ns,
                queued_ns: start - from,
                predict_ns: predicted.saturating_sub(start),
                deform_ns: done.saturating_sub(predicted),
                latency_ns: done.saturating_sub(from),
            },
        ))
    }
}

impl Message<Rows<CellFrame>> for ReconstructorStage {
    type Reply = ();

    async fn handle(&mut self, msg: Rows<CellFrame>, _: &mut Context<Self, ()>) {
        let (mut predictions, mut meshes, mut latency) = (Vec::new(), Vec::new(), Vec::new());
        for c in &msg.0 {
            match self.reconstruct(c) {
                Ok((p, m, l)) => {
                    predictions.push(p);
                    meshes.push(m);
                    latency.push(l);
                }
                Err(e) => self.args.stage.emit(
                    EventKind::Error,
                    1,
                    format!("reconstructing round {} (board epoch {}): {e}", c.round_seq, c.board_epoch),
                ),
            }
        }
        self.args.stage.meters().add("reconstructor.meshes", meshes.len() as u64);
        fan_out(&self.args.out.predictions, predictions).await;
        fan_out(&self.args.out.meshes, meshes).await;
        fan_out(&self.args.out.latency, latency).await;
    }
}

impl Message<Drain> for ReconstructorStage {
    type Reply = ();

    async fn handle(&mut self, _: Drain, _: &mut Context<Self, ()>) {}
}
