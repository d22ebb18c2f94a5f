//! A model directory: `model.json` (the card), `weights.safetensors`, and while training
//! `checkpoint/` (the last epoch's full state, so a crashed run resumes). Every file is
//! written to a temporary name and renamed into place, so a crash leaves the previous
//! version, never a torn one.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use candle_core::Tensor;
use serde::{Deserialize, Serialize};
use stretchcap_learn::{
    CARD_VERSION, MlpConfig, ModelCard, Regressor, TrainerState, safetensors_bytes, tensors_from_bytes,
};

/// The card's file name.
pub const CARD_FILE: &str = "model.json";
/// The weights' file name.
pub const WEIGHTS_FILE: &str = "weights.safetensors";
/// The checkpoint folder's name.
pub const CHECKPOINT_DIR: &str = "checkpoint";
const CHECKPOINT_STATE: &str = "state.json";

/// Why a model directory could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ModelFileError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The failure.
        source: std::io::Error,
    },
    /// A file's content is not what it should be.
    #[error("{path}: {message}")]
    Content {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> ModelFileError + '_ {
    move |source| ModelFileError::Io { path: path.display().to_string(), source }
}

fn content(path: &Path, message: impl std::fmt::Display) -> ModelFileError {
    ModelFileError::Content { path: path.display().to_string(), message: message.to_string() }
}

/// Writes `bytes` to `path` through a synced temporary file and a rename.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), ModelFileError> {
    let tmp = path.with_extension("tmp");
    {
        let mut f = std::fs::File::create(&tmp).map_err(io_err(&tmp))?;
        f.write_all(bytes).map_err(io_err(&tmp))?;
        f.sync_all().map_err(io_err(&tmp))?;
    }
    std::fs::rename(&tmp, path).map_err(io_err(path))
}

/// A model read back from its directory.
#[derive(Debug)]
pub struct LoadedModel {
    /// The regressor.
    pub regressor: Regressor,
    /// Its card.
    pub card: ModelCard,
}

/// Writes the weights, then the card (a card always describes weights that are there).
pub fn save_model(dir: &Path, regressor: &Regressor, card: &ModelCard) -> Result<(), ModelFileError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let (tensors, _) = regressor.to_parts().map_err(|e| content(dir, e))?;
    let weights = dir.join(WEIGHTS_FILE);
    write_atomically(&weights, &safetensors_bytes(&tensors).map_err(|e| content(&weights, e))?)?;
    let card_path = dir.join(CARD_FILE);
    let json = serde_json::to_vec_pretty(card).map_err(|e| content(&card_path, e))?;
    write_atomically(&card_path, &json)
}

/// The model directory a path names: the path itself, or the folder of a `model.json`.
pub fn model_dir(path: &Path) -> PathBuf {
    if path.file_name().is_some_and(|n| n == CARD_FILE) {
        path.parent().map(Path::to_path_buf).unwrap_or_default()
    } else {
        path.to_path_buf()
    }
}

/// Reads a model directory (or a `model.json` path).
pub fn load_model(path: &Path) -> Result<LoadedModel, ModelFileError> {
    let dir = model_dir(path);
    let card_path = dir.join(CARD_FILE);
    let text = std::fs::read_to_string(&card_path).map_err(io_err(&card_path))?;
    let card: ModelCard = serde_json::from_str(&text).map_err(|e| content(&card_path, e))?;
    if card.format_version != CARD_VERSION {
        return Err(content(
            &card_path,
            format!("model card format {} (this build reads {CARD_VERSION})", card.format_version),
        ));
    }
    let weights = dir.join(WEIGHTS_FILE);
    let bytes = std::fs::read(&weights).map_err(io_err(&weights))?;
    let tensors = tensors_from_bytes(&bytes).map_err(|e| content(&weights, e))?;
    let mut regressor = Regressor::from_parts(&tensors, &card.regressor).map_err(|e| content(&weights, e))?;
    regressor.set_precision(card.inference_precision).map_err(|e| content(&card_path, e))?;
    Ok(LoadedModel { regressor, card })
}

/// What a checkpoint's `state.json` says.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CheckpointState {
    /// SHA-256 of the training and validation rows; a checkpoint only resumes the same data.
    pub data_sha256: String,
    /// The settings it was trained with; a checkpoint only resumes the same settings.
    pub config: MlpConfig,
    /// The trainer's bookkeeping.
    pub trainer: TrainerState,
    /// The tensor file (in the checkpoint folder) holding network, optimizer and best weights.
    pub tensors: String,
}

/// Writes a checkpoint: the tensors under a new name, then the state naming them, then
/// removes older tensor files.
pub fn write_checkpoint(
    model_dir: &Path,
    tensors: &[(String, Tensor)],
    mut state: CheckpointState,
) -> Result<(), ModelFileError> {
    let dir = model_dir.join(CHECKPOINT_DIR);
    std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
    let name = format!("epoch-{:06}.safetensors", state.trainer.epoch);
    let path = dir.join(&name);
    write_atomically(&path, &safetensors_bytes(tensors).map_err(|e| content(&path, e))?)?;
    state.tensors = name.clone();
    let state_path = dir.join(CHECKPOINT_STATE);
    write_atomically(&state_path, &serde_json::to_vec_pretty(&state).map_err(|e| content(&state_path, e))?)?;
    for entry in std::fs::read_dir(&dir).map_err(io_err(&dir))?.flatten() {
        let n = entry.file_name().to_string_lossy().to_string();
        if n.starts_with("epoch-") && n != name {
            let _ = std::fs::remove_file(entry.path());
        }
    }
    Ok(())
}

/// A checkpoint read back: its tensors by name and its state.
pub type Checkpoint = (HashMap<String, Tensor>, CheckpointState);

/// Reads the checkpoint in `model_dir`, if there is one.
pub fn read_checkpoint(model_dir: &Path) -> Result<Option<Checkpoint>, ModelFileError> {
    let state_path = model_dir.join(CHECKPOINT_DIR).join(CHECKPOINT_STATE);
    let text = match std::fs::read_to_string(&state_path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io_err(&state_path)(e)),
    };
    let state: CheckpointState = serde_json::from_str(&text).map_err(|e| content(&state_path, e))?;
    let path: PathBuf = model_dir.join(CHECKPOINT_DIR).join(&state.tensors);
    let bytes = std::fs::read(&path).map_err(io_err(&path))?;
    Ok(Some((tensors_from_bytes(&bytes).map_err(|e| content(&path, e))?, state)))
}

/// Removes the checkpoint folder once the final model is written.
pub fn remove_checkpoint(model_dir: &Path) -> Result<(), ModelFileError> {
    let dir = model_dir.join(CHECKPOINT_DIR);
    match std::fs::remove_dir_all(&dir) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(io_err(&dir)(e)),
    }
}
