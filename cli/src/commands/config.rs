//! `stretchcap config check FILE`.

use std::path::PathBuf;

/// `config` subcommands.
#[derive(clap::Subcommand, Debug)]
pub enum ConfigCommand {
    /// Validate a session configuration and print it resolved (defaults filled in).
    Check {
        /// The TOML file.
        file: PathBuf,
    },
}

/// Runs a `config` subcommand.
pub fn run(cmd: ConfigCommand) -> anyhow::Result<()> {
    match cmd {
        ConfigCommand::Check { file } => {
            let config = stretchcap_settings::load(&file)?;
            println!("{}: ok", file.display());
            println!("{}", serde_json::to_string_pretty(&config.to_json())?);
            Ok(())
        }
    }
}
