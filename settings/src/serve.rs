//! `[serve]` and `[emulators]`: the long-running lab capture service (`stretchcap serve`).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// `[serve]`: where the control API listens, who may use it, and when the disk is full.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServeConfig {
    /// The control API's address. Off loopback, a bearer token is required.
    pub listen: String,
    /// The bearer token (prefer `token_env`: a config file is often readable by others).
    /// Never written into a session's manifest.
    #[serde(skip_serializing)]
    pub token: Option<String>,
    /// The environment variable the token is read from when `token` is not set.
    pub token_env: String,
    /// Free space to keep on the output disk, MB: below it the open session is closed and
    /// new ones are refused.
    pub disk_reserve_mb: u64,
    /// Room each session keeps on the output disk for closing itself if a write fails
    /// anyway (another program filled the disk between two looks), MB: a file of zeros
    /// deleted at the failure, so the last rows, the segments and the manifest fit.
    pub disk_ballast_mb: u64,
    /// Reconstruct (and label, if `[label] online`) live with this model while recording.
    pub model: Option<PathBuf>,
    /// Serve the browser viewer here while a model is configured.
    pub view: Option<String>,
    /// Follow each cell's baseline drift through the moments the live prediction holds
    /// the rest pose (`baseline_corrections`); re-zero on request works either way.
    pub track_drift: bool,
    /// Seconds of rounds a re-zero (`POST /sessions/{id}/rezero`, the viewer's `z`) and
    /// a rest moment of drift tracking average.
    pub rezero_s: f64,
    /// Time a client has to send a request's headers, ms (also the keep-alive idle
    /// timeout): slow and idle connections are closed after it.
    pub http_header_timeout_ms: u64,
    /// Time a request's handler has to answer, ms (`408` after it).
    pub http_request_timeout_ms: u64,
    /// Connections the control API and the viewer each serve at once; more wait.
    pub http_max_connections: usize,
}

impl Default for ServeConfig {
    fn default() -> Self {
        ServeConfig {
            listen: "127.0.0.1:7878".into(),
            token: None,
            token_env: "STRETCHCAP_TOKEN".into(),
            disk_reserve_mb: 1024,
            disk_ballast_mb: 16,
            model: None,
            view: None,
            track_drift: false,
            rezero_s: 2.0,
            http_header_timeout_ms: 10_000,
            http_request_timeout_ms: 30_000,
            http_max_connections: 512,
        }
    }
}

/// `[emulators]`: the service starts the board and mocap emulators itself (and restarts
/// them when they exit), so a lab can run without hardware. The board emulator keeps a
/// symlink at `sources.board.port`; the mocap emulator answers on `sources.mocap`'s
/// server and command port.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmulatorsConfig {
    /// The simulated scenario (see `config/scenarios/`).
    #[serde(default = "default_scenario")]
    pub scenario: String,
    /// The world's seed.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Speed against real time (10 gives ten times the paper's data rates).
    #[serde(default = "default_speed")]
    pub speed: f64,
    /// Seconds of world each emulator run lasts before it is started again.
    #[serde(default = "default_run_s")]
    pub run_s: f64,
    /// The mocap emulator's data port (it sends frames from here).
    #[serde(default = "default_mocap_data_port")]
    pub mocap_data_port: u16,
    /// Multicast the mocap emulator's frames to this group and port, as Motive does by
    /// default (e.g. `239.255.42.99:1511`); unset: unicast to each client.
    #[serde(default)]
    pub mocap_multicast: Option<String>,
    /// Faults of the emulated devices, as probabilities per serial byte or NatNet packet.
    #[serde(default)]
    pub faults: EmulatorFaults,
    /// The emulated subject holds the rest pose all the time (`simulate --still`).
    #[serde(default)]
    pub still: bool,
    /// The emulated subject comes back to rest every `[0]` s of a run and holds it `[1]` s
    /// (`simulate --rest-pauses`).
    #[serde(default)]
    pub rest_pauses: Option<[f64; 2]>,
}

/// `[emulators.faults]`: the same faults as `stretchcap simulate`'s switches.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EmulatorFaults {
    /// Probability that a serial byte is corrupted.
    pub corrupt: f64,
    /// Probability that a serial byte is dropped.
    pub drop: f64,
    /// Probability that a NatNet packet is lost.
    pub udp_loss: f64,
    /// Probability that a NatNet packet arrives twice.
    pub udp_duplicate: f64,
    /// Probability that a NatNet packet arrives after the next one.
    pub udp_reorder: f64,
}

fn default_scenario() -> String {
    "wrist".into()
}
fn default_seed() -> u64 {
    1
}
fn default_speed() -> f64 {
    1.0
}
fn default_run_s() -> f64 {
    86_400.0
}
fn default_mocap_data_port() -> u16 {
    1509
}

/// `[archive]`: `serve` pushes each session it closes to a lab archive (`stretchcap archive
/// push`), retrying with a growing pause while the archive cannot be reached. The local
/// session is only read, never changed or deleted.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArchiveConfig {
    /// The archive: a folder, `file://...` or `s3://bucket/prefix`.
    pub url: String,
    /// The rig's name in the archive's `sessions` table (default: the host's name).
    #[serde(default)]
    pub rig: Option<String>,
    /// The first pause after a failed push, s; it doubles up to `retry_max_s`.
    #[serde(default = "default_retry_s")]
    pub retry_s: f64,
    /// The longest pause between two tries, s.
    #[serde(default = "default_retry_max_s")]
    pub retry_max_s: f64,
}

fn default_retry_s() -> f64 {
    1.0
}

fn default_retry_max_s() -> f64 {
    60.0
}
