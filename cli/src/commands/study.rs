//! `stretchcap study predictors|sessions|interpolation`: the paper's tables on simulated
//! sessions.

use stretchcap_workflows::study::{
    InterpolationArgs, PredictorArgs, SessionsArgs, Studied, interpolation, predictors, sessions_study,
};

use crate::progress::Bars;

/// The studies.
#[derive(clap::Subcommand, Debug)]
pub enum StudyCommand {
    /// MLP vs linear regression vs RBF SVR per scenario (the paper's Table 2).
    Predictors(PredictorArgs),
    /// The MLP trained on one donning, tested in session and on new donnings (Sec. 6).
    Sessions(SessionsArgs),
    /// The wrist MLP trained without the frames whose angle lies in [γ, β] (Table 3).
    Interpolation(InterpolationArgs),
}

/// The command line as typed, for the table's head.
fn command_line() -> String {
    let args: Vec<String> = std::env::args().skip(1).collect();
    format!("stretchcap {}", args.join(" "))
}

/// Runs a study and prints its table.
pub fn run(cmd: StudyCommand) -> anyhow::Result<()> {
    let notes = Bars::new(false);
    let Studied { markdown, path, json } = match cmd {
        StudyCommand::Predictors(mut a) => {
            a.common.command = command_line();
            predictors(&a, &notes)?
        }
        StudyCommand::Sessions(mut a) => {
            a.common.command = command_line();
            sessions_study(&a, &notes)?
        }
        StudyCommand::Interpolation(mut a) => {
            a.common.command = command_line();
            interpolation(&a, &notes)?
        }
    };
    println!("{markdown}");
    println!("written to {} and {}", path.display(), json.display());
    Ok(())
}
