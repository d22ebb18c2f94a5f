//! Unwrapping a device's wrapping 32-bit µs counter.

/// Turns a wrapping 32-bit counter into a monotonic 64-bit one: a reading more than half
/// the range below the previous one counts as a wrap.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Unwrapper {
    last: Option<u32>,
    wraps: u64,
}

impl Unwrapper {
    /// The unwrapped value of `raw`.
    pub fn unwrap(&mut self, raw: u32) -> u64 {
        if let Some(last) = self.last
            && raw < last
            && last - raw > u32::MAX / 2
        {
            self.wraps += 1;
        }
        self.last = Some(raw);
        (self.wraps << 32) | u64::from(raw)
    }

    /// Forgets the history (after a device reset, whose counter starts anywhere).
    pub fn reset(&mut self) {
        *self = Unwrapper::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps_count_once_and_small_steps_back_do_not() {
        let mut u = Unwrapper::default();
        assert_eq!(u.unwrap(u32::MAX - 5), u64::from(u32::MAX - 5));
        assert_eq!(u.unwrap(3), (1 << 32) | 3);
        assert_eq!(u.unwrap(2), (1 << 32) | 2, "a small step back is jitter, not a wrap");
        assert_eq!(u.unwrap(u32::MAX / 2 + 10), (1 << 32) | u64::from(u32::MAX / 2 + 10));
    }
}
