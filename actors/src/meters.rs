//! Live counters and gauges of a running graph, for status lines and services. Meters are
//! read-only views of what the stages do; recordings never depend on them.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

/// Named counters (monotonic sums) and gauges (last values), shared by every stage of a
/// session. Names are `stage.what`, e.g. `board.rounds` or `clock.mocap.offset_ms`.
#[derive(Clone, Debug, Default)]
pub struct Meters {
    inner: Arc<Mutex<BTreeMap<String, (f64, MeterKind)>>>,
}

/// Whether a meter sums or keeps the last value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeterKind {
    /// A monotonic sum (`add`).
    Counter,
    /// The last value (`set`).
    Gauge,
}

impl Meters {
    /// Adds `n` to counter `name` (created at 0).
    pub fn add(&self, name: &str, n: u64) {
        let mut map = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        // Counted per frame: allocate the name only the first time.
        match map.get_mut(name) {
            Some((v, _)) => *v += n as f64,
            None => {
                map.insert(name.to_string(), (n as f64, MeterKind::Counter));
            }
        }
    }

    /// Sets gauge `name` to `value`.
    pub fn set(&self, name: &str, value: f64) {
        let mut map = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        match map.get_mut(name) {
            Some((v, _)) => *v = value,
            None => {
                map.insert(name.to_string(), (value, MeterKind::Gauge));
            }
        }
    }

    /// The current value of `name`, if it was ever touched.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner()).get(name).map(|(v, _)| *v)
    }

    /// Every meter's current value.
    pub fn snapshot(&self) -> BTreeMap<String, f64> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner()).iter().map(|(k, (v, _))| (k.clone(), *v)).collect()
    }

    /// Every meter's current value and kind.
    pub fn typed_snapshot(&self) -> BTreeMap<String, (f64, MeterKind)> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counters_sum_and_gauges_keep_the_last_value() {
        let m = Meters::default();
        let shared = m.clone();
        m.add("board.rounds", 2);
        shared.add("board.rounds", 3);
        m.set("clock.board.offset_ms", 1.5);
        m.set("clock.board.offset_ms", -0.25);
        assert_eq!(m.get("board.rounds"), Some(5.0));
        assert_eq!(shared.get("clock.board.offset_ms"), Some(-0.25));
        assert_eq!(m.get("nothing"), None);
        assert_eq!(m.snapshot().len(), 2);
        assert_eq!(m.typed_snapshot()["board.rounds"], (5.0, MeterKind::Counter));
        assert_eq!(m.typed_snapshot()["clock.board.offset_ms"].1, MeterKind::Gauge);
    }
}
