//! What a workflow reports, drawn for a person: progress bars on a terminal, and plain
//! lines on stderr where the bars would be hidden.

use std::io::Write;
use std::sync::Mutex;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};
use stretchcap_workflows::Observer;

/// Draws a workflow's steps on stderr (nothing but notes when `quiet`).
pub struct Bars {
    quiet: bool,
    bar: Mutex<Option<ProgressBar>>,
}

impl Bars {
    /// Bars, unless `quiet`.
    pub fn new(quiet: bool) -> Bars {
        Bars { quiet, bar: Mutex::new(None) }
    }

    fn bar(&self) -> std::sync::MutexGuard<'_, Option<ProgressBar>> {
        self.bar.lock().unwrap_or_else(|p| p.into_inner())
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
        let b = ProgressBar::new_spinner()
            .with_style(style("{spinner} {msg} ({elapsed})", ProgressStyle::default_spinner()));
        b.set_message(match seconds {
            Some(s) => format!("{what}, {s:.0} s"),
            None => what.to_string(),
        });
        b.enable_steady_tick(Duration::from_millis(120));
        *self.bar() = Some(b);
    }

    fn end(&self, what: &str, ok: bool, took_s: f64) {
        if let Some(b) = self.bar().take() {
            if ok {
                b.finish_with_message(format!("{what}: done in {took_s:.0} s"));
            } else {
                b.abandon_with_message(format!("{what}: failed after {took_s:.0} s"));
            }
        }
    }

    fn progress(&self, done: u64, of: u64, message: &str) {
        if self.quiet {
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
