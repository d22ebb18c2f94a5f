//! The control API's JSON request bodies (`POST /sessions`, `PATCH .../annotations`), as
//! every handler parses them.
#![no_main]

use libfuzzer_sys::fuzz_target;
use stretchcap_api::{Annotations, StartRequest, parse_body};

fuzz_target!(|data: &[u8]| {
    let _ = parse_body::<StartRequest>(Some("application/json"), data);
    let _ = parse_body::<Annotations>(None, data);
});
