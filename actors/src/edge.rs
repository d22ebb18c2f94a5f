//! Typed, bounded, counted connections between stages.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use kameo::actor::Recipient;
use kameo::error::SendError;
use stretchcap_schemas::streams::EventKind;
use stretchcap_settings::FullQueue;

use crate::error::SpineError;
use crate::events::EventSink;
use crate::messages::Rows;

/// Minimum time between two drop/backpressure events of one edge (they are aggregated).
const REPORT_EVERY_NS: u64 = 100_000_000;

/// Counters of one edge, shared by all its clones.
#[derive(Debug, Default)]
pub struct EdgeStats {
    sent: AtomicU64,
    dropped: AtomicU64,
    waits: AtomicU64,
    unreported_drops: AtomicU64,
    unreported_waits: AtomicU64,
    last_report_ns: AtomicU64,
}

impl EdgeStats {
    /// Messages delivered to the receiver's mailbox.
    pub fn sent(&self) -> u64 {
        self.sent.load(Ordering::Relaxed)
    }
    /// Messages dropped because the mailbox was full (policy `drop_newest`).
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
    /// Times a sender found the mailbox full and waited (policy `block`).
    pub fn waits(&self) -> u64 {
        self.waits.load(Ordering::Relaxed)
    }
}

/// A typed connection from one stage to the next: a kameo [`Recipient`] plus what to do
/// when the receiver's bounded mailbox is full. Every full queue is counted and recorded as
/// a `drop` or `backpressure` pipeline event.
#[derive(Debug)]
pub struct Edge<M: Send + 'static> {
    name: Arc<str>,
    to: Recipient<M>,
    policy: FullQueue,
    stats: Arc<EdgeStats>,
    events: EventSink,
}

impl<M: Send + 'static> Clone for Edge<M> {
    fn clone(&self) -> Self {
        Edge {
            name: self.name.clone(),
            to: self.to.clone(),
            policy: self.policy,
            stats: self.stats.clone(),
            events: self.events.clone(),
        }
    }
}

impl<M: Send + 'static> Edge<M> {
    /// An edge named `name` (e.g. `board->synchronizer`) into `to`.
    pub fn new(name: &str, to: Recipient<M>, policy: FullQueue, events: EventSink) -> Self {
        Edge { name: name.into(), to, policy, stats: Arc::new(EdgeStats::default()), events }
    }

    /// The edge's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The edge's counters.
    pub fn stats(&self) -> &EdgeStats {
        &self.stats
    }

    /// Sends `msg`; if the mailbox is full, drops it or waits for room as the policy says.
    ///
    /// Fails only if the receiver has stopped for good.
    pub async fn send(&self, msg: M) -> Result<(), SpineError> {
        let msg = match self.to.tell(msg).try_send() {
            Ok(()) => {
                self.stats.sent.fetch_add(1, Ordering::Relaxed);
                return Ok(());
            }
            Err(SendError::MailboxFull(msg)) => match self.policy {
                FullQueue::DropNewest => {
                    self.stats.dropped.fetch_add(1, Ordering::Relaxed);
                    self.stats.unreported_drops.fetch_add(1, Ordering::Relaxed);
                    self.maybe_report(false);
                    return Ok(());
                }
                FullQueue::Block => {
                    self.stats.waits.fetch_add(1, Ordering::Relaxed);
                    self.stats.unreported_waits.fetch_add(1, Ordering::Relaxed);
                    self.maybe_report(false);
                    msg
                }
            },
            Err(SendError::ActorRestarting(msg)) => msg,
            Err(_) => return Err(self.disconnected()),
        };
        self.send_waiting(msg).await
    }

    async fn send_waiting(&self, mut msg: M) -> Result<(), SpineError> {
        loop {
            match self.to.tell(msg).send().await {
                Ok(()) => {
                    self.stats.sent.fetch_add(1, Ordering::Relaxed);
                    return Ok(());
                }
                Err(SendError::ActorRestarting(m) | SendError::MailboxFull(m)) => {
                    msg = m;
                    tokio::time::sleep(std::time::Duration::from_millis(1)).await;
                }
                Err(_) => return Err(self.disconnected()),
            }
        }
    }

    fn disconnected(&self) -> SpineError {
        self.events.emit(&self.name, EventKind::Error, 0, 1, "receiver not running");
        SpineError::Disconnected { edge: self.name.to_string() }
    }

    /// Records the drops and waits not yet reported, if there are any and either `force`
    /// is set or the last report is older than 100 ms.
    fn maybe_report(&self, force: bool) {
        let now = self.events.clock().now().0;
        let last = self.stats.last_report_ns.load(Ordering::Relaxed);
        if !force && now.saturating_sub(last) < REPORT_EVERY_NS && last != 0 {
            return;
        }
        self.stats.last_report_ns.store(now.max(1), Ordering::Relaxed);
        let drops = self.stats.unreported_drops.swap(0, Ordering::Relaxed);
        if drops > 0 {
            self.events.emit(&self.name, EventKind::Drop, 0, drops, "mailbox full: messages dropped");
        }
        let waits = self.stats.unreported_waits.swap(0, Ordering::Relaxed);
        if waits > 0 {
            self.events.emit(&self.name, EventKind::Backpressure, 0, waits, "mailbox full: sender waited");
        }
    }

    /// Records every drop and wait not yet reported (call before shutdown).
    pub fn report(&self) {
        self.maybe_report(true);
    }
}

/// Sends `rows` down every edge in order: a copy to each but the last, which gets the rows
/// themselves (one copy fewer than cloning for each; an empty batch is not sent).
pub async fn fan_out<R: Clone + Send + 'static>(edges: &[Edge<Rows<R>>], rows: Vec<R>) {
    if rows.is_empty() {
        return;
    }
    if let Some((last, rest)) = edges.split_last() {
        for e in rest {
            let _ = e.send(Rows(rows.clone())).await;
        }
        let _ = last.send(Rows(rows)).await;
    }
}
