//! What a workflow reports, drawn for a person: progress bars on a terminal, and plain
//! lines on stderr where the bars would be hidden (CI, a lab's job runner, a log file):
//! one line per step begun and ended, and progress at most every [`PLAIN_EVERY`].

use std::io::{IsTerminal, Write};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use stretchcap_workflows::Observer;

/// How often a plain (not a terminal) stderr gets a progress line.
pub const PLAIN_EVERY: Duration = Duration::from_secs(5);

/// Draws a workflow's steps on stderr (nothing but notes when `quiet`).
pub struct Bars {
    quiet: bool,
    bar: Mutex<Option<ProgressBar>>,
    /// On a plain stderr: when the last progress line was printed.
    plain: Option<Mutex<Option<Instant>>>,
}

impl Bars {
    /// Bars, unless `quiet`; plain lines when stderr is not a terminal.
    pub fn new(quiet: bool) -> Bars {
        let plain = (!std::io::stderr().is_terminal()).then(|| Mutex::new(None));
        Bars { quiet, bar: Mutex::new(None), plain }
    }

    fn bar(&self) -> std::sync::MutexGuard<'_, Option<ProgressBar>> {
        self.bar.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// On a plain stderr, prints `line` if [`PLAIN_EVERY`] has passed since the last one
    /// (or `force`); returns whether stderr is plain.
    fn plain_line(&self, line: &str, force: bool) -> bool {
        let Some(last) = &self.plain else { return false };
        let mut last = last.lock().unwrap_or_else(|p| p.into_inner());
        if force || last.is_none_or(|t| t.elapsed() >= PLAIN_EVERY) {
            eprintln!("{line}");
            *last = Some(Instant::now());
        }
        true
    }
}

fn style(template: &str, fallback: ProgressStyle) -> ProgressStyle {
    ProgressStyle::with_template(template).unwrap_or(fallback)
}

impl Observer for Bars {
    fn note(&self, line: &str) {
        match self.bar().as_ref() {
            Some(b) => b.println(line),
            None => eprintln!("{line}"),
        }
    }

    fn status(&self, line: &str) {
        if self.quiet {
            return;
        }
        if self.plain.is_some() {
            // A status line is redrawn in place on a terminal; plain, one every few seconds.
            if !line.is_empty() {
                self.plain_line(line, false);
            }
            return;
        }
        if line.is_empty() {
            eprintln!();
        } else {
            eprint!("\r{line}   ");
            let _ = std::io::stderr().flush();
        }
    }

    fn begin(&self, what: &str, seconds: Option<f64>) {
        if self.quiet {
            return;
        }
        let message = match seconds {
            Some(s) => format!("{what}, {s:.0} s"),
            None => what.to_string(),
        };
        if self.plain_line(&format!("{message} ..."), true) {
            return;
        }
        let b = ProgressBar::new_spinner()
            .with_style(style("{spinner} {msg} ({elapsed})", ProgressStyle::default_spinner()));
        b.set_message(message);
        b.enable_steady_tick(Duration::from_millis(120));
        *self.bar() = Some(b);
    }

    fn end(&self, what: &str, ok: bool, took_s: f64) {
        if !self.quiet && self.plain.is_some() {
            let outcome = if ok { "done in" } else { "failed after" };
            self.plain_line(&format!("{what}: {outcome} {took_s:.0} s"), true);
            return;
        }
        if let Some(b) = self.bar().take() {
            if ok {
                b.finish_with_message(format!("{what}: done in {took_s:.0} s"));
            } else {
                b.abandon_with_message(format!("{what}: failed after {took_s:.0} s"));
            }
        }
    }

    fn progress(&self, done: u64, of: u64, message: &str) {
        if self.quiet || self.plain_line(&format!("{done}/{of} {message}"), done == of) {
            return;
        }
        let mut slot = self.bar();
        let b = slot.get_or_insert_with(|| {
            ProgressBar::new(of)
                .with_style(style("[{bar:30}] {pos}/{len} {msg} ({elapsed})", ProgressStyle::default_bar()))
        });
        b.set_length(of);
        b.set_position(done);
        b.set_message(message.to_string());
    }
}

impl Drop for Bars {
    fn drop(&mut self) {
        if let Some(b) = self.bar().take() {
            b.finish_and_clear();
        }
    }
}
