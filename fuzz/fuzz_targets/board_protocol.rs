//! The board's serial protocol: bytes fed to the decoder in chunks of the sizes the input's
//! first byte picks (a serial port delivers any split), and one payload decoded directly.
#![no_main]

use libfuzzer_sys::fuzz_target;
use stretchcap_protocol::board::{BoardDecoder, decode_payload};

fuzz_target!(|data: &[u8]| {
    let Some((&split, bytes)) = data.split_first() else { return };
    let chunk = usize::from(split % 64) + 1;
    let mut decoder = BoardDecoder::new();
    for part in bytes.chunks(chunk) {
        let _ = decoder.push(part);
    }
    let _ = decoder.stats();
    let _ = decode_payload(bytes);
});
