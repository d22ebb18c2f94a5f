//! Sensor layouts (TOML): parsed, checked and turned into cells and topology.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = stretchcap_sensor::Layout::from_toml(text, "fuzz.toml");
    }
});
