//! The deformation scenarios against physics: eq. 7, no inverted triangle, stretch ≤ 2×,
//! smooth seeded motion, and mocap track breaks comparable to the paper's.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

mod common;

use stretchcap_sim::scenario::stretch::{inverted_triangles, triangle_stretches};

#[test]
fn every_scenario_stays_within_the_sensors_safe_stretch_and_never_inverts() {
    for name in common::NAMES {
        let (s, _) = common::scenario(name, 7, 60.0);
        let (mut max, mut min, mut area_max, mut area_min): (f64, f64, f64, f64) = (1.0, 1.0, 1.0, 1.0);
        let mut inverted = 0;
        for k in 0..=600 {
            let pose = s.pose(k as f64 * 0.1);
            inverted += inverted_triangles(&s.mesh, &pose.vertices, &pose.normals);
            for t in triangle_stretches(&s.mesh, &pose.vertices) {
                max = max.max(t.max);
                min = min.min(t.min);
                area_max = area_max.max(t.area);
                area_min = area_min.min(t.area);
            }
        }
        eprintln!("{name:8} stretch {min:.3}..{max:.3}  area {area_min:.3}..{area_max:.3}  inverted {inverted}");
        assert_eq!(inverted, 0, "{name}: inverted triangles");
        assert!(max <= 2.0, "{name}: stretch {max} beyond the paper's 2x limit");
        assert!(max > 1.05, "{name}: the scenario barely stretches the sensor ({max})");
        assert!(min > 0.05, "{name}: a triangle collapses ({min})");
    }
}

/// Track ids per physical marker per minute, and the share of marker-frames visible.
fn track_rate(name: &str, seed: u64, seconds: f64) -> (f64, f64, usize) {
    let (s, _) = common::scenario(name, seed, seconds);
    let spec = s.spec.mocap.clone();
    let mut mocap = stretchcap_sim::MocapEmulator::new(&spec, &s.mesh, &s.marker_vertices, 0, seed);
    let frames = (seconds * spec.rate_hz) as usize;
    let mut seen = 0usize;
    for _ in 0..frames {
        let t = mocap.next_exposure_ns() as f64 * 1e-9;
        let sample = mocap.step(&s.pose(t));
        seen += sample.observed.iter().filter(|o| o.marker.is_some()).count();
    }
    let real_tracks: std::collections::BTreeSet<i32> =
        mocap.segments().iter().filter(|g| g.marker.is_some()).map(|g| g.track_id).collect();
    let markers = s.marker_vertices.len();
    let per_min = real_tracks.len() as f64 / markers as f64 / (seconds / 60.0);
    (per_min, seen as f64 / (frames * markers) as f64, mocap.tracks_issued())
}

/// The paper: 12 wrist markers gave 165 track labels in 1.5 minutes (9.2 per marker per
/// minute); 21 markers gave more than 500 labels in 3 minutes (≥ 7.9). The simulated elbow
/// and wrist must fall in 5–15 per marker per minute.
#[test]
fn elbow_and_wrist_break_tracks_about_as_often_as_the_papers_optitrack() {
    for name in ["elbow", "wrist"] {
        let (per_min, visible, issued) = track_rate(name, 3, 90.0);
        eprintln!(
            "{name}: {per_min:.1} track ids per marker per minute, {:.1} % of marker-frames seen, {issued} ids issued (ghosts included)",
            100.0 * visible
        );
        assert!((5.0..=15.0).contains(&per_min), "{name}: {per_min} track ids per marker per minute");
        assert!(visible > 0.5, "{name}: only {visible} of marker-frames visible");
    }
}
