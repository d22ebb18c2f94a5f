//! C3D import on public sample files (c3d.org) and on our own export.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::path::Path;

use stretchcap_formats::C3dTake as Export;
use stretchcap_formats::import_c3d;

fn data(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

#[test]
fn integer_and_float_variants_of_the_same_sample_import_alike() {
    let int = import_c3d(&data("sample_02_pc_int.c3d")).unwrap();
    let real = import_c3d(&data("sample_02_pc_real.c3d")).unwrap();
    assert!(int.frames.len() > 10 && int.rate_hz > 0.0);
    assert_eq!(int.frames.len(), real.frames.len());
    assert_eq!(int.track_labels, real.track_labels);
    let mut worst: f32 = 0.0;
    for (a, b) in int.frames.iter().zip(&real.frames) {
        assert_eq!(a.markers.len(), b.markers.len());
        for (m, n) in a.markers.iter().zip(&b.markers) {
            worst = worst.max((m.x_mm - n.x_mm).abs()).max((m.y_mm - n.y_mm).abs()).max((m.z_mm - n.z_mm).abs());
        }
    }
    // Integer C3D stores scaled 16-bit values: agreement to the scale step.
    assert!(worst < 1.0, "int and real differ by {worst}");
    let eb015 = import_c3d(&data("sample_01_Eb015pr.c3d")).unwrap();
    assert!(
        eb015.frames.len() > 100 && eb015.track_labels.len() >= 10,
        "{} frames, {} tracks",
        eb015.frames.len(),
        eb015.track_labels.len()
    );
    assert!(eb015.warnings.is_empty(), "{:?}", eb015.warnings);
}

#[test]
fn samples_that_bend_the_format_import_as_other_readers_read_them_with_warnings() {
    // No POINT:UNITS, residual words all -1 yet coordinates in metres (ezc3d and the Python
    // c3d package: 34 frames of 22 points).
    let ball = import_c3d(&data("sample_16_basketball.c3d")).unwrap();
    assert_eq!((ball.frames.len(), ball.track_labels.len()), (34, 22));
    assert!(ball.frames.iter().all(|f| f.markers.len() == 22));
    assert!(ball.warnings.iter().any(|w| w.contains("POINT:UNITS") && w.contains("taken as m")), "{:?}", ball.warnings);
    assert!(ball.warnings.iter().any(|w| w.contains("marked invalid")), "{:?}", ball.warnings);
    // The first point, 1.768 m up, in mm.
    assert!((ball.frames[0].markers[0].z_mm - 1768.2).abs() < 0.1, "{:?}", ball.frames[0].markers[0]);
    // ANALOG:OFFSET stored as floats (the Python c3d package: 499 frames of 40 points).
    let dance = import_c3d(&data("sample_13_Dance.c3d")).unwrap();
    assert_eq!((dance.frames.len(), dance.track_labels.len()), (499, 40));
    assert_eq!(dance.warnings.len(), 1, "{:?}", dance.warnings);
    assert!(dance.warnings[0].contains("ANALOG:OFFSET"), "{:?}", dance.warnings);
}

#[test]
fn our_export_reads_back_with_one_track_per_visible_run() {
    let mut take = Export::new(120.0);
    for f in 0..20 {
        let mut m = vec![(7, [f as f64, 1.0, 2.0])];
        if !(8..12).contains(&f) {
            m.push((9, [0.0, f as f64, 5.0]));
        }
        take.push(&m);
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.c3d");
    take.write(&path).unwrap();
    let back = import_c3d(&path).unwrap();
    assert_eq!(back.frames.len(), 20);
    assert!((back.rate_hz - 120.0).abs() < 1e-3);
    let ids: std::collections::BTreeSet<i32> =
        back.frames.iter().flat_map(|f| f.markers.iter().map(|m| m.track_id)).collect();
    assert_eq!(ids.len(), 3, "the marker that vanished for 4 frames comes back as a new track");
    assert_eq!(back.frames[3].markers.iter().find(|m| m.x_mm == 3.0).unwrap().y_mm, 1.0);
    let not_c3d = dir.path().join("x.c3d");
    std::fs::write(&not_c3d, b"not a c3d file").unwrap();
    let err = import_c3d(&not_c3d).unwrap_err().to_string();
    assert!(err.contains("x.c3d"), "{err}");
}

/// Block indices that point before the header or the parameters (an index underflow
/// panicked in c3dio) are errors naming the file, never a panic; the bytes reader and the
/// file reader agree.
#[test]
fn a_header_pointing_at_impossible_blocks_is_an_error() {
    let good = std::fs::read(data("sample_16_basketball.c3d")).unwrap();
    assert!(stretchcap_formats::parse_c3d(&good, "b.c3d").is_ok());
    let dir = tempfile::tempdir().unwrap();
    for (what, byte, value) in [("parameter block 0", 0, 0u8), ("parameter block 1", 0, 1), ("data block 1", 16, 1)] {
        let mut bad = good.clone();
        bad[byte] = value;
        if byte == 16 {
            bad[17] = 0;
        }
        let e = stretchcap_formats::parse_c3d(&bad, "bad.c3d").unwrap_err().to_string();
        assert!(e.contains("bad.c3d") && e.contains("StartBlock"), "{what}: {e}");
        let path = dir.path().join("bad.c3d");
        std::fs::write(&path, &bad).unwrap();
        let e = import_c3d(&path).unwrap_err().to_string();
        assert!(e.contains("StartBlock"), "{what} from the file: {e}");
    }
    assert!(stretchcap_formats::parse_c3d(&good[..300], "short.c3d").is_err());
}

/// Found by the `c3d_import` fuzz target (docs/fuzzing.md): a parameter whose dimensions'
/// product overflows `usize` made c3dio panic ("attempt to multiply with overflow"; in a
/// build without overflow checks it wrapped and read a wrong size). Now an error naming the
/// file, from both readers. The release profile keeps overflow checks on for c3dio, so this
/// fails on the old code in the suite's build too.
#[test]
fn a_parameter_whose_dimensions_overflow_is_an_error() {
    let bad = std::fs::read(data("fuzz-c3d-dimensions-overflow.c3d")).unwrap();
    let e = stretchcap_formats::parse_c3d(&bad, "fuzzed.c3d").unwrap_err().to_string();
    assert!(e.contains("fuzzed.c3d"), "{e}");
    let e = import_c3d(&data("fuzz-c3d-dimensions-overflow.c3d")).unwrap_err().to_string();
    assert!(e.contains("InvalidParameterData") || e.contains("parameter"), "{e}");
}

/// Every input with which the `c3d_import` fuzz target found c3dio panicking, aborting or
/// allocating without bound (`formats/tests/data/fuzz-c3d-*.c3d`, fixes 5 to 10 of
/// `vendor/c3dio/PATCHES.md`): both readers answer, with a session or an error naming the
/// file, and none panics (overflow checks are on for c3dio in the suite's build).
#[test]
fn every_c3d_the_fuzzer_broke_c3dio_with_is_read_without_a_panic() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let mut found: Vec<std::path::PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with("fuzz-c3d-"))
        .collect();
    found.sort();
    assert_eq!(found.len(), 10, "{found:?}");
    for path in &found {
        let bytes = std::fs::read(path).unwrap();
        if let Err(e) = stretchcap_formats::parse_c3d(&bytes, "fuzzed.c3d") {
            assert!(e.to_string().contains("fuzzed.c3d"), "{}: {e}", path.display());
        }
        let _ = import_c3d(path);
    }
}
