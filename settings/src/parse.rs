//! Reading, resolving and validating a configuration file.

use std::path::{Path, PathBuf};

use crate::error::ConfigError;
use crate::model::{BoardSource, KNOWN_STAGES, MocapSource, SessionConfig};

/// Reads, resolves and validates the configuration at `path`.
pub fn load(path: &Path) -> Result<SessionConfig, ConfigError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| ConfigError::Read { file: path.to_path_buf(), source })?;
    let mut config = parse_str(&text, path)?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    resolve_paths(&mut config, &base);
    validate(&config, path)?;
    Ok(config)
}

/// Parses `text` (read from `file`, used in error messages) without resolving paths.
pub fn parse_str(text: &str, file: &Path) -> Result<SessionConfig, ConfigError> {
    parse_toml(text, file)
}

/// Reads and parses any TOML file of ours (a scenario, a corrections file) into `T`, with
/// errors that name the file, line, column and key.
pub fn load_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| ConfigError::Read { file: path.to_path_buf(), source })?;
    parse_toml(&text, path)
}

/// Parses `text` (read from `file`) into `T`, with errors that name the line, column and key.
pub fn parse_toml<T: serde::de::DeserializeOwned>(text: &str, file: &Path) -> Result<T, ConfigError> {
    let invalid = |span: Option<std::ops::Range<usize>>, key: String, message: String| {
        let (line, column) = span.map_or((1, 1), |s| line_col(text, s.start));
        ConfigError::Invalid { file: file.to_path_buf(), line, column, key, message }
    };
    let de =
        toml::Deserializer::parse(text).map_err(|e| invalid(e.span(), "(syntax)".into(), e.message().to_string()))?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let key = match e.path().to_string() {
            p if p == "." || p.is_empty() => "(top level)".to_string(),
            p => p,
        };
        let inner = e.into_inner();
        invalid(inner.span(), key, inner.message().to_string())
    })
}

/// 1-based line and column of byte `offset` in `text`.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

fn absolute(base: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() { p.to_path_buf() } else { base.join(p) }
}

fn resolve_paths(config: &mut SessionConfig, base: &Path) {
    config.session.output_dir = absolute(base, &config.session.output_dir);
    if let Some(layout) = &config.session.layout {
        config.session.layout = Some(absolute(base, layout));
    }
    if let Some(BoardSource::Replay { session }) = &mut config.sources.board {
        *session = absolute(base, session);
    }
    if let Some(model) = &config.serve.model {
        config.serve.model = Some(absolute(base, model));
    }
    match &mut config.sources.mocap {
        Some(MocapSource::Replay { session }) => *session = absolute(base, session),
        Some(MocapSource::C3d { file }) => *file = absolute(base, file),
        _ => {}
    }
}

