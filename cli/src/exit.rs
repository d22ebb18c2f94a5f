//! The exit codes of `stretchcap`, documented in the README: a script tells a typo from a
//! missing file, a refusal, a service that is not there and a failure.

use std::process::ExitCode;

/// Why a command ended without success.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// 1: the command ran and failed (bad input, a failed step).
    Failed = 1,
    /// 2: the command line is wrong (clap's own code for usage errors).
    Usage = 2,
    /// 3: a file, session or id that was named does not exist.
    NotFound = 3,
    /// 4: the service refused the request (conflict, no space, unauthorized, bad request).
    Refused = 4,
    /// 5: the service or device cannot be reached.
    Unreachable = 5,
    /// 6: `ctl status`: the service answers, degraded.
    Degraded = 6,
}

/// An error that says which exit code it ends the program with.
#[derive(Debug)]
pub struct Coded {
    /// The code.
    pub exit: Exit,
    /// What went wrong.
    pub message: String,
}

impl std::fmt::Display for Coded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Coded {}

/// `message` as an error that exits with `exit`.
pub fn coded(exit: Exit, message: impl Into<String>) -> anyhow::Error {
    Coded { exit, message: message.into() }.into()
}

/// The exit code for `e`: a [`Coded`] anywhere in its chain, else `NotFound` for a missing
/// file, else `Failed`.
pub fn code_of(e: &anyhow::Error) -> Exit {
    for cause in e.chain() {
        if let Some(c) = cause.downcast_ref::<Coded>() {
            return c.exit;
        }
    }
    let missing = e
        .chain()
        .filter_map(|c| c.downcast_ref::<std::io::Error>())
        .any(|io| io.kind() == std::io::ErrorKind::NotFound);
    if missing { Exit::NotFound } else { Exit::Failed }
}

impl From<Exit> for ExitCode {
    fn from(e: Exit) -> ExitCode {
        ExitCode::from(e as u8)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use anyhow::Context;

    #[test]
    fn a_code_survives_context_and_a_missing_file_is_not_found() {
        let e = Err::<(), _>(coded(Exit::Refused, "409")).context("ctl start").unwrap_err();
        assert_eq!(code_of(&e), Exit::Refused);
        let io = std::fs::read("/no/such/file").context("reading the config").unwrap_err();
        assert_eq!(code_of(&io), Exit::NotFound);
        assert_eq!(code_of(&anyhow::anyhow!("bad")), Exit::Failed);
    }
}
