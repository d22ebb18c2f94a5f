//! Where an archive lives: a local folder or an object store, and the URL of each table.

use std::collections::HashMap;
use std::path::Path;

use url::Url;

use crate::error::{ArchiveError, Result};

/// The folder under an archive's root that holds one table per stream.
pub const STREAMS_DIR: &str = "streams";
/// The catalog table's name: one row per pushed session.
pub const SESSIONS_TABLE: &str = "sessions";

/// An archive's root: `file://` (a local folder, also given as a plain path) or `s3://`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Archive {
    root: Url,
    options: HashMap<String, String>,
}

impl Archive {
    /// Parses `--to URL`: a plain path (relative to the working directory), `file://...` or
    /// `s3://bucket/prefix`. Any other scheme is refused by name.
    pub fn parse(given: &str) -> Result<Archive> {
        let err = |detail: String| ArchiveError::Location { url: given.to_string(), detail };
        if given.trim().is_empty() {
            return Err(err("empty".into()));
        }
        let root = match Url::parse(given) {
            Ok(url) if url.scheme().len() > 1 => url,
            // No scheme (or a Windows drive letter): a local path.
            _ => {
                let path = Path::new(given);
                let abs = if path.is_absolute() {
                    path.to_path_buf()
                } else {
                    std::env::current_dir()
                        .map_err(|e| err(format!("resolving the working directory: {e}")))?
                        .join(path)
                };
                Url::from_directory_path(&abs).map_err(|()| err("not a usable local path".into()))?
            }
        };
        match root.scheme() {
            // Made by the first push (the store creates a table's folders as it writes).
            "file" => {
                root.to_file_path().map_err(|()| err("not a local path".into()))?;
            }
            "s3" | "s3a" => {
                if root.host_str().is_none_or(str::is_empty) {
                    return Err(err("an s3 URL needs a bucket: s3://BUCKET/PREFIX".into()));
                }
            }
            other => {
                return Err(err(format!("the `{other}` scheme is not supported (a local folder, file:// or s3://)")));
            }
        }
        Ok(Archive { root: with_trailing_slash(root), options: HashMap::new() })
    }

    /// Storage options handed to the object store (e.g. `AWS_ENDPOINT_URL`,
    /// `AWS_ALLOW_HTTP`); the environment's `AWS_*` variables are read as well.
    pub fn with_options(mut self, options: HashMap<String, String>) -> Archive {
        self.options = options;
        self
    }

    /// The root URL, ending in `/`.
    pub fn root(&self) -> &Url {
        &self.root
    }

    /// The storage options.
    pub fn options(&self) -> &HashMap<String, String> {
        &self.options
    }

    /// The table of stream `name`.
    pub fn stream_table(&self, name: &str) -> Result<Url> {
        self.join(&format!("{STREAMS_DIR}/{name}/"))
    }

    /// The sessions table.
    pub fn sessions_table(&self) -> Result<Url> {
        self.join(&format!("{SESSIONS_TABLE}/"))
    }

    fn join(&self, rel: &str) -> Result<Url> {
        self.root
            .join(rel)
            .map_err(|e| ArchiveError::Location { url: self.root.to_string(), detail: format!("joining `{rel}`: {e}") })
    }
}

fn with_trailing_slash(mut url: Url) -> Url {
    if !url.path().ends_with('/') {
        let path = format!("{}/", url.path());
        url.set_path(&path);
    }
    url
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plain_path_is_a_local_folder_and_tables_sit_under_it() {
        let dir = tempfile::tempdir().unwrap();
        let a = Archive::parse(dir.path().join("lab").to_str().unwrap()).unwrap();
        assert_eq!(a.root().scheme(), "file");
        assert!(a.stream_table("raw_serial").unwrap().path().ends_with("/lab/streams/raw_serial/"));
        assert!(a.sessions_table().unwrap().path().ends_with("/lab/sessions/"));
    }

    #[test]
    fn s3_needs_a_bucket_and_other_schemes_are_refused_by_name() {
        let a = Archive::parse("s3://bucket/lab").unwrap();
        assert_eq!(a.stream_table("x").unwrap().as_str(), "s3://bucket/lab/streams/x/");
        let e = Archive::parse("s3:///lab").unwrap_err().to_string();
        assert!(e.contains("bucket"), "{e}");
        let e = Archive::parse("ftp://host/x").unwrap_err().to_string();
        assert!(e.contains("`ftp` scheme"), "{e}");
        assert!(Archive::parse("").is_err());
    }
}
