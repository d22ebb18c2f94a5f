//! The browser viewer: a stage that turns the reconstructor's rows into binary frames
//! ([`frame`]), the sensor's scene, and an HTTP server (loopback by default) that serves the
//! page and script of this crate's `web/` folder, three.js (installed there from the npm
//! registry; nothing is fetched from a CDN at runtime), the scene and a WebSocket of frames.
//! [`attach_viewer`] hooks it all to a capture graph's reconstructor.

mod attach;
mod frame;
mod scene;
mod server;
mod stage;

pub use attach::attach_viewer;
pub use frame::{FrameHeader, decode_frame, encode_frame};
pub use scene::{Scene, Timeline};
pub use server::{ViewerError, ViewerServer, default_assets_dir};
pub use stage::{ViewerArgs, ViewerStage};
