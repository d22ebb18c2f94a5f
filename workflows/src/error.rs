//! The workflows' error: the error of the step that failed (a library's own typed error),
//! optionally under what the workflow was doing when it failed, so that a message reads
//! "labeling out/demo/train: SESSION: no mocap_frames stream to label".

use std::fmt::Display;

/// Why a workflow step failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A library's error, as it is.
    #[error(transparent)]
    Step(Box<dyn std::error::Error + Send + Sync>),
    /// What the workflow was doing, and the error underneath.
    #[error("{what}")]
    During {
        /// What was being done, naming the file, session or step.
        what: String,
        /// Why it failed.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A refusal of the workflow's own: bad input, or a result that cannot be used.
    #[error("{0}")]
    Refused(String),
}

impl Error {
    /// A refusal with this message.
    pub fn msg(message: impl Display) -> Error {
        Error::Refused(message.to_string())
    }
}

/// The error and its causes, joined by ": ", as the binary prints them.
pub use stretchcap_actors::error_chain as chain;

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Says what was being done when a step failed.
pub trait Context<T> {
    /// Puts the error under `what`.
    fn context(self, what: impl Display) -> Result<T>;
    /// Puts the error under what `what()` says.
    fn with_context<D: Display>(self, what: impl FnOnce() -> D) -> Result<T>;
}

impl<T, E: std::error::Error + Send + Sync + 'static> Context<T> for std::result::Result<T, E> {
    fn context(self, what: impl Display) -> Result<T> {
        self.map_err(|e| Error::During { what: what.to_string(), source: Box::new(e) })
    }

    fn with_context<D: Display>(self, what: impl FnOnce() -> D) -> Result<T> {
        self.map_err(|e| Error::During { what: what().to_string(), source: Box::new(e) })
    }
}

impl<T> Context<T> for Option<T> {
    fn context(self, what: impl Display) -> Result<T> {
        self.ok_or_else(|| Error::msg(what))
    }

    fn with_context<D: Display>(self, what: impl FnOnce() -> D) -> Result<T> {
        self.ok_or_else(|| Error::msg(what()))
    }
}

/// Returns a refusal built like `format!`.
#[macro_export]
macro_rules! bail {
    ($($t:tt)*) => {
        return Err($crate::Error::msg(format!($($t)*)))
    };
}

/// Returns a refusal built like `format!` unless `cond` holds.
#[macro_export]
macro_rules! ensure {
    ($cond:expr, $($t:tt)*) => {
        if !$cond {
            $crate::bail!($($t)*);
        }
    };
}

/// `?` on the libraries' errors: each becomes [`Error::Step`] as it is.
macro_rules! step_errors {
    ($($t:ty),* $(,)?) => {
        $(impl From<$t> for Error {
            fn from(e: $t) -> Error {
                Error::Step(Box::new(e))
            }
        })*
    };
}

step_errors!(
    std::io::Error,
    serde_json::Error,
    stretchcap_sessions::SessionError,
    stretchcap_archive::ArchiveError,
    stretchcap_schemas::SchemaError,
    stretchcap_settings::ConfigError,
    stretchcap_sensor::LayoutError,
    stretchcap_sensor::MeshError,
    stretchcap_sim::ScenarioError,
    stretchcap_label::LabelError,
    stretchcap_label::corrections::CorrectionsError,
    csv::Error,
    std::num::ParseFloatError,
    std::num::ParseIntError,
    stretchcap_reconstruct::ReconstructError,
    stretchcap_sensor::SolveError,
    candle_core::Error,
    stretchcap_learn::LearnError,
    stretchcap_deform::DeformError,
    stretchcap_models::ModelFileError,
    stretchcap_emulators::shipped::LoadError,
    stretchcap_emulators::world::WorldError,
    stretchcap_emulators::live::LiveError,
    stretchcap_formats::C3dImportError,
    stretchcap_formats::C3dExportError,
    stretchcap_formats::MotiveCsvError,
    stretchcap_formats::TemplateCsvError,
    stretchcap_label::TemplateError,
    stretchcap_stages::natnet_source::BindError,
    stretchcap_stages::serial_source::OpenError,
    stretchcap_formats::ObjError,
    stretchcap_formats::HandlesCsvError,
    stretchcap_stages::natnet_discover::DiscoverError,
    stretchcap_stages::lab::LabError,
    stretchcap_stages::label_take::MarkerModelError,
    stretchcap_stages::reconstruction_model::LoadReconstructionError,
    stretchcap_stages::training_data::TrainingDataError,
    stretchcap_stages::trainer::TrainError,
    stretchcap_stages::labeler::LabelTakeError,
    stretchcap_charts::ChartError,
    stretchcap_viewer::ViewerError,
    tokio::task::JoinError,
);
