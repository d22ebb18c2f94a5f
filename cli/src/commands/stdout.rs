//! Printing a command's result to stdout as one write. A reader that has gone away
//! (`stretchcap inspect S | head -3`) ends the command quietly, as it would for any Unix
//! tool, instead of a panic from `println!`.

use std::io::Write;

/// Writes `text` to stdout; a closed pipe is not an error.
pub fn emit(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}

/// `--json`: print exactly one JSON document on stdout instead of the text.
#[derive(clap::Args, Debug, Clone, Copy, Default)]
pub struct JsonFlag {
    /// Print the result as one JSON document on stdout (nothing else goes to stdout).
    #[arg(long)]
    pub json: bool,
}

/// Writes `value` as pretty JSON and a newline.
pub fn emit_json(value: &impl serde::Serialize) -> anyhow::Result<()> {
    emit(&format!("{}\n", serde_json::to_string_pretty(value)?))
}
