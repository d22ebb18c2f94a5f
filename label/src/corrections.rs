//! A user's corrections, applied before a re-run (the paper's manual inspection step).
//!
//! ```toml
//! [[split]]          # frames from `frame` on become a new piece
//! track = 1043
//! frame = 5120
//!
//! [[pin]]            # the piece of `track` holding `frame` (every piece without `frame`)
//! track = 1044       # goes to layout marker `marker`
//! marker = 7
//!
//! [[reject]]         # the piece holding `frame` (every piece without it) is dropped
//! track = 1099
//! ```

use serde::{Deserialize, Serialize};

/// Split a track at a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Split {
    /// The mocap track id.
    pub track: i32,
    /// The first frame of the new piece.
    pub frame: usize,
}

/// Pin a track to a marker.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pin {
    /// The mocap track id.
    pub track: i32,
    /// The layout marker (index into the layout's markers).
    pub marker: usize,
    /// Only the piece holding this frame.
    pub frame: Option<usize>,
}

/// Reject a track.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reject {
    /// The mocap track id.
    pub track: i32,
    /// Only the piece holding this frame.
    pub frame: Option<usize>,
}

/// Every correction of a session.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Corrections {
    /// Splits.
    #[serde(default)]
    pub split: Vec<Split>,
    /// Pins.
    #[serde(default)]
    pub pin: Vec<Pin>,
    /// Rejections.
    #[serde(default)]
    pub reject: Vec<Reject>,
}

/// A corrections file that could not be read.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {message}")]
pub struct CorrectionsError {
    /// The file.
    pub file: String,
    /// What is wrong (with line and column from the TOML parser).
    pub message: String,
}

impl Corrections {
    /// Parses corrections TOML; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Corrections, CorrectionsError> {
        toml::from_str(text).map_err(|e| CorrectionsError { file: file.to_string(), message: e.to_string() })
    }

    /// Whether a correction names track `track` (`frame` picks the piece) in `list`.
    pub(crate) fn applies(track: i32, frame: Option<usize>, piece_track: i32, first: usize, last: usize) -> bool {
        track == piece_track && frame.is_none_or(|f| (first..=last).contains(&f))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_names_bad_fields() {
        let c = Corrections::from_toml(
            "[[split]]\ntrack = 4\nframe = 100\n[[pin]]\ntrack = 5\nmarker = 2\n[[reject]]\ntrack = 6\nframe = 7\n",
            "c.toml",
        )
        .unwrap();
        assert_eq!(c.split, vec![Split { track: 4, frame: 100 }]);
        assert_eq!(c.pin, vec![Pin { track: 5, marker: 2, frame: None }]);
        assert_eq!(c.reject, vec![Reject { track: 6, frame: Some(7) }]);
        let e = Corrections::from_toml("[[pin]]\ntrack = 5\nvertex = 2\n", "d.toml").unwrap_err().to_string();
        assert!(e.starts_with("d.toml:") && e.contains("vertex"), "{e}");
    }
}
