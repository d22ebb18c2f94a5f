//! `stretchcap config check FILE`.

use std::path::PathBuf;

use super::stdout::{JsonFlag, emit, emit_json};

/// `config` subcommands.
#[derive(clap::Subcommand, Debug)]
pub enum ConfigCommand {
    /// Validate a session configuration and print it resolved (defaults filled in).
    Check {
        /// The TOML file.
        file: PathBuf,
        #[command(flatten)]
        json: JsonFlag,
    },
}

/// Runs a `config` subcommand.
pub fn run(cmd: ConfigCommand) -> anyhow::Result<()> {
    match cmd {
        ConfigCommand::Check { file, json } => {
            let config = stretchcap_settings::load(&file)?;
            if json.json {
                return emit_json(&serde_json::json!({"file": file, "ok": true, "resolved": config.to_json()}));
            }
            emit(&format!("{}: ok\n{}\n", file.display(), serde_json::to_string_pretty(&config.to_json())?))
        }
    }
}
