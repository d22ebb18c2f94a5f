//! The browser viewer: a stage that turns the reconstructor's rows into frames, and an HTTP
//! server (loopback by default) that serves the page, the sensor's scene and a WebSocket of
//! frames. The page's JavaScript is ours (`viewer/` at the repository root, built in) plus
//! three.js, installed from the npm registry into `viewer/node_modules` and served from
//! there: nothing is fetched from a CDN at runtime.

mod frame;
mod scene;
mod server;
mod stage;

pub use frame::{FrameHeader, decode_frame, encode_frame};
pub use scene::{Scene, Timeline};
pub use server::{ViewerError, ViewerServer, default_assets_dir};
pub use stage::{ViewerArgs, ViewerStage};
