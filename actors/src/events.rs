//! The sink every stage reports pipeline events to.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use kameo::actor::Recipient;
use stretchcap_schemas::SharedClock;
use stretchcap_schemas::streams::{EventKind, PipelineEvent};

use crate::messages::Rows;
use crate::meters::Meters;

/// Events held for a recorder that is not attached yet, at most.
pub const EARLY_CAPACITY: usize = 10_000;

/// Where pipeline events go: the `pipeline_events` recorder, once it is running.
///
/// Sending never blocks a stage: if the recorder's mailbox is full the event is counted in
/// [`EventSink::lost`] (and logged), never silently dropped. Events emitted before the
/// recorder is attached are held and delivered when it is, up to [`EARLY_CAPACITY`]; past
/// that they are counted as lost (a sink that never gets a recorder, like the capture
/// service's own, must not grow for the life of the process).
#[derive(Clone, Debug)]
pub struct EventSink {
    inner: Arc<Inner>,
}

#[derive(Debug)]
struct Inner {
    clock: SharedClock,
    target: OnceLock<Recipient<Rows<PipelineEvent>>>,
    early: Mutex<Vec<PipelineEvent>>,
    emitted: AtomicU64,
    lost: AtomicU64,
    meters: Meters,
}

impl EventSink {
    /// A sink that stamps events with `clock`.
    pub fn new(clock: SharedClock) -> Self {
        EventSink {
            inner: Arc::new(Inner {
                clock,
                target: OnceLock::new(),
                early: Mutex::new(Vec::new()),
                emitted: AtomicU64::new(0),
                lost: AtomicU64::new(0),
                meters: Meters::default(),
            }),
        }
    }

    /// The clock events are stamped with.
    pub fn clock(&self) -> &SharedClock {
        &self.inner.clock
    }

    /// The session's live meters. Every event adds its count (at least 1) to the counter
    /// `STAGE.KIND` (e.g. `board.drop`).
    pub fn meters(&self) -> &Meters {
        &self.inner.meters
    }

    /// Attaches the events recorder and delivers events held until now.
    pub fn attach(&self, target: Recipient<Rows<PipelineEvent>>) {
        if self.inner.target.set(target).is_ok() {
            let early = std::mem::take(&mut *self.inner.early.lock().unwrap_or_else(|p| p.into_inner()));
            if !early.is_empty() {
                self.deliver(early);
            }
        }
    }

    /// Records an event of `kind` for `stage`.
    pub fn emit(&self, stage: &str, kind: EventKind, epoch: u32, count: u64, detail: impl Into<String>) {
        let event = PipelineEvent {
            host_time_ns: self.inner.clock.now(),
            stage: stage.to_string(),
            kind,
            epoch,
            count,
            detail: detail.into(),
        };
        tracing::debug!(stage, ?kind, epoch, count, detail = %event.detail, "pipeline event");
        self.inner.emitted.fetch_add(1, Ordering::Relaxed);
        self.inner.meters.add(&format!("{stage}.{}", kind.as_str()), count.max(1));
        if self.inner.target.get().is_some() {
            self.deliver(vec![event]);
        } else {
            let mut early = self.inner.early.lock().unwrap_or_else(|p| p.into_inner());
            if early.len() < EARLY_CAPACITY {
                early.push(event);
            } else {
                self.inner.lost.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    fn deliver(&self, events: Vec<PipelineEvent>) {
        let Some(target) = self.inner.target.get() else { return };
        let n = events.len() as u64;
        if target.tell(Rows(events)).try_send().is_err() {
            let before = self.inner.lost.fetch_add(n, Ordering::Relaxed);
            let lost = before + n;
            // Logged when the count passes a power of two: a storm is not a log storm.
            if before == 0 || before.ilog2() != lost.ilog2() {
                tracing::warn!(lost, "pipeline events lost: the events recorder is full or not running");
            }
        }
    }

    /// Events emitted in all.
    pub fn emitted(&self) -> u64 {
        self.inner.emitted.load(Ordering::Relaxed)
    }

    /// Events that could not be delivered to the recorder.
    pub fn lost(&self) -> u64 {
        self.inner.lost.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stretchcap_schemas::ManualClock;

    #[test]
    fn events_without_a_recorder_are_held_up_to_a_bound_then_counted_lost() {
        let sink = EventSink::new(ManualClock::default().shared());
        for i in 0..EARLY_CAPACITY + 250 {
            sink.emit("sources", EventKind::Backpressure, 0, 1, format!("event {i}"));
        }
        let held = sink.inner.early.lock().map(|e| e.len()).unwrap_or(0);
        assert_eq!(held, EARLY_CAPACITY);
        assert_eq!(sink.lost(), 250);
        assert_eq!(sink.emitted(), (EARLY_CAPACITY + 250) as u64);
    }
}
