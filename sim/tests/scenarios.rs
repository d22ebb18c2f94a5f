//! The deformation scenarios against physics: eq. 7, no inverted triangle, stretch ≤ 2×,
//! smooth seeded motion, and mocap track breaks comparable to the paper's.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

mod common;

use stretchcap_sim::scenario::spec::DeformationSpec;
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
/// the skin out from the axis and shortens it along the arm by at most 4 % (the sheet held
/// where it was put on and the tissue still: sliding and the tissue would move it on top).
#[test]
fn the_biceps_elbow_bends_the_sheets_distal_end_and_nothing_else() {
    let (mut spec, layout, mesh) = common::load("biceps");
    spec.placement.slide_mm = 0.0;
    spec.tissue.motion_mm = 0.0;
    spec.tissue.ovalization = 0.0;
    let s = stretchcap_sim::Scenario::new(spec, &layout, mesh, 5, 90.0).unwrap();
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

/// The forearm's wrist bends the sheet's far end toward the hand's flexion, in a plane that
/// turns with the twist (the hand turns with the forearm's far end), and leaves the sheet
/// before the joint's region unbent (the sheet held where it was put on, the tissue still).
#[test]
fn the_forearms_wrist_bends_the_far_end_in_a_plane_that_turns_with_the_twist() {
    let (mut spec, layout, mesh) = common::load("forearm");
    spec.placement.slide_mm = 0.0;
    spec.tissue.motion_mm = 0.0;
    spec.tissue.ovalization = 0.0;
    if let DeformationSpec::Twist { ellipticity, .. } = &mut spec.deformation {
        *ellipticity = 0.0;
    }
    let s = stretchcap_sim::Scenario::new(spec, &layout, mesh, 5, 90.0).unwrap();
    let seated = s.seated();
    let z_min = seated.iter().map(|p| p[2]).fold(f64::MAX, f64::min);
    let z_max = seated.iter().map(|p| p[2]).fold(f64::MIN, f64::max);
    // Where the twist alone puts a seat: turned about the axis by the twist's share at its z.
    let twisted = |p: &[f64; 3], deg: f64| {
        let u = (p[2] - z_min) / (z_max - z_min);
        let (sn, cs) = (deg.to_radians() * u * u * (3.0 - 2.0 * u)).sin_cos();
        [p[0] * cs - p[1] * sn, p[0] * sn + p[1] * cs]
    };
    let (mut flexed, mut worst_deg, mut least_mm) = (0, 0.0_f64, f64::INFINITY);
    for k in 0..=900 {
        let pose = s.pose(k as f64 * 0.1);
        assert_eq!(pose.drive.len(), 2, "twist and wrist flexion");
        let (twist, flexion) = (pose.drive[0], pose.drive[1]);
        for (p, q) in seated.iter().zip(&pose.vertices) {
            // The joint's region starts at z = 45 - 90 / 2 = 0: before it the limb is straight.
            if p[2] < -1.0 {
                assert!((q[2] - p[2]).abs() < 1e-9, "a vertex before the wrist moved along the arm");
            }
        }
        if flexion.abs() < 40.0 {
            continue;
        }
        flexed += 1;
        let far: Vec<[f64; 2]> = seated
            .iter()
            .zip(&pose.vertices)
            .filter(|(p, _)| p[2] > z_max - 5.0)
            .map(|(p, q)| {
                let t = twisted(p, twist);
                [q[0] - t[0], q[1] - t[1]]
            })
            .collect();
        let n = far.len() as f64;
        let d = far.iter().fold([0.0, 0.0], |a, v| [a[0] + v[0] / n, a[1] + v[1] / n]);
        let toward = twist.to_radians() + if flexion > 0.0 { 0.0 } else { std::f64::consts::PI };
        let off = (d[1].atan2(d[0]) - toward + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
            - std::f64::consts::PI;
        worst_deg = worst_deg.max(off.abs().to_degrees());
        least_mm = least_mm.min(d[0].hypot(d[1]));
    }
    eprintln!(
        "{flexed} instants flexed beyond 40°: the far edge moved ≥ {least_mm:.1} mm sideways, at most {worst_deg:.2}° off the hand's turned plane"
    );
    assert!(flexed > 50, "the take flexes the wrist beyond 40° in only {flexed} of 901 instants");
    assert!(least_mm > 5.0, "the far edge moved only {least_mm} mm at a strong flexion");
    assert!(worst_deg < 2.0, "the far edge moved {worst_deg}° off the flexion plane turned by the twist");
}

/// Held at rest (a calibration's "hold still"), every driving value of every limb scenario
/// stays at its rest value all take.
#[test]
fn a_take_held_at_rest_keeps_every_driving_value_at_rest() {
    for name in ["balloon", "elbow", "wrist", "forearm", "biceps"] {
        let (mut spec, layout, mesh) = common::load(name);
        spec.motion.hold_rest = true;
        let s = stretchcap_sim::Scenario::new(spec, &layout, mesh, 9, 30.0).unwrap();
        let rest = s.pose(0.0).drive;
        for k in 0..=300 {
            assert_eq!(s.pose(k as f64 * 0.1).drive, rest, "{name} moved at {} s", k as f64 * 0.1);
        }
        let moved = rest.iter().any(|v| *v != 0.0 && *v != 1.0);
        assert!(!moved, "{name}: the rest drive is {rest:?}");
    }
}

/// With rest pauses, every limb scenario's driving values are at rest through each pause
/// and move between them.
#[test]
fn rest_pauses_hold_every_driving_value_at_rest_and_the_take_moves_between_them() {
    use stretchcap_sim::scenario::spec::RestPauses;
    for name in ["balloon", "elbow", "wrist", "forearm", "biceps"] {
        let (mut spec, layout, mesh) = common::load(name);
        spec.motion.rest_pauses = Some(RestPauses { every_s: 20.0, hold_s: 4.0 });
        let s = stretchcap_sim::Scenario::new(spec, &layout, mesh, 9, 60.0).unwrap();
        let rest = s.pose(0.0).drive;
        for start in [20.0, 40.0] {
            for k in 0..=40 {
                let t = start + k as f64 * 0.1;
                assert_eq!(s.pose(t).drive, rest, "{name} moved at {t} s, in a pause");
            }
        }
        let moved = (0..200).filter(|k| s.pose(24.5 + *k as f64 * 0.075).drive != rest).count();
        assert!(moved > 150, "{name} stayed at rest between the pauses ({moved} of 200 instants moved)");
    }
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

/// A slid sheet reads the tissue under its new place: at every instant the sliding sheet's
/// mesh is the one a sheet put on that far along and around would have, without sliding.
#[test]
fn a_slid_sheet_is_a_sheet_put_on_where_it_slid_to() {
    let (spec, layout, mesh) = common::load("elbow");
    let sliding = stretchcap_sim::Scenario::new(spec.clone(), &layout, mesh.clone(), 3, 20.0).unwrap();
    let radius = mesh.circumference.unwrap() / std::f64::consts::TAU;
    let mut largest: f64 = 0.0;
    for k in 0..20 {
        let t = k as f64;
        let (along, around) = sliding.slide_mm(t);
        largest = largest.max(along.hypot(around));
        let mut fixed = spec.clone();
        fixed.placement.slide_mm = 0.0;
        fixed.placement.shift_mm[0] += along;
        fixed.placement.rotate_deg += (around / radius).to_degrees();
        let there = stretchcap_sim::Scenario::new(fixed, &layout, mesh.clone(), 3, 20.0).unwrap();
        let (a, b) = (sliding.pose(t), there.pose(t));
        for (p, q) in a.vertices.iter().zip(&b.vertices) {
            let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
            assert!(d < 1e-6, "t = {t}: {d} mm apart");
        }
        let ratios = |p: &stretchcap_sim::Pose| mesh.cell_capacitance_ratios(&p.vertices);
        assert_eq!(ratios(&a).len(), ratios(&b).len());
    }
    assert!(largest > 0.5 && largest <= spec.placement.slide_mm + 1e-9, "slid {largest} mm at most");
}

/// The tissue moves the sheet where the drive does not: with the drive held (the same
/// take), turning the tissue off moves the vertices by no more than its largest motion,
/// and the mesh is exactly the one built from the skin points the tissue moved to.
#[test]
fn moving_tissue_moves_the_sheet_by_its_own_motion() {
    let (spec, layout, mesh) = common::load("wrist");
    let moving = stretchcap_sim::Scenario::new(spec.clone(), &layout, mesh.clone(), 4, 20.0).unwrap();
    let mut still = spec.clone();
    still.tissue.motion_mm = 0.0;
    still.tissue.ovalization = 0.0;
    let still = stretchcap_sim::Scenario::new(still, &layout, mesh.clone(), 4, 20.0).unwrap();
    let mut largest: f64 = 0.0;
    for k in 0..40 {
        let t = k as f64 * 0.5;
        let (a, b) = (moving.pose(t), still.pose(t));
        assert_eq!(a.drive, b.drive, "the drive is the same take's");
        let skin =
            moving.tissue_mm(t).iter().map(|d| (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()).fold(0.0, f64::max);
        assert!(skin <= spec.tissue.motion_mm * 3.0, "t = {t}: skin moved {skin} mm");
        for (p, q) in a.vertices.iter().zip(&b.vertices) {
            let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
            largest = largest.max(d);
        }
    }
    assert!(largest > 1.0, "the tissue moved the sheet {largest} mm at most");
    assert!(largest < 3.0 * spec.tissue.motion_mm * 1.5, "the tissue moved the sheet {largest} mm");
}

/// The cross-section's oval modes are what the cells cannot see: with the drive held (the
/// same take), they move the wrist's sheet by millimetres while, on the straight wrist, the
/// cells' capacitance ratios change by a small fraction of what the same tissue's patches
/// change them by. Bent, skin moved out from the axis is stretched by the bend's curvature
/// times the distance, so there the modes show, and that is reported beside.
#[test]
fn the_oval_modes_move_the_sheet_without_changing_its_cells() {
    let (spec, layout, mesh) = common::load("wrist");
    assert!(spec.tissue.ovalization > 0.0, "on in the wrist scenario");
    let build = |motion_mm: f64, ovalization: f64| {
        let mut s = spec.clone();
        s.placement.slide_mm = 0.0;
        s.tissue.motion_mm = motion_mm;
        s.tissue.ovalization = ovalization;
        stretchcap_sim::Scenario::new(s, &layout, mesh.clone(), 4, 60.0).unwrap()
    };
    let still = build(0.0, 0.0);
    let (oval, patches) = (build(0.0, spec.tissue.ovalization), build(spec.tissue.motion_mm, 0.0));
    // Sums of squares of each field's change of the cells' ratios: [straight, bent].
    let (mut moved, mut oval_sq, mut patch_sq, mut n) = (0.0_f64, [0.0; 2], [0.0; 2], [0; 2]);
    for k in 0..600 {
        let t = k as f64 * 0.1;
        let (a, b, c) = (oval.pose(t), still.pose(t), patches.pose(t));
        assert_eq!(a.drive, b.drive, "the drive is the same take's");
        let bent = usize::from(a.drive[0].abs() > 10.0 || a.drive[1].abs() > 10.0);
        for (p, q) in a.vertices.iter().zip(&b.vertices) {
            moved = moved.max(((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt());
        }
        let r = |p: &stretchcap_sim::Pose| mesh.cell_capacitance_ratios(&p.vertices);
        let (ra, rb, rc) = (r(&a), r(&b), r(&c));
        for ((x, y), z) in ra.iter().zip(&rb).zip(&rc) {
            oval_sq[bent] += (x / y - 1.0).powi(2);
            patch_sq[bent] += (z / y - 1.0).powi(2);
            n[bent] += 1;
        }
    }
    let rms = |sq: [f64; 2], i: usize| 100.0 * (sq[i] / n[i].max(1) as f64).sqrt();
    eprintln!(
        "oval modes: moved {moved:.2} mm; cells straight {:.3} % rms (patches {:.3} %), bent {:.3} % (patches {:.3} %); {} of {} cell samples straight",
        rms(oval_sq, 0),
        rms(patch_sq, 0),
        rms(oval_sq, 1),
        rms(patch_sq, 1),
        n[0],
        n[0] + n[1]
    );
    assert!(n[0] > 1000, "too few straight instants");
    assert!(moved > 1.0, "the oval modes moved the sheet {moved} mm at most");
    assert!(rms(oval_sq, 0) < 0.1 * rms(patch_sq, 0), "straight: oval against patches");
}

/// Donning 0 is the placement as written; any other donning is drawn around it, the same
/// for the same number, with the spreads the scenario gives.
#[test]
fn each_donning_is_its_own_placement_drawn_with_the_written_spreads() {
    use stretchcap_sim::scenario::donned;
    let (spec, _, _) = common::load("wrist");
    let p = &spec.placement;
    assert_eq!(donned(p), *p);
    let at = |k: u64| donned(&stretchcap_sim::scenario::spec::PlacementSpec { donning: k, ..p.clone() });
    assert_eq!(at(4), at(4));
    assert_ne!(at(4), at(5));
    let draws: Vec<_> = (1..=2000).map(at).collect();
    let sd = |f: &dyn Fn(&stretchcap_sim::scenario::spec::PlacementSpec) -> f64| {
        let v: Vec<f64> = draws.iter().map(f).collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
    };
    assert!((sd(&|d| d.rotate_deg) / p.donning_rotate_deg - 1.0).abs() < 0.08);
    assert!((sd(&|d| d.shift_mm[0]) / p.donning_shift_mm - 1.0).abs() < 0.08);
    assert!((sd(&|d| d.prestretch) / p.donning_prestretch - 1.0).abs() < 0.08);
}

/// A sheet put on 3 % tighter than its size is stretched round the limb at its seat: every
/// cell's eq.-7 ratio is 1.03² before anything moves.
#[test]
fn a_prestretched_sheet_reads_its_prestretch_at_the_seat() {
    let (mut spec, layout, mesh) = common::load("elbow");
    spec.placement.prestretch = 0.03;
    let s = stretchcap_sim::Scenario::new(spec, &layout, mesh.clone(), 1, 5.0).unwrap();
    for (c, r) in mesh.cell_capacitance_ratios(&s.seated()).iter().enumerate() {
        assert!((r - 1.03_f64.powi(2)).abs() < 0.01, "cell {c}: {r}");
    }
}

/// Each shipped scenario file says which departures of the capture world are on, with the
/// values the defaults give (so a file and the docs cannot drift apart unnoticed).
#[test]
fn the_shipped_scenarios_state_the_capture_worlds_departures() {
    use stretchcap_sim::scenario::spec::{MocapSpec, PlacementSpec, SensorSpec};
    for name in common::NAMES {
        let text = std::fs::read_to_string(common::scenarios_dir().join(format!("{name}.toml"))).unwrap();
        let mut keys = vec!["c0_spread", "fringing", "resistance_bias", "drift", "spikes_per_min", "rate_hz"];
        keys.extend(["marker_height_mm", "dropouts_per_min", "dropout_s"]);
        let (spec, _, _) = common::load(name);
        if !matches!(name, "poke" | "strings") {
            keys.extend(["slide_mm", "donning_rotate_deg", "donning_shift_mm", "donning_prestretch"]);
            keys.extend(["motion_mm", "patches", "scale_mm", "ovalization"]);
            assert_eq!(spec.tissue, stretchcap_sim::scenario::spec::TissueSpec::default(), "{name}: [tissue]");
            let p = &spec.placement;
            assert_eq!((p.slide_mm, p.donning_prestretch), (3.0, 0.02), "{name}");
            assert_eq!(
                PlacementSpec { rotate_deg: p.rotate_deg, shift_mm: p.shift_mm, ..PlacementSpec::default() },
                *p
            );
        }
        for key in keys {
            assert!(text.lines().any(|l| l.starts_with(&format!("{key} ="))), "{name}.toml does not say {key}");
        }
        assert_eq!(spec.sensor, SensorSpec::default(), "{name}: the file's [sensor] is the documented default");
        let m = &spec.mocap;
        let d = MocapSpec::default();
        assert_eq!(
            (m.rate_hz, m.marker_height_mm, m.dropouts_per_min, m.dropout_s),
            (d.rate_hz, d.marker_height_mm, d.dropouts_per_min, d.dropout_s),
            "{name}"
        );
    }
}
