//! How a long step reports what it is doing, so that the binary can draw progress bars on a
//! terminal (or print lines elsewhere) and a test or a library caller can stay quiet.

/// Hears of a workflow's progress; every method does nothing unless overridden.
pub trait Observer: Send + Sync {
    /// A line for the person running the step (an address to open, a fallback taken).
    fn note(&self, _line: &str) {}
    /// The live status line of a recording, about once a second; an empty line ends it.
    fn status(&self, _line: &str) {}
    /// A step of a chained workflow begins; `seconds`: how long it records, if it does.
    fn begin(&self, _what: &str, _seconds: Option<f64>) {}
    /// The step begun last ended, well or not, after `took_s` seconds.
    fn end(&self, _what: &str, _ok: bool, _took_s: f64) {}
    /// Progress within a step: `done` of `of`, with a short message.
    fn progress(&self, _done: u64, _of: u64, _message: &str) {}
}

/// An observer that hears nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct Quiet;

impl Observer for Quiet {}

/// Runs `f` as the step `what`, telling `observer` when it begins and ends.
pub fn step<T>(
    observer: &dyn Observer,
    what: &str,
    seconds: Option<f64>,
    f: impl FnOnce() -> crate::Result<T>,
) -> crate::Result<T> {
    observer.begin(what, seconds);
    let started = std::time::Instant::now();
    let out = f();
    observer.end(what, out.is_ok(), started.elapsed().as_secs_f64());
    out
}
