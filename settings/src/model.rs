//! The configuration's shape.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::serve::{ArchiveConfig, EmulatorsConfig, ServeConfig};

/// The stages a session graph can contain; `[stages.NAME]` must name one of them.
pub const KNOWN_STAGES: &[&str] =
    &["board", "mocap", "synchronizer", "labeler", "trainer", "reconstructor", "recorder"];

/// A whole session configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionConfig {
    /// Naming and output.
    pub session: SessionSection,
    /// The write-ahead-log policy for every stream.
    #[serde(default)]
    pub flush: FlushConfig,
    /// Where data comes from.
    #[serde(default)]
    pub sources: Sources,
    /// Per-stage mailbox and supervision settings, by stage name.
    #[serde(default)]
    pub stages: BTreeMap<String, StageConfig>,
    /// The labeler's settings.
    #[serde(default)]
    pub label: LabelConfig,
    /// The capture service's settings (`stretchcap serve`).
    #[serde(default)]
    pub serve: ServeConfig,
    /// Emulated devices the capture service starts itself.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub emulators: Option<EmulatorsConfig>,
    /// The lab archive `serve` pushes closed sessions to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub archive: Option<ArchiveConfig>,
}

/// `[flush]`: when buffered rows are made durable and when a write-ahead log becomes a
/// segment (the session store's `FlushPolicy`, which the spine builds from this).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlushConfig {
    /// Flush (write + fsync) once this many rows are buffered.
    pub rows: usize,
    /// Flush once the oldest buffered row has waited this long, in ms.
    pub interval_ms: u64,
    /// Compact the WAL into a Parquet segment once it holds this many rows.
    pub segment_rows: u64,
    /// Rows a stream keeps in memory while its flushes fail (a full disk); rows beyond
    /// them are counted as lost.
    pub max_pending_rows: usize,
}

impl Default for FlushConfig {
    fn default() -> Self {
        Self { rows: 4096, interval_ms: 100, segment_rows: 100_000, max_pending_rows: 65_536 }
    }
}

/// `[label]`: the labeler (the paper's Section 5.1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LabelConfig {
    /// τ: the largest mean distance at which a track is assigned to a marker vertex, mm.
    pub threshold_mm: f64,
    /// A track moving farther than this between consecutive frames is cut there, mm.
    pub jump_mm: f64,
    /// Frames of a track its proxies are fitted to.
    pub frames_per_track: usize,
    /// The three frame markers as indices into the layout's markers (default: the layout's).
    pub frame_markers: Option<[usize; 3]>,
    /// Fill a frame's missing markers from the proxy instead of dropping the frame.
    pub fill: bool,
    /// Label tracks online while recording (`record`), as they appear.
    pub online: bool,
}

impl Default for LabelConfig {
    fn default() -> Self {
        LabelConfig {
            threshold_mm: 25.0,
            jump_mm: 15.0,
            frames_per_track: 8,
            frame_markers: None,
            fill: false,
            online: false,
        }
    }
}

/// `[session]`: naming and output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionSection {
    /// A short name, used in the session directory's name.
    pub name: String,
    /// Where session directories are created (relative paths: to the config file).
    pub output_dir: PathBuf,
    /// The sensor layout file (relative paths: to the config file).
    #[serde(default)]
    pub layout: Option<PathBuf>,
}

/// `[sources]`: the board and the mocap system.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sources {
    /// The sensor board.
    #[serde(default)]
    pub board: Option<BoardSource>,
    /// The motion-capture system.
    #[serde(default)]
    pub mocap: Option<MocapSource>,
}

/// Where board readings come from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum BoardSource {
    /// A serial port (a real board, or the emulator on a pty).
    Serial {
        /// The device path, e.g. `/dev/ttyACM0`.
        port: String,
        /// The baud rate.
        #[serde(default = "default_baud")]
        baud: u32,
    },
    /// The raw board stream of a recorded session.
    Replay {
        /// The recorded session directory.
        session: PathBuf,
    },
}

/// Where mocap frames come from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MocapSource {
    /// A NatNet server (OptiTrack Motive, or the emulator).
    Natnet {
        /// The server's address.
        server: String,
        /// The server's command port.
        #[serde(default = "default_command_port")]
        command_port: u16,
        /// The local data port to receive frames on.
        #[serde(default = "default_data_port")]
        data_port: u16,
        /// A multicast group to join (an IPv4 group address, e.g. Motive's default
        /// "239.255.42.99"); without it the client joins the group the server announces,
        /// if it announces one, and takes unicast frames otherwise.
        #[serde(default)]
        multicast: Option<String>,
        /// The local interface's address to join the group on (default: the one the
        /// server is reached by: 127.0.0.1 for a server on loopback, else any).
        #[serde(default)]
        multicast_interface: Option<String>,
    },
    /// The raw mocap stream of a recorded session.
    Replay {
        /// The recorded session directory.
        session: PathBuf,
    },
    /// A C3D file captured elsewhere.
    C3d {
        /// The file.
        file: PathBuf,
    },
}

fn default_baud() -> u32 {
    115_200
}
fn default_command_port() -> u16 {
    1510
}
fn default_data_port() -> u16 {
    1511
}

/// When a restart of a stage is allowed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RestartPolicyConfig {
    /// Restart whatever the reason it stopped.
    #[default]
    Permanent,
    /// Restart only after a panic or error.
    Transient,
    /// Never restart.
    Never,
}

/// What a sender does when the stage's mailbox is full.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FullQueue {
    /// Wait for room (backpressure), counting each wait.
    #[default]
    Block,
    /// Drop the message, counting and recording the drop.
    DropNewest,
}

/// `[stages.NAME]`: one stage's mailbox and supervision.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StageConfig {
    /// Mailbox capacity (messages).
    pub mailbox: usize,
    /// Restart policy.
    pub restart: RestartPolicyConfig,
    /// Restarts allowed within the window before the stage is given up on.
    pub max_restarts: u32,
    /// The window for `max_restarts`, in ms.
    pub restart_window_ms: u64,
    /// What senders do when the mailbox is full.
    pub on_full: FullQueue,
}

impl Default for StageConfig {
    fn default() -> Self {
        Self {
            mailbox: 256,
            restart: RestartPolicyConfig::Permanent,
            max_restarts: 5,
            restart_window_ms: 5_000,
            on_full: FullQueue::Block,
        }
    }
}

impl SessionConfig {
    /// A configuration with only a name and an output folder, every other section at its
    /// defaults (what `replay` and `simulate` run their graph under).
    pub fn new(name: &str, output_dir: &std::path::Path) -> SessionConfig {
        SessionConfig {
            session: SessionSection { name: name.into(), output_dir: output_dir.to_path_buf(), layout: None },
            flush: Default::default(),
            sources: Sources::default(),
            stages: BTreeMap::new(),
            label: LabelConfig::default(),
            serve: ServeConfig::default(),
            emulators: None,
            archive: None,
        }
    }

    /// The settings of stage `name` (its section, or the defaults).
    pub fn stage(&self, name: &str) -> StageConfig {
        self.stages.get(name).copied().unwrap_or_default()
    }

    /// The resolved configuration as JSON, for the session manifest.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }
}
