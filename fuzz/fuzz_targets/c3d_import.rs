//! C3D files, through the vendored c3dio reader and the importer's checks.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = stretchcap_formats::parse_c3d(data, "fuzz.c3d");
});
