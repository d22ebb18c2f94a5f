//! `--view ADDR` for `record`, `live` and `replay`: the viewer stage fed by the
//! reconstructor and the board, and its web server (loopback unless told otherwise). The
//! caller prints the address ([`ViewerServer::addr`]).

use std::net::SocketAddr;

use crate::{Scene, Timeline, ViewerArgs, ViewerError, ViewerServer, ViewerStage, default_assets_dir};
use stretchcap_actors::Spawner;
use stretchcap_sensor::SensorMesh;
use stretchcap_stages::graph::LiveReconstruction;

/// Frames a page may fall behind before it misses some.
const PAGE_QUEUE: usize = 16;

/// Spawns the viewer stage under `spawner`, hooks it to `reconstruction`'s outputs and the
/// board's cell frames, and starts serving the scene of `mesh` (layout `name`) at `addr`
/// (beyond loopback only with a `token`).
pub async fn attach_viewer(
    spawner: &Spawner,
    addr: SocketAddr,
    name: &str,
    mesh: &SensorMesh,
    timeline: Option<Timeline>,
    reconstruction: &mut LiveReconstruction,
    token: Option<std::sync::Arc<str>>,
) -> Result<ViewerServer, ViewerError> {
    let scene = Scene::new(name, mesh, &reconstruction.model.marker_vertices, timeline);
    let (frames, _) = tokio::sync::broadcast::channel(PAGE_QUEUE);
    // The server first: an address it refuses (no token off loopback, taken, no assets)
    // fails before any stage is wired.
    let meters = spawner.events().meters().clone();
    let rezero = reconstruction.live.then(|| reconstruction.rezero.clone());
    let server = ViewerServer::start(addr, &default_assets_dir(), scene, frames.clone(), meters, token, rezero).await?;
    let stage = spawner
        .supervise::<ViewerStage>(
            "viewer",
            ViewerArgs { stage: spawner.stage_context("viewer"), frames: frames.clone() },
        )
        .await;
    let w = &mut reconstruction.watchers;
    w.predictions.push(spawner.edge("reconstructor->viewer.markers", "viewer", &stage));
    w.meshes.push(spawner.edge("reconstructor->viewer.mesh", "viewer", &stage));
    w.latency.push(spawner.edge("reconstructor->viewer.latency", "viewer", &stage));
    reconstruction.cell_watchers.push(spawner.edge("board->viewer", "viewer", &stage));
    reconstruction.labeled_watchers.push(spawner.edge("labeler->viewer", "viewer", &stage));
    tracing::info!("viewer at http://{}/", server.addr());
    Ok(server)
}