fn validate(config: &SessionConfig, file: &Path) -> Result<(), ConfigError> {
    let value =
        |key: &str, message: String| ConfigError::Value { file: file.to_path_buf(), key: key.to_string(), message };
    if config.session.name.trim().is_empty() {
        return Err(value("session.name", "must not be empty".into()));
    }
    if config.session.name.contains(['/', '\\']) {
        return Err(value("session.name", "must not contain path separators".into()));
    }
    if let Some(layout) = &config.session.layout
        && !layout.is_file()
    {
        return Err(value("session.layout", format!("no such file: {}", layout.display())));
    }
    if config.flush.rows == 0 {
        return Err(value("flush.rows", "must be at least 1".into()));
    }
    if config.flush.interval_ms == 0 {
        return Err(value("flush.interval_ms", "must be at least 1 ms".into()));
    }
    if config.flush.segment_rows < config.flush.rows as u64 {
        return Err(value("flush.segment_rows", "must be at least flush.rows".into()));
    }
    if config.flush.max_pending_rows < config.flush.rows {
        return Err(value("flush.max_pending_rows", "must be at least flush.rows".into()));
    }
    for (name, stage) in &config.stages {
        if !KNOWN_STAGES.contains(&name.as_str()) {
            return Err(value(
                &format!("stages.{name}"),
                format!("unknown stage; known stages: {}", KNOWN_STAGES.join(", ")),
            ));
        }
        if stage.mailbox == 0 {
            return Err(value(&format!("stages.{name}.mailbox"), "must be at least 1".into()));
        }
    }
    if config.serve.listen.parse::<std::net::SocketAddr>().is_err() {
        return Err(value("serve.listen", format!("{:?} is not an address like 127.0.0.1:7878", config.serve.listen)));
    }
    for (key, ms) in [
        ("serve.http_header_timeout_ms", config.serve.http_header_timeout_ms),
        ("serve.http_request_timeout_ms", config.serve.http_request_timeout_ms),
    ] {
        if ms == 0 {
            return Err(value(key, "must be at least 1 ms".into()));
        }
    }
    if !(0.5..=60.0).contains(&config.serve.rezero_s) {
        return Err(value("serve.rezero_s", format!("{} s: use 0.5 to 60", config.serve.rezero_s)));
    }
    if config.serve.http_max_connections == 0 {
        return Err(value("serve.http_max_connections", "must be at least 1".into()));
    }
    if let Some(view) = &config.serve.view
        && view.parse::<std::net::SocketAddr>().is_err()
    {
        return Err(value("serve.view", format!("{view:?} is not an address like 127.0.0.1:8080")));
    }
    if let Some(e) = &config.emulators {
        if !(e.speed > 0.0 && e.speed.is_finite()) {
            return Err(value("emulators.speed", "must be a positive number".into()));
        }
        if !(e.run_s > 0.0 && e.run_s.is_finite()) {
            return Err(value("emulators.run_s", "must be a positive number of seconds".into()));
        }
        if let Some(m) = &e.mocap_multicast
            && !m.parse::<std::net::SocketAddrV4>().is_ok_and(|a| a.ip().is_multicast())
        {
            return Err(value(
                "emulators.mocap_multicast",
                format!("{m:?} is not a multicast group and port like 239.255.42.99:1511"),
            ));
        }
        if !matches!(config.sources.board, Some(BoardSource::Serial { .. })) {
            return Err(value(
                "emulators",
                "needs [sources.board] kind = \"serial\": its port is the emulator's pty link".into(),
            ));
        }
    }
    if let Some(a) = &config.archive {
        if a.url.trim().is_empty() {
            return Err(value("archive.url", "must not be empty".into()));
        }
        if !(a.retry_s > 0.0 && a.retry_s.is_finite()) {
            return Err(value("archive.retry_s", "must be a positive number of seconds".into()));
        }
        if !(a.retry_max_s >= a.retry_s && a.retry_max_s.is_finite()) {
            return Err(value("archive.retry_max_s", "must be a number of seconds at least retry_s".into()));
        }
    }
    if let Some(BoardSource::Serial { port, baud }) = &config.sources.board {
        if port.is_empty() {
            return Err(value("sources.board.port", "must not be empty".into()));
        }
        if *baud == 0 {
            return Err(value("sources.board.baud", "must be positive".into()));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{FullQueue, RestartPolicyConfig};

    const GOOD: &str = r#"
[session]
name = "wrist"
output_dir = "out"

[flush]
interval_ms = 50

[sources.board]
kind = "serial"
port = "/dev/ttyACM0"

[sources.mocap]
kind = "natnet"
server = "127.0.0.1"

[stages.synchronizer]
mailbox = 64
restart = "transient"
on_full = "drop_newest"
"#;

    fn parse(text: &str) -> Result<SessionConfig, ConfigError> {
        parse_str(text, Path::new("lab.toml"))
    }

    #[test]
    fn parses_with_defaults() {
        let c = match parse(GOOD) {
            Ok(c) => c,
            Err(e) => panic!("{e}"),
        };
        assert_eq!(c.flush.interval_ms, 50);
        assert_eq!(c.flush.rows, 4096);
        assert_eq!(c.sources.board, Some(BoardSource::Serial { port: "/dev/ttyACM0".into(), baud: 115_200 }));
        let sync = c.stage("synchronizer");
        assert_eq!(
            (sync.mailbox, sync.restart, sync.on_full),
            (64, RestartPolicyConfig::Transient, FullQueue::DropNewest)
        );
        assert_eq!(c.stage("board").mailbox, 256);
    }

    #[test]
    fn unknown_key_names_file_line_and_key() {
        let text = GOOD.replace("interval_ms = 50", "interval_ms = 50\nintervall = 3");
        let err = match parse(&text) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("accepted an unknown key"),
        };
        assert!(err.starts_with("lab.toml:8:"), "{err}");
        assert!(err.contains("flush"), "{err}");
        assert!(err.contains("intervall"), "{err}");
    }

    #[test]
    fn wrong_type_names_the_key() {
        let text = GOOD.replace("mailbox = 64", "mailbox = \"lots\"");
        let err = match parse(&text) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("accepted a string mailbox"),
        };
        assert!(err.contains("stages.synchronizer.mailbox"), "{err}");
        assert!(err.contains("lab.toml:"), "{err}");
    }

    #[test]
    fn unknown_source_kind_is_refused() {
        let text = GOOD.replace("kind = \"serial\"", "kind = \"bluetooth\"");
        let err = match parse(&text) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("accepted"),
        };
        assert!(err.contains("sources.board"), "{err}");
        assert!(err.contains("bluetooth"), "{err}");
    }

    #[test]
    fn syntax_error_has_a_position() {
        let err = match parse("[session\nname = 1") {
            Err(ConfigError::Invalid { line, .. }) => line,
            other => panic!("{other:?}"),
        };
        assert_eq!(err, 1);
    }

    #[test]
    fn values_are_validated() {
        let tmp = match tempfile::tempdir() {
            Ok(t) => t,
            Err(e) => panic!("{e}"),
        };
        let cases = [
            ("interval_ms = 50", "interval_ms = 0", "flush.interval_ms"),
            ("[stages.synchronizer]", "[stages.synchroniser]", "stages.synchroniser"),
            ("mailbox = 64", "mailbox = 0", "stages.synchronizer.mailbox"),
            ("output_dir = \"out\"", "output_dir = \"out\"\nlayout = \"missing.toml\"", "session.layout"),
        ];
        for (from, to, key) in cases {
            let path = tmp.path().join("c.toml");
            if let Err(e) = std::fs::write(&path, GOOD.replace(from, to)) {
                panic!("{e}");
            }
            match load(&path) {
                Err(ConfigError::Value { key: k, .. }) => assert_eq!(k, key),
                other => panic!("{key}: {other:?}"),
            }
        }
    }

    #[test]
    fn relative_paths_resolve_against_the_config_file() {
        let tmp = match tempfile::tempdir() {
            Ok(t) => t,
            Err(e) => panic!("{e}"),
        };
        let path = tmp.path().join("c.toml");
        if let Err(e) = std::fs::write(&path, GOOD) {
            panic!("{e}");
        }
        let c = match load(&path) {
            Ok(c) => c,
            Err(e) => panic!("{e}"),
        };
        assert_eq!(c.session.output_dir, tmp.path().join("out"));
    }
}
