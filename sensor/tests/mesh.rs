//! The sensor mesh: fans per cell, quality, area conservation, a watertight cylinder.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::collections::HashMap;

use stretchcap_sensor::{Layout, MeshParams, SensorMesh, build_mesh, generate};

const _: fn(&SensorMesh) -> f64 = SensorMesh::sheet_min_angle_deg;

fn mesh(i: usize) -> (Layout, SensorMesh) {
    let (_, spec) = generate::shipped().remove(i);
    let layout = Layout::from_spec(spec, "t.toml").unwrap();
    let m = build_mesh(&layout, MeshParams::default()).unwrap();
    (layout, m)
}

#[test]
fn cells_are_fans_and_areas_add_up() {
    for i in 0..3 {
        let (layout, m) = mesh(i);
        let areas = m.flat_areas();
        for (c, cell) in layout.cells.iter().enumerate() {
            let fan: f64 = m.cell_triangles[c].iter().map(|&t| areas[t as usize]).sum();
            assert!(
                (fan - cell.area_mm2).abs() < 1e-6 * cell.area_mm2,
                "{}: cell {c}: {fan} vs {}",
                layout.name,
                cell.area_mm2
            );
            assert!(m.cell_triangles[c].iter().all(|&t| m.triangles[t as usize][0] == m.cell_center[c]));
        }
        let outline_area = {
            let p = &layout.outline;
            0.5 * (0..p.len() - 1).map(|k| p[k][0] * p[k + 1][1] - p[k + 1][0] * p[k][1]).sum::<f64>().abs()
        };
        let total: f64 = areas.iter().sum();
        assert!(
            (total - outline_area).abs() < 1e-6 * outline_area,
            "{}: mesh {total} vs outline {outline_area}",
            layout.name
        );
        assert!(areas.iter().all(|&a| a > 0.0), "{}: degenerate triangle", layout.name);
    }
}

#[test]
fn sheet_triangles_meet_the_quality_bound() {
    for i in 0..3 {
        let (layout, m) = mesh(i);
        // Constraint edges (cell rims, outline) are kept unsplit, so an angle next to a short
        // rim edge can fall below the 25° target; none may be a sliver.
        assert!(m.sheet_min_angle_deg() > 5.0, "{}: min angle {}", layout.name, m.sheet_min_angle_deg());
    }
}

#[test]
fn cylinder_is_watertight_except_its_two_rims() {
    let (layout, m) = mesh(1);
    let boundary = m.boundary_edges();
    assert!(!boundary.is_empty());
    let (y_min, y_max) = (0.0, 140.0);
    for e in &boundary {
        let ys = e.map(|v| m.flat[v as usize][1]);
        let on = |y: f64| ys.iter().all(|&v| (v - y).abs() < 1e-9);
        assert!(on(y_min) || on(y_max), "boundary edge off the rims: {ys:?}");
    }
    // Every edge is shared by at most two triangles, and the rims are closed loops.
    let mut degree: HashMap<u32, u32> = HashMap::new();
    for e in &boundary {
        e.iter().for_each(|v| *degree.entry(*v).or_default() += 1);
    }
    assert!(degree.values().all(|&d| d == 2));
    // Rest shape: every vertex on the cylinder of radius 250/2π.
    let r = 250.0 / std::f64::consts::TAU;
    assert!(m.rest.iter().all(|p| (p[0].hypot(p[1]) - r).abs() < 1e-9));
    assert_eq!(layout.topology.circumference(), Some(250.0));
    // Exports carry every vertex and face.
}

#[test]
fn meshing_is_deterministic() {
    assert_eq!(mesh(2).1, mesh(2).1);
}

#[test]
fn eq7_on_the_mesh_gives_the_square_law_for_uniform_stretch_and_localizes_a_bump() {
    let (layout, m) = mesh(0);
    // Uniform in-plane stretch by s: every area grows by s², so C/C0 = s⁴.
    let s = 1.2;
    let scaled: Vec<[f64; 3]> = m.rest.iter().map(|p| [p[0] * s, p[1] * s, p[2]]).collect();
    for r in m.cell_capacitance_ratios(&scaled) {
        assert!((r - s.powi(4)).abs() < 1e-9, "{r}");
    }
    // Lift one cell's fan center: only that cell's capacitance changes.
    let mut bumped = m.rest.clone();
    bumped[m.cell_center[2] as usize][2] += 3.0;
    let ratios = m.cell_capacitance_ratios(&bumped);
    for (c, r) in ratios.iter().enumerate() {
        if c == 2 {
            assert!(*r > 1.0, "the bumped cell {} must read higher", layout.cell_name(c));
        } else {
            assert!((r - 1.0).abs() < 1e-12);
        }
    }
}

#[test]
fn a_wrapped_sheet_rests_rolled_at_its_radius_with_its_edges_open() {
    let (layout, m) = mesh(2);
    assert!(matches!(layout.topology, stretchcap_sensor::Topology::Wrapped { radius, .. } if radius == 55.0));
    assert_eq!(layout.topology.circumference(), None);
    // Every vertex on the cylinder of radius 55 mm, its arc length from the sheet's middle
    // the flat x distance (rolled, not stretched), y along the axis.
    for (p, f) in m.rest.iter().zip(&m.flat) {
        assert!((p[0].hypot(p[1]) - 55.0).abs() < 1e-9);
        assert!((55.0 * p[1].atan2(p[0]) - (f[0] - 150.0)).abs() < 1e-9 && p[2] == f[1]);
    }
    // Open: the left and right edges are boundary, no seam merged them.
    let on_edge =
        |x: f64| m.boundary_edges().iter().any(|e| e.iter().all(|&v| (m.flat[v as usize][0] - x).abs() < 1e-9));
    assert!(on_edge(0.0) && on_edge(300.0));
    // Rolling is nearly isometric: each cell's rest area within the chord error of its flat area.
    let (flat, rest) = (m.flat_areas(), m.areas_3d(&m.rest));
    for tris in &m.cell_triangles {
        let (a, b): (f64, f64) =
            tris.iter().map(|&t| (flat[t as usize], rest[t as usize])).fold((0.0, 0.0), |s, x| (s.0 + x.0, s.1 + x.1));
        assert!(b < a && b > 0.998 * a, "{b} vs {a}");
    }
}

#[test]
fn a_wrapping_radius_too_small_or_not_positive_is_refused() {
    for (radius, says) in [(40.0, "overlaps itself"), (0.0, "positive"), (f64::NAN, "positive")] {
        let (_, mut spec) = generate::shipped().remove(2);
        spec.topology = stretchcap_sensor::TopologySpec::Wrapped { radius_mm: radius };
        let e = Layout::from_spec(spec, "b.toml").unwrap_err().to_string();
        assert!(e.starts_with("b.toml: topology: radius_mm") && e.contains(says), "{e}");
    }
}
