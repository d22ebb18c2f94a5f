//! NatNet packets, decoded by every version the client speaks.
#![no_main]

use libfuzzer_sys::fuzz_target;
use stretchcap_protocol::natnet::{NatNetVersion, decode_packet};

fuzz_target!(|data: &[u8]| {
    for (major, minor) in [(3, 0), (3, 1), (4, 0), (4, 1)] {
        let _ = decode_packet(data, NatNetVersion { major, minor });
    }
});
