//! Faults injected into a device's byte stream, each switchable and seeded, with a log of
//! what was done so tests can check the receiver against it.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Which byte-level faults to inject, as probabilities per byte.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ByteFaults {
    /// Probability that a byte is replaced by a different random byte.
    pub corrupt: f64,
    /// Probability that a byte is dropped.
    pub drop: f64,
}

/// What the injector did, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FaultLog {
    /// Bytes seen.
    pub bytes: u64,
    /// Bytes corrupted.
    pub corrupted: u64,
    /// Bytes dropped.
    pub dropped: u64,
}

/// Applies [`ByteFaults`] to a stream, chunk by chunk, deterministically from a seed.
#[derive(Clone, Debug)]
pub struct FaultInjector {
    faults: ByteFaults,
    rng: ChaCha8Rng,
    log: FaultLog,
}

impl FaultInjector {
    /// An injector of `faults` seeded with `seed`.
    pub fn new(faults: ByteFaults, seed: u64) -> Self {
        FaultInjector { faults, rng: ChaCha8Rng::seed_from_u64(seed), log: FaultLog::default() }
    }

    /// What was injected so far.
    pub fn log(&self) -> FaultLog {
        self.log
    }

    /// `bytes` with faults applied.
    pub fn apply(&mut self, bytes: &[u8]) -> Vec<u8> {
        let mut out = Vec::with_capacity(bytes.len());
        for &b in bytes {
            self.log.bytes += 1;
            if self.faults.drop > 0.0 && self.rng.random_bool(self.faults.drop.min(1.0)) {
                self.log.dropped += 1;
                continue;
            }
            if self.faults.corrupt > 0.0 && self.rng.random_bool(self.faults.corrupt.min(1.0)) {
                self.log.corrupted += 1;
                out.push(b ^ self.rng.random_range(1..=255u8));
                continue;
            }
            out.push(b);
        }
        out
    }
}
