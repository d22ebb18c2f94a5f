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
        assert!(min > 0.4, "{name}: the skin shortens to {min} somewhere; folds should take it up");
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

/// Markers inside the elbow, near the joint, disappear when the arm is fully bent: the
/// forearm hides them from the cameras (the paper's heavy occlusion in the folded elbow).
#[test]
fn the_folded_elbow_hides_its_inside_markers() {
    let (s, _) = common::scenario("elbow", 3, 90.0);
    let mut spec = s.spec.mocap.clone();
    spec.dropouts_per_min = 0.0;
    spec.ghosts_per_s = 0.0;
    let seated = s.seated();
    let inside: Vec<usize> = (0..s.marker_vertices.len())
        .filter(|&i| {
            let p = seated[s.marker_vertices[i] as usize];
            p[0] > 0.5 * p[0].hypot(p[1]) && p[2].abs() < 35.0
        })
        .collect();
    assert!(!inside.is_empty(), "the prototype has markers inside the elbow");
    let mut mocap = stretchcap_sim::MocapEmulator::new(&spec, &s.mesh, &s.marker_vertices, 0, 3);
    let (mut bent, mut bent_seen, mut straight, mut straight_seen) = (0usize, 0usize, 0usize, 0usize);
    for _ in 0..(90.0 * spec.rate_hz) as usize {
        let t = mocap.next_exposure_ns() as f64 * 1e-9;
        let pose = s.pose(t);
        let flexion = pose.drive[0];
        let sample = mocap.step(&pose);
        let seen = sample.observed.iter().filter(|o| o.marker.is_some_and(|m| inside.contains(&m))).count();
        if flexion > 120.0 {
            bent += inside.len();
            bent_seen += seen;
        } else if flexion < 30.0 {
            straight += inside.len();
            straight_seen += seen;
        }
    }
    let (b, st) = (bent_seen as f64 / bent.max(1) as f64, straight_seen as f64 / straight.max(1) as f64);
    eprintln!("inside-elbow markers seen: {:.1} % bent beyond 120°, {:.1} % below 30°", 100.0 * b, 100.0 * st);
    assert!(bent > 0 && straight > 0);
    assert!(b < 0.5 * st, "bent {b} vs straight {st}");
}

/// The biceps' elbow bends only the sheet's distal end: at a strong flexion the vertices
/// there have moved far from their seat, while on the proximal half the bulge only pushes
/// the skin out from the axis and shortens it along the arm by at most 4 %.
#[test]
fn the_biceps_elbow_bends_the_sheets_distal_end_and_nothing_else() {
    let (s, _) = common::scenario("biceps", 5, 90.0);
    let seated = s.seated();
    let (mut frames, mut distal_moved, mut proximal_off) = (0, f64::INFINITY, 0.0_f64);
    for k in 0..=900 {
        let pose = s.pose(k as f64 * 0.1);
        assert_eq!(pose.drive.len(), 2, "bulge height and flexion");
        if pose.drive[1] < 110.0 {
            continue;
        }
        frames += 1;
        let (mut sum, mut n) = (0.0, 0);
        for (p, q) in seated.iter().zip(&pose.vertices) {
            if p[2] > 110.0 {
                sum += ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt();
                n += 1;
            } else if p[2] < 0.0 {
                // Radial: the same angle about the axis; axial: at most 4 % shorter.
                let turned = (p[0] * q[1] - p[1] * q[0]).atan2(p[0] * q[0] + p[1] * q[1]).abs();
                let along = (q[2] - p[2]).abs() - 0.04 * p[2].abs();
                proximal_off = proximal_off.max(turned.to_degrees()).max(along);
            }
        }
        distal_moved = distal_moved.min(sum / n.max(1) as f64);
    }
    eprintln!(
        "{frames} instants flexed beyond 110°: distal end moved ≥ {distal_moved:.1} mm on average, proximal half off radial by ≤ {proximal_off:.2e}"
    );
    assert!(frames > 10, "the take flexes the elbow beyond 110° in only {frames} of 901 instants");
    assert!(distal_moved > 20.0, "the distal end moved only {distal_moved} mm");
    assert!(proximal_off < 1e-6, "the proximal half moved off radial by {proximal_off}");
}

/// A marker's centre sits its height out along the surface's normal: straight up on the
/// table, radially out on a limb, and along the deformed normal when the sheet bends.
#[test]
fn markers_sit_their_height_above_the_surface_along_its_normal() {
    use stretchcap_sim::scenario::spec::MARKER_HEIGHT_MM;
    let (poke, _) = common::scenario("poke", 1, 10.0);
    let mocap = stretchcap_sim::MocapEmulator::new(&poke.spec.mocap, &poke.mesh, &poke.marker_vertices, 0, 1);
    let pose = poke.pose(0.0);
    for ((p, n), &v) in mocap.markers_local(&pose).iter().zip(&poke.marker_vertices) {
        let q = pose.vertices[v as usize];
        assert!((p[2] - q[2] - MARKER_HEIGHT_MM).abs() < 1e-9 && (p[0] - q[0]).abs() < 1e-9, "{p:?} over {q:?}");
        assert!((n[2] - 1.0).abs() < 1e-9);
    }
    let (elbow, _) = common::scenario("elbow", 1, 10.0);
    let radius = elbow.mesh.circumference.unwrap() / std::f64::consts::TAU;
    let mocap = stretchcap_sim::MocapEmulator::new(&elbow.spec.mocap, &elbow.mesh, &elbow.marker_vertices, 0, 1);
    let seated = stretchcap_sim::Pose { vertices: elbow.seated(), ..elbow.pose(0.0) };
    for (p, _) in mocap.markers_local(&seated) {
        let r = p[0].hypot(p[1]);
        // The mesh's facets sit a little inside the circle through their vertices.
        assert!((r - radius - MARKER_HEIGHT_MM).abs() < 0.5, "{r} from the axis, radius {radius}");
    }
    let mut worst: f64 = 0.0;
    for k in 0..200 {
        let pose = elbow.pose(k as f64 * 0.05);
        let d: f64 = mocap
            .markers_local(&pose)
            .iter()
            .zip(&elbow.marker_vertices)
            .map(|((p, _), &v)| {
                let q = pose.vertices[v as usize];
                ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
            })
            .fold(0.0, f64::max);
        worst = worst.max((d - MARKER_HEIGHT_MM).abs());
    }
    assert!(worst < 1e-9, "over 10 s of bending every centre is its height from its vertex: {worst}");
}
