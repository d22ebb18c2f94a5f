//! Typed time columns: device clocks, the host's monotonic clock, wall time, frame indices.
//!
//! They are distinct types so that a device timestamp can never be mixed up with a host
//! receive time; each is stored as its own column.

use serde::{Deserialize, Serialize};

/// A timestamp from a device's own clock (the board's µs counter), in microseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct DeviceTimeUs(pub u64);

/// A time on the host's monotonic timeline, in nanoseconds since the session clock's origin.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct HostTimeNs(pub u64);

/// Wall-clock time, in nanoseconds since the Unix epoch (only used as an anchor).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct WallTimeNs(pub i64);

/// A frame or round counter as assigned by its source.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct FrameIndex(pub u64);

impl HostTimeNs {
    /// Nanoseconds elapsed from `earlier` to `self`, zero if `earlier` is later.
    pub fn saturating_since(self, earlier: HostTimeNs) -> u64 {
        self.0.saturating_sub(earlier.0)
    }
}
