//! The session configuration, read from TOML.
//!
//! Unknown keys are rejected; every error names the file, line, column and key. The
//! resolved configuration (defaults filled in, paths made absolute) is what a session's
//! manifest records. The files themselves (sessions, sensors, scenarios, lab
//! configs) live in the repository's `config/` folder, which holds data only.

mod error;
mod model;
mod parse;
mod serve;

pub use error::ConfigError;
pub use model::{
    BoardSource, FlushConfig, FullQueue, KNOWN_STAGES, LabelConfig, MocapSource, RestartPolicyConfig, SessionConfig,
    SessionSection, Sources, StageConfig,
};
pub use parse::{load, load_toml, parse_str, parse_toml};
pub use serve::{ArchiveConfig, EmulatorFaults, EmulatorsConfig, ServeConfig};
