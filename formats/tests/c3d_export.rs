//! The C3D exporter: what it writes reads back (with c3dio) as the same tracks.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use stretchcap_formats::C3dTake;

#[test]
fn a_take_reads_back_with_its_tracks_and_gaps() {
    let mut take = C3dTake::new(240.0);
    // Track 1 visible in frames 0..5, track 2 in 2..4, track 3 from 6 (may reuse 1's slot).
    for f in 0..10 {
        let mut m = vec![];
        if f < 5 {
            m.push((1, [f as f64, 0.0, 100.0]));
        }
        if (2..4).contains(&f) {
            m.push((2, [0.0, f as f64, 200.0]));
        }
        if f >= 6 {
            m.push((3, [-1.0, -2.0, f as f64]));
        }
        take.push(&m);
    }
    assert_eq!(take.slots(), 2, "track 3 reuses a slot after a gap");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("take.c3d");
    take.write(&path).unwrap();
    let c3d = c3dio::C3d::load_path(path.clone()).unwrap();
    assert_eq!(c3d.points.rows(), 10);
    assert_eq!(c3d.points.cols(), 2);
    assert!((c3d.points.frame_rate - 240.0).abs() < 1e-3);
    let p = &c3d.points[(3, 0)];
    assert_eq!(p.point, [3.0, 0.0, 100.0]);
    assert!(p.residual >= 0.0);
    let gap = &c3d.points[(5, 0)];
    assert!(gap.residual < 0.0, "a point not seen reads back as invalid: {gap:?}");
    assert_eq!(c3d.points[(7, 0)].point, [-1.0, -2.0, 7.0]);
    // The C3D mark for an invalid point: the fourth word is negative.
    let bytes = std::fs::read(&path).unwrap();
    let data_start = u16::from_le_bytes([bytes[16], bytes[17]]) as usize;
    let at = (data_start - 1) * 512 + (5 * 2) * 16 + 12;
    assert_eq!(f32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()), -1.0);
}
