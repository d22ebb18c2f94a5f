//! The board codec: round trips, fragmentation, and every injected fault rejected.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stretchcap_protocol::board::{
    BoardDecoder, BoardFrame, Decoded, FrameError, FrameKind, MAX_ENCODED_LEN, decode_payload,
};

fn frame(i: u32, channels: usize) -> BoardFrame {
    BoardFrame {
        kind: FrameKind::Reading,
        device_time_us: 1_000_000u32.wrapping_mul(i).wrapping_add(u32::MAX - 5_000_000),
        round: i / 168,
        step: (i % 168) as u16,
        timer_hz: 90_000_000,
        periods: 16,
        counts: (0..channels).map(|c| 18 + c as u32 * 3 + i % 7).collect(),
    }
}

fn frames_of(out: Vec<Decoded>) -> Vec<BoardFrame> {
    out.into_iter().filter_map(|d| if let Decoded::Frame(f) = d { Some(f) } else { None }).collect()
}

#[test]
fn frames_round_trip_in_any_fragmentation() {
    let sent: Vec<BoardFrame> = (0..500).map(|i| frame(i, 1 + (i as usize % 4))).collect();
    let wire: Vec<u8> = sent.iter().flat_map(BoardFrame::encode).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut dec = BoardDecoder::new();
    let mut got = Vec::new();
    let mut rest = &wire[..];
    while !rest.is_empty() {
        let n = rng.random_range(1..=rest.len().min(37));
        got.extend(frames_of(dec.push(&rest[..n])));
        rest = &rest[n..];
    }
    assert_eq!(got, sent);
    assert_eq!(dec.stats().rejected, 0);
    let boot = BoardFrame {
        kind: FrameKind::Boot,
        device_time_us: 12,
        round: 0,
        step: 0,
        timer_hz: 90_000_000,
        periods: 16,
        counts: vec![],
    };
    assert_eq!(frames_of(BoardDecoder::new().push(&boot.encode())), vec![boot]);
}

#[test]
fn encoded_frames_contain_no_zero_but_their_delimiter() {
    let f = BoardFrame {
        kind: FrameKind::Parasitic,
        device_time_us: 0,
        round: 0,
        step: 0,
        timer_hz: 0,
        periods: 0,
        counts: vec![0, 0, 256],
    };
    let e = f.encode();
    assert_eq!(e.iter().filter(|&&b| b == 0).count(), 1);
    assert_eq!(e.last(), Some(&0));
    assert_eq!(frames_of(BoardDecoder::new().push(&e)), vec![f]);
}

/// Corrupting, dropping or inserting bytes anywhere never yields a frame that was not sent,
/// every fault is counted, and the decoder recovers for the frames after it.
#[test]
fn injected_faults_are_rejected_counted_and_recovered_from() {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let mut corrupt_accepted = 0;
    for trial in 0..5_000 {
        let sent: Vec<BoardFrame> = (0..3).map(|i| frame(trial * 3 + i, 2)).collect();
        let mut wire: Vec<u8> = sent.iter().flat_map(BoardFrame::encode).collect();
        let first_len = sent[0].encode().len();
        let pos = rng.random_range(0..first_len);
        match trial % 3 {
            0 => wire[pos] ^= rng.random_range(1..=255u8),
            1 => {
                wire.remove(pos);
            }
            _ => wire.insert(pos, rng.random()),
        }
        let mut dec = BoardDecoder::new();
        let got = frames_of(dec.push(&wire));
        corrupt_accepted += got.iter().filter(|f| !sent.contains(f)).count();
        // The last frame is always intact and must be decoded.
        assert!(got.contains(&sent[2]), "trial {trial}: lost the frame after the fault");
        if !got.contains(&sent[0]) {
            assert!(dec.stats().rejected >= 1, "trial {trial}: a damaged frame was neither decoded nor counted");
        }
    }
    assert_eq!(corrupt_accepted, 0, "corrupt frames accepted");
}

#[test]
fn garbage_without_delimiter_is_dropped_and_resynced() {
    let mut dec = BoardDecoder::new();
    let garbage = vec![0xAAu8; MAX_ENCODED_LEN * 3];
    assert!(dec.push(&garbage).is_empty());
    assert_eq!(dec.pending(), MAX_ENCODED_LEN, "memory stays bounded");
    let good = frame(7, 1);
    let mut wire = vec![0u8];
    wire.extend(good.encode());
    let out = dec.push(&wire);
    assert_eq!(
        out[0],
        Decoded::Rejected { bytes: MAX_ENCODED_LEN * 3 + 1, error: FrameError::TooLong(MAX_ENCODED_LEN) }
    );
    assert_eq!(frames_of(out), vec![good]);
    assert_eq!(dec.stats().rejected_bytes, (MAX_ENCODED_LEN * 3 + 1) as u64);
}

#[test]
fn payload_errors_name_what_is_wrong() {
    let mut p = frame(1, 1).payload();
    assert_eq!(decode_payload(&p[..10]), Err(FrameError::TooShort(10)));
    p[0] = 9; // version, with a fixed CRC
    let n = p.len();
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&p[..n - 4]);
    p[n - 4..].copy_from_slice(&crc.to_le_bytes());
    assert_eq!(decode_payload(&p), Err(FrameError::Version(9)));
    assert_eq!(frame(1, 1).frequency_hz(0), Some(16.0 * 90e6 / 19.0));
}

/// The decoder's in-place COBS decoding judges every chunk, damaged or not, as the crate's
/// streaming `cobs::decode_vec` followed by `decode_payload` does.
#[test]
fn chunks_decode_as_the_cobs_crates_streaming_decoder_says() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut frames = 0;
    for trial in 0..20_000u32 {
        let mut chunk = frame(trial, rng.random_range(0..40)).encode();
        chunk.pop(); // the delimiter
        match rng.random_range(0..4) {
            0 => {}
            1 => {
                let i = rng.random_range(0..chunk.len());
                chunk[i] = rng.random_range(1..=255);
            }
            2 => chunk.truncate(rng.random_range(1..=chunk.len())),
            _ => chunk = (0..rng.random_range(1..300)).map(|_| rng.random_range(1..=255u8)).collect(),
        }
        let expected = match cobs::decode_vec(&chunk) {
            Ok(payload) => decode_payload(&payload)
                .map_or_else(|error| Decoded::Rejected { bytes: chunk.len() + 1, error }, Decoded::Frame),
            Err(_) => Decoded::Rejected { bytes: chunk.len() + 1, error: FrameError::Cobs },
        };
        frames += usize::from(matches!(expected, Decoded::Frame(_)));
        let mut wire = chunk.clone();
        wire.push(0);
        assert_eq!(BoardDecoder::new().push(&wire), vec![expected], "trial {trial}: chunk {chunk:?}");
    }
    assert!(frames > 5_000, "{frames} intact frames: the trials must include intact frames");
}
