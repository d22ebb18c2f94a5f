//! `stretchcap study predictors|sessions|interpolation|calibration|drift`: the paper's tables
//! (and the calibration table) on simulated sessions.

use anyhow::Context;
use stretchcap_workflows::study::{
    CalibrationArgs, DriftArgs, InterpolationArgs, PredictorArgs, SessionsArgs, Studied, calibration_study,
    drift_study, interpolation, predictors, sessions_study,
};

use super::stdout::{emit, emit_json};
use crate::progress::Bars;

/// `study`'s arguments.
#[derive(clap::Args, Debug)]
pub struct StudyArgs {
    #[command(subcommand)]
    command: StudyCommand,
    /// Print the table's JSON (`command`, `rows`) and where both files went, as one JSON
    /// document on stdout, instead of the Markdown.
    #[arg(long, global = true)]
    json: bool,
}

/// The studies.
#[derive(clap::Subcommand, Debug)]
pub enum StudyCommand {
    /// MLP vs linear regression vs RBF SVR per scenario (the paper's Table 2).
    Predictors(PredictorArgs),
    /// The MLP trained on one donning, tested in session and on new donnings (Sec. 6).
    Sessions(SessionsArgs),
    /// The wrist MLP trained without the frames whose angle lies in [γ, β] (Table 3).
    Interpolation(InterpolationArgs),
    /// The out-of-session takes of `study sessions`, uncalibrated, calibrated from a rest
    /// take, and calibrated from 5–30 s of a labeled take.
    Calibration(CalibrationArgs),
    /// A long take with the baseline drift on, its first and last minutes scored with the
    /// reconstructor's drift tracking off and on.
    Drift(DriftArgs),
}

/// The command line as typed, for the table's head.
fn command_line() -> String {
    let args: Vec<String> = std::env::args().skip(1).collect();
    format!("stretchcap {}", args.join(" "))
}

/// Runs a study and prints its table.
pub fn run(StudyArgs { command: cmd, json: as_json }: StudyArgs) -> anyhow::Result<()> {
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
        StudyCommand::Calibration(mut a) => {
            a.common.command = command_line();
            calibration_study(&a, &notes)?
        }
        StudyCommand::Drift(mut a) => {
            a.common.command = command_line();
            drift_study(&a, &notes)?
        }
    };
    if as_json {
        let text = std::fs::read_to_string(&json).with_context(|| format!("reading {}", json.display()))?;
        let mut table: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("{}: not JSON", json.display()))?;
        if let Some(fields) = table.as_object_mut() {
            fields.insert("markdown_path".into(), serde_json::json!(path));
            fields.insert("json_path".into(), serde_json::json!(json));
        }
        return emit_json(&table);
    }
    emit(&format!("{markdown}\nwritten to {} and {}\n", path.display(), json.display()))
}
