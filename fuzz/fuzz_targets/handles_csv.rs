//! `mesh deform`'s handles CSV, for a mesh of 100 vertices.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = stretchcap_formats::parse_handles_csv(data, "fuzz.csv", 100);
});
