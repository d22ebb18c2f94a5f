//! The NatNet codec: layouts by version, round trips, malformed packets never panic.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stretchcap_protocol::natnet::*;

fn rich_frame() -> FrameOfData {
    let rb = |id| RigidBody {
        id,
        position: [0.1, 1.2, -0.3],
        orientation: [0.0, 0.0, std::f32::consts::FRAC_1_SQRT_2, std::f32::consts::FRAC_1_SQRT_2],
        mean_error: 0.0002,
        params: 1,
    };
    let marker = |id, x| LabeledMarker { id, position: [x, 1.0, 0.25], size: 0.0095, params: 0x10, residual: 0.00021 };
    FrameOfData {
        frame_number: 12_345,
        marker_sets: vec![
            MarkerSet { name: "sensor".into(), markers: vec![[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]] },
            MarkerSet { name: "all".into(), markers: vec![] },
        ],
        unlabeled: vec![[1.0, 2.0, 3.0]],
        rigid_bodies: vec![rb(1), rb(2)],
        skeletons: vec![Skeleton { id: 7, bones: vec![rb(70), rb(71)] }],
        assets: vec![Asset { id: 3, rigid_bodies: vec![rb(30)], markers: vec![marker(31, 0.5)] }],
        labeled_markers: (0..21).map(|i| marker(1000 + i, i as f32 * 0.01)).collect(),
        force_plates: vec![AnalogDevice { id: 1, channels: vec![vec![1.0, 2.0], vec![3.0]] }],
        devices: vec![AnalogDevice { id: 2, channels: vec![vec![]] }],
        timecode: 0x0102_0304,
        timecode_subframe: 5,
        timestamp_s: 51.441_666_666_7,
        mid_exposure_ticks: 123_456_789_000,
        data_received_ticks: 123_456_900_000,
        transmit_ticks: 123_457_000_000,
        precision_secs: 1_700_000_000,
        precision_fraction: 2_147_483_648,
        params: 0x01,
    }
}

fn frame_of(p: Packet) -> FrameOfData {
    match p {
        Packet::Frame(f) => *f,
        other => panic!("not a frame: {other:?}"),
    }
}

#[test]
fn natnet_4_1_frames_round_trip() {
    let f = rich_frame();
    let bytes = encode_frame(&f, NatNetVersion::V4_1);
    assert_eq!(u16::from_le_bytes([bytes[0], bytes[1]]), NAT_FRAMEOFDATA);
    assert_eq!(usize::from(u16::from_le_bytes([bytes[2], bytes[3]])), bytes.len() - 4);
    assert_eq!(frame_of(decode_packet(&bytes, NatNetVersion::V4_1).unwrap()), f);
}

#[test]
fn natnet_3_frames_have_no_assets_sizes_or_ptp() {
    let f = rich_frame();
    let bytes = encode_frame(&f, NatNetVersion::V3_0);
    let back = frame_of(decode_packet(&bytes, NatNetVersion::V3_0).unwrap());
    let expected = FrameOfData { assets: vec![], precision_secs: 0, precision_fraction: 0, ..f.clone() };
    assert_eq!(back, expected);
    // Decoding with the wrong version's layout fails cleanly instead of misreading.
    assert!(decode_packet(&bytes, NatNetVersion::V4_1).is_err());
}

#[test]
fn empty_frames_have_the_documented_lengths() {
    let empty = FrameOfData::default();
    // header 4 + frame number 4 + 8 sections × (count + size) + suffix 54.
    assert_eq!(encode_frame(&empty, NatNetVersion::V4_1).len(), 4 + 4 + 8 * 8 + 54);
    // header 4 + frame number 4 + 7 sections × count + suffix 46.
    assert_eq!(encode_frame(&empty, NatNetVersion::V3_0).len(), 4 + 4 + 7 * 4 + 46);
    // A labeled marker is id, xyz, size, params, residual: 26 bytes, right after its
    // section's count and size.
    let one = FrameOfData {
        labeled_markers: vec![LabeledMarker { id: 9, position: [1.5, 0.0, 0.0], size: 0.0, params: 0, residual: 0.0 }],
        ..FrameOfData::default()
    };
    let b = encode_frame(&one, NatNetVersion::V4_1);
    assert_eq!(b.len(), 4 + 4 + 8 * 8 + 26 + 54);
    let at = 4 + 4 + 5 * 8; // header, frame, five empty sections before the labeled markers
    assert_eq!(i32::from_le_bytes(b[at..at + 4].try_into().unwrap()), 1, "count");
    assert_eq!(i32::from_le_bytes(b[at + 4..at + 8].try_into().unwrap()), 26, "section size");
    assert_eq!(i32::from_le_bytes(b[at + 8..at + 12].try_into().unwrap()), 9, "id");
    assert_eq!(f32::from_le_bytes(b[at + 12..at + 16].try_into().unwrap()), 1.5, "x");
}

#[test]
fn server_info_and_connect_round_trip() {
    let s = ServerInfo {
        name: "Motive".into(),
        app_version: [3, 1, 0, 0],
        natnet_version: [4, 1, 0, 0],
        clock_frequency: 10_000_000,
        data_port: 1511,
        multicast: false,
        multicast_group: [239, 255, 42, 99],
    };
    let bytes = encode_server_info(&s);
    assert_eq!(bytes.len(), 4 + 256 + 4 + 4 + 8 + 2 + 1 + 4);
    match decode_packet(&bytes, NatNetVersion::V4_1).unwrap() {
        Packet::ServerInfo(back) => {
            assert_eq!(back, s);
            assert_eq!(back.version(), NatNetVersion::V4_1);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(
        decode_packet(&encode_connect("stretchcap", [4, 1, 0, 0]), NatNetVersion::V4_1).unwrap(),
        Packet::Connect
    );
}

#[test]
fn every_truncation_is_an_error_not_a_panic() {
    for version in [NatNetVersion::V3_0, NatNetVersion::V4_1] {
        let bytes = encode_frame(&rich_frame(), version);
        for cut in 0..bytes.len() {
            let mut p = bytes[..cut].to_vec();
            assert!(decode_packet(&p, version).is_err(), "cut at {cut}");
            // Also with the header claiming exactly what is there, so the payload parser
            // itself meets the end.
            if cut >= 4 {
                let n = (cut - 4) as u16;
                p[2..4].copy_from_slice(&n.to_le_bytes());
                assert!(decode_packet(&p, version).is_err(), "inner cut at {cut}");
            }
        }
    }
}

#[test]
fn random_corruption_never_panics_and_huge_counts_are_refused() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let bytes = encode_frame(&rich_frame(), NatNetVersion::V4_1);
    for _ in 0..20_000 {
        let mut p = bytes.clone();
        for _ in 0..rng.random_range(1..4) {
            let i = rng.random_range(0..p.len());
            p[i] = rng.random();
        }
        let _ = decode_packet(&p, NatNetVersion::V4_1);
    }
    // A count of 2^31-1 markers in a small packet must not allocate or loop.
    let mut p = encode_frame(&FrameOfData::default(), NatNetVersion::V4_1);
    p[8..12].copy_from_slice(&i32::MAX.to_le_bytes());
    assert!(matches!(decode_packet(&p, NatNetVersion::V4_1), Err(NatNetError::Count { section: "marker sets", .. })));
}
