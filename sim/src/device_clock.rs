//! A device's own clock: offset and drift against the host's monotonic clock.

/// Maps host time to a device's clock: `device_us = offset_us + host_us · (1 + drift_ppm·1e-6)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeviceClock {
    /// The device clock's reading when the host clock reads 0, µs.
    pub offset_us: f64,
    /// How much faster the device clock runs, parts per million.
    pub drift_ppm: f64,
}

impl DeviceClock {
    /// The device clock at host time `host_ns`, µs (unwrapped).
    pub fn device_us(&self, host_ns: u64) -> f64 {
        self.offset_us + host_ns as f64 * 1e-3 * (1.0 + self.drift_ppm * 1e-6)
    }

    /// The device clock at host time `host_ns` as a wrapping 32-bit µs counter, as a
    /// microcontroller keeps it.
    pub fn device_us_u32(&self, host_ns: u64) -> u32 {
        (self.device_us(host_ns).floor().rem_euclid(4_294_967_296.0)) as u32
    }
}
