//! The viewer stage: joins each round's cell frame, predicted markers, mesh and timing (by
//! round and host time) into one frame and broadcasts it to the connected pages. A page
//! that falls behind misses frames (counted as `viewer.dropped`), never the recording.

use std::collections::BTreeMap;
use std::sync::Arc;

use kameo::actor::{Actor, ActorRef};
use kameo::message::{Context, Message};
use stretchcap_schemas::streams::{CellFrame, LabeledFrame, ModelPrediction, ReconstructedMesh, ReconstructionLatency};
use tokio::sync::broadcast;

use crate::frame::{FrameHeader, encode_frame};
use stretchcap_actors::{Drain, Rows, StageContext};

/// Rounds kept while their parts arrive.
const PENDING: usize = 64;

/// The viewer stage's arguments.
#[derive(Clone, Debug)]
pub struct ViewerArgs {
    /// Its context.
    pub stage: StageContext,
    /// Where frames go (every connected page subscribes).
    pub frames: broadcast::Sender<Arc<Vec<u8>>>,
}

type Key = (u64, u64);

/// The viewer stage.
pub struct ViewerStage {
    args: ViewerArgs,
    cells: BTreeMap<Key, Vec<f32>>,
    markers: BTreeMap<Key, Vec<[f32; 3]>>,
    meshes: BTreeMap<Key, Vec<[f32; 3]>>,
    mocap: Vec<[f32; 3]>,
    mocap_round: Option<u64>,
}

impl Actor for ViewerStage {
    type Args = ViewerArgs;
    type Error = std::convert::Infallible;

    async fn on_start(args: Self::Args, _: ActorRef<Self>) -> Result<Self, Self::Error> {
        args.stage.begin_epoch();
        Ok(ViewerStage {
            args,
            cells: BTreeMap::new(),
            markers: BTreeMap::new(),
            meshes: BTreeMap::new(),
            mocap: Vec::new(),
            mocap_round: None,
        })
    }

    // Its pending parts are bounded maps only inserted into and popped from: resume with them.
    stretchcap_actors::stage_hooks!(resume);
}

fn keep_last<V>(map: &mut BTreeMap<Key, V>) {
    while map.len() > PENDING {
        map.pop_first();
    }
}

impl Message<Rows<CellFrame>> for ViewerStage {
    type Reply = ();

    async fn handle(&mut self, msg: Rows<CellFrame>, _: &mut Context<Self, ()>) {
        for c in msg.0 {
            self.cells.insert((c.round_seq, c.host_time_ns.0), c.area_ratio.iter().map(|&a| a as f32).collect());
        }
        keep_last(&mut self.cells);
    }
}

impl Message<Rows<ModelPrediction>> for ViewerStage {
    type Reply = ();

    async fn handle(&mut self, msg: Rows<ModelPrediction>, _: &mut Context<Self, ()>) {
        for p in msg.0 {
            self.markers.insert((p.round_seq, p.host_time_ns.0), p.markers_mm);
        }
        keep_last(&mut self.markers);
    }
}

impl Message<Rows<ReconstructedMesh>> for ViewerStage {
    type Reply = ();

    async fn handle(&mut self, msg: Rows<ReconstructedMesh>, _: &mut Context<Self, ()>) {
        for m in msg.0 {
            self.meshes.insert((m.round_seq, m.host_time_ns.0), m.vertices_mm);
        }
        keep_last(&mut self.meshes);
    }
}

impl Message<Rows<LabeledFrame>> for ViewerStage {
    type Reply = ();

    async fn handle(&mut self, msg: Rows<LabeledFrame>, _: &mut Context<Self, ()>) {
        if let Some(f) = msg.0.iter().rev().find(|f| !f.local_mm.is_empty()) {
            self.mocap = f.local_mm.iter().zip(&f.filled).filter(|(_, filled)| !**filled).map(|(p, _)| *p).collect();
            self.mocap_round = Some(f.frame.0);
        }
    }
}

impl Message<Rows<ReconstructionLatency>> for ViewerStage {
    type Reply = ();

    /// The timing row comes last for a round: the frame is complete.
    async fn handle(&mut self, msg: Rows<ReconstructionLatency>, _: &mut Context<Self, ()>) {
        for l in msg.0 {
            let key = (l.round_seq, l.host_time_ns.0);
            let Some(vertices) = self.meshes.remove(&key) else { continue };
            let markers = self.markers.remove(&key).unwrap_or_default();
            let cells = self.cells.remove(&key).unwrap_or_default();
            let ms = |ns: u64| ns as f64 * 1e-6;
            let header = FrameHeader {
                round_seq: l.round_seq,
                host_time_ns: l.host_time_ns.0,
                latency_ms: ms(l.latency_ns),
                predict_ms: ms(l.predict_ns),
                deform_ms: ms(l.deform_ns),
                n_vertices: vertices.len(),
                n_cells: cells.len(),
                n_markers: markers.len(),
                mocap: self.mocap.clone(),
                mocap_round: self.mocap_round,
                dropped: self.args.stage.meters().get("viewer.dropped").unwrap_or(0.0) as u64,
            };
            let frame = Arc::new(encode_frame(&header, &vertices, &cells, &markers));
            // No page connected is not an error: the frame is simply not shown.
            if self.args.frames.send(frame).is_ok() {
                self.args.stage.meters().add("viewer.frames", 1);
            }
            self.cells.retain(|k, _| *k > key);
            self.markers.retain(|k, _| *k > key);
            self.meshes.retain(|k, _| *k > key);
        }
    }
}

impl Message<Drain> for ViewerStage {
    type Reply = ();

    async fn handle(&mut self, _: Drain, _: &mut Context<Self, ()>) {}
}
