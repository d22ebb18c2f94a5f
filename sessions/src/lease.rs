//! One writer per stream: the set of streams of an open session that have a writer, and
//! the lease a writer holds on its stream (and on the session's lock) until it is dropped.

use std::collections::HashSet;
use std::sync::{Arc, Mutex, MutexGuard};

use crate::lock::SessionLock;

/// The streams of one open session that have a writer.
#[derive(Debug, Default, Clone)]
pub(crate) struct ActiveStreams(Arc<Mutex<HashSet<String>>>);

impl ActiveStreams {
    fn names(&self) -> MutexGuard<'_, HashSet<String>> {
        self.0.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Whether `name` has a writer.
    pub(crate) fn contains(&self, name: &str) -> bool {
        self.names().contains(name)
    }

    /// Leases `name` to a new writer, unless it has one; the lease keeps `lock` held.
    pub(crate) fn lease(&self, name: &str, lock: &Arc<SessionLock>) -> Option<WriterLease> {
        self.names().insert(name.to_string()).then(|| WriterLease {
            streams: self.clone(),
            name: name.to_string(),
            _lock: lock.clone(),
        })
    }
}

/// A writer's hold on its stream; dropping it frees the stream for another writer.
#[derive(Debug)]
pub(crate) struct WriterLease {
    streams: ActiveStreams,
    name: String,
    _lock: Arc<SessionLock>,
}

impl Drop for WriterLease {
    fn drop(&mut self) {
        self.streams.names().remove(&self.name);
    }
}
