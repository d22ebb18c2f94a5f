//! OptiTrack Motive's CSV export.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = stretchcap_formats::parse_motive_csv(data, "fuzz.csv");
});
