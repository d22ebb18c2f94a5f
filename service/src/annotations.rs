//! A session's annotations (subject, placement photo, notes), kept next to its manifest in
//! `annotations.json` and replaced atomically.

use std::path::Path;

use crate::ServiceError;

/// The file a session's annotations live in.
pub const ANNOTATIONS_FILE: &str = "annotations.json";

pub use stretchcap_api::Annotations;

/// The annotations of the session at `dir` (none yet: empty).
pub fn read_annotations(dir: &Path) -> Result<Annotations, ServiceError> {
    let path = dir.join(ANNOTATIONS_FILE);
    match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str(&text).map_err(|source| ServiceError::Json {
            what: format!("{}: not valid annotations", path.display()),
            source,
        }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Annotations::default()),
        Err(source) => Err(ServiceError::Io { what: format!("reading {}", path.display()), source }),
    }
}

/// Writes the annotations of the session at `dir` (a temporary file renamed over the old).
pub fn write_annotations(dir: &Path, a: &Annotations) -> Result<(), ServiceError> {
    let path = dir.join(ANNOTATIONS_FILE);
    let tmp = dir.join(format!(".{ANNOTATIONS_FILE}.tmp"));
    let bytes = serde_json::to_vec_pretty(a)
        .map_err(|source| ServiceError::Json { what: format!("encoding {}", path.display()), source })?;
    std::fs::write(&tmp, bytes)
        .map_err(|source| ServiceError::Io { what: format!("writing {}", tmp.display()), source })?;
    std::fs::rename(&tmp, &path)
        .map_err(|source| ServiceError::Io { what: format!("replacing {}", path.display()), source })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn annotations_merge_and_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(read_annotations(dir.path()).unwrap(), Annotations::default());
        let mut a = Annotations { subject: Some("P3".into()), notes: Some("left arm".into()), ..Default::default() };
        a.merge(Annotations { notes: Some("right arm".into()), ..Default::default() });
        write_annotations(dir.path(), &a).unwrap();
        let back = read_annotations(dir.path()).unwrap();
        assert_eq!(back.subject.as_deref(), Some("P3"));
        assert_eq!(back.notes.as_deref(), Some("right arm"));
        std::fs::write(dir.path().join(ANNOTATIONS_FILE), "{\"subjekt\": 1}").unwrap();
        let e = read_annotations(dir.path()).unwrap_err();
        assert!(format!("{e:#}").contains("annotations.json"), "{e:#}");
    }
}
