//! The deformations on the shipped sensor mesh: constraints met, rigid motions reproduced,
//! energy never rising, and how close each comes to the simulator's deformed skin from the
//! 21 marker vertices alone.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::path::Path;

use stretchcap_deform::arap::{Arap, Handle};
use stretchcap_deform::subspace::{HandleTarget, SubspaceArap, SubspaceParams};
use stretchcap_deform::{Rigid, TriMesh};
use stretchcap_sensor::Layout;
use stretchcap_sensor::mesh::{MeshParams, build_mesh};
use stretchcap_sim::Scenario;
use stretchcap_sim::scenario::spec::ScenarioSpec;

fn scenario(name: &str) -> Scenario {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenarios");
    let spec: ScenarioSpec = stretchcap_settings::load_toml(&dir.join(format!("{name}.toml"))).unwrap();
    let layout_path = dir.join(&spec.layout);
    let layout = Layout::from_toml(&std::fs::read_to_string(&layout_path).unwrap(), "layout").unwrap();
    let mesh = build_mesh(&layout, MeshParams::default()).unwrap();
    Scenario::new(spec, &layout, mesh, 3, 20.0).unwrap()
}

fn rest(s: &Scenario) -> TriMesh {
    TriMesh::new(s.mesh.rest.clone(), s.mesh.triangles.clone()).unwrap()
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn some_rigid() -> Rigid {
    let (a, b) = (0.8f64, -0.4f64);
    let rz = [[a.cos(), -a.sin(), 0.0], [a.sin(), a.cos(), 0.0], [0.0, 0.0, 1.0]];
    let rx = [[1.0, 0.0, 0.0], [0.0, b.cos(), -b.sin()], [0.0, b.sin(), b.cos()]];
    let r = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| rz[i][k] * rx[k][j]).sum()));
    Rigid { r, t: [120.0, -35.0, 410.0] }
}

/// The most bent instant of a scenario in its first 20 s.
fn bent_pose(s: &Scenario) -> Vec<[f64; 3]> {
    let rest = &s.mesh.rest;
    (0..200)
        .map(|k| s.pose(k as f64 * 0.1).vertices)
        .max_by(|a, b| {
            let d = |v: &Vec<[f64; 3]>| v.iter().zip(rest).map(|(p, q)| dist(*p, *q)).sum::<f64>();
            d(a).total_cmp(&d(b))
        })
        .unwrap()
}

#[test]
fn arap_meets_its_constraints_reproduces_rigid_motions_and_never_raises_its_energy() {
    let s = scenario("elbow");
    let mesh = rest(&s);
    let mut arap = Arap::new(&mesh);
    // A rigid motion of every marker vertex moves the whole mesh rigidly.
    let g = some_rigid();
    let handles: Vec<Handle> =
        s.marker_vertices.iter().map(|&v| Handle { vertex: v, position: g.apply(mesh.vertices[v as usize]) }).collect();
    let sol = arap.solve(&handles, None, 3).unwrap();
    let worst = sol.positions.iter().zip(&mesh.vertices).map(|(x, p)| dist(*x, g.apply(*p))).fold(0.0, f64::max);
    assert!(worst < 1e-6, "rigid motion reproduced within {worst} mm");
    // The bent elbow's marker positions as constraints.
    let bent = bent_pose(&s);
    let handles: Vec<Handle> =
        s.marker_vertices.iter().map(|&v| Handle { vertex: v, position: bent[v as usize] }).collect();
    let sol = arap.solve(&handles, None, 12).unwrap();
    for h in &handles {
        assert!(dist(sol.positions[h.vertex as usize], h.position) < 1e-9);
    }
    for w in sol.energies.windows(2) {
        assert!(w[1] <= w[0] * (1.0 + 1e-9), "energy rose: {:?}", sol.energies);
    }
    assert!(sol.energies.last().unwrap() < &(0.5 * sol.energies[0]), "{:?}", sol.energies);
    assert!(!sol.factored, "the rigid test above constrained the same vertices");
    let again = arap.solve(&handles, Some(&sol.positions), 1).unwrap();
    assert!(!again.factored, "the same constraint set reuses its factorization");
    assert_eq!(arap.cached_factorizations(), 1);
    let fewer: Vec<Handle> = handles.iter().copied().step_by(2).collect();
    assert!(arap.solve(&fewer, Some(&sol.positions), 1).unwrap().factored);
}

#[test]
fn subspace_arap_meets_its_constraints_with_any_subset_and_reproduces_rigid_motions() {
    let s = scenario("wrist");
    let mesh = rest(&s);
    let mut model = SubspaceArap::new(&mesh, &s.marker_vertices, SubspaceParams::default()).unwrap();
    let g = some_rigid();
    let targets: Vec<HandleTarget> = (0..s.marker_vertices.len())
        .map(|h| HandleTarget { handle: h, position: g.apply(mesh.vertices[s.marker_vertices[h] as usize]) })
        .collect();
    let sol = model.solve(&targets, None, 3).unwrap();
    // The dense positions are blended in f32 (`SubspaceArap::positions`): within a
    // millionth of the coordinates' size.
    let x = model.positions(&sol.transforms);
    let size = mesh.vertices.iter().map(|p| dist(g.apply(*p), [0.0; 3])).fold(0.0, f64::max);
    let worst = x.iter().zip(&mesh.vertices).map(|(x, p)| dist(*x, g.apply(*p))).fold(0.0, f64::max);
    assert!(worst < 1e-6 * size, "rigid motion reproduced within {worst} mm (coordinates up to {size} mm)");
    let x = model.vertex_positions(&sol.transforms, &s.marker_vertices);
    let worst = s
        .marker_vertices
        .iter()
        .zip(&x)
        .map(|(&v, x)| dist(*x, g.apply(mesh.vertices[v as usize])))
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "rigid motion of the markers reproduced within {worst} mm");
    // Half the markers constrained (as when the rest are occluded): constraints met, the
    // energy never rises, and the set's KKT system is cached.
    let bent = bent_pose(&s);
    let half: Vec<HandleTarget> = (0..s.marker_vertices.len())
        .step_by(2)
        .map(|h| HandleTarget { handle: h, position: bent[s.marker_vertices[h] as usize] })
        .collect();
    let sol = model.solve(&half, None, 15).unwrap();
    let x = model.vertex_positions(&sol.transforms, &s.marker_vertices);
    for t in &half {
        assert!(dist(x[t.handle], t.position) < 1e-6, "handle {}", t.handle);
    }
    for w in sol.energies.windows(2) {
        assert!(w[1] <= w[0] * (1.0 + 1e-9) + 1e-9, "energy rose: {:?}", sol.energies);
    }
    let all = model.positions(&sol.transforms);
    assert_eq!(all.len(), mesh.len());
    for (h, &v) in s.marker_vertices.iter().enumerate() {
        assert!(dist(all[v as usize], x[h]) < 1e-4);
    }
    assert!(!model.solve(&half, Some(&sol.transforms), 1).unwrap().factored);
    // As-similar-as-possible (clusters may scale): the same guarantees.
    let mut similar =
        SubspaceArap::new(&mesh, &s.marker_vertices, SubspaceParams { scale: Some([0.5, 2.0]), ..Default::default() })
            .unwrap();
    let sol = similar.solve(&half, None, 15).unwrap();
    let x = similar.vertex_positions(&sol.transforms, &s.marker_vertices);
    for t in &half {
        assert!(dist(x[t.handle], t.position) < 1e-6, "handle {}", t.handle);
    }
    for w in sol.energies.windows(2) {
        assert!(w[1] <= w[0] * (1.0 + 1e-9) + 1e-9, "energy rose: {:?}", sol.energies);
    }
}

/// How far each method puts the skin from the simulator's, given the marker vertices.
#[test]
fn both_methods_recover_the_bent_skin_from_the_markers() {
    for name in ["elbow", "wrist"] {
        let s = scenario(name);
        let mesh = rest(&s);
        let bent = bent_pose(&s);
        let handles: Vec<Handle> =
            s.marker_vertices.iter().map(|&v| Handle { vertex: v, position: bent[v as usize] }).collect();
        let full = Arap::new(&mesh).solve(&handles, None, 30).unwrap().positions;
        let mut model = SubspaceArap::new(&mesh, &s.marker_vertices, SubspaceParams::default()).unwrap();
        let targets: Vec<HandleTarget> =
            handles.iter().enumerate().map(|(h, t)| HandleTarget { handle: h, position: t.position }).collect();
        let solved = model.solve(&targets, None, 30).unwrap();
        let sub = model.positions(&solved.transforms);
        let stats = |x: &[[f64; 3]]| {
            let d: Vec<f64> = x.iter().zip(&bent).map(|(a, b)| dist(*a, *b)).collect();
            (d.iter().sum::<f64>() / d.len() as f64, d.iter().copied().fold(0.0, f64::max))
        };
        let moved = stats(&mesh.vertices);
        let (fa, sa) = (stats(&full), stats(&sub));
        eprintln!(
            "{name}: rest {:.2}/{:.2} mm, ARAP {:.2}/{:.2} mm, subspace {:.2}/{:.2} mm (mean/max from the truth)",
            moved.0, moved.1, fa.0, fa.1, sa.0, sa.1
        );
        assert!(fa.0 < 0.25 * moved.0, "{name}: ARAP mean {} vs {} mm moved", fa.0, moved.0);
        assert!(sa.0 < 0.25 * moved.0, "{name}: subspace mean {} vs {} mm moved", sa.0, moved.0);
    }
}

/// `positions` blends each handle's transform by the coordinates and applies the blend; that
/// is `B T` with `B_i = [W_ij p_iᵀ, W_ij]_j` summed in another order. Checked against `B T`
/// written out, for transforms far from rigid.
#[test]
fn subspace_positions_are_the_basis_times_the_transforms() {
    use faer::Mat;
    let s = scenario("elbow");
    let mesh = rest(&s);
    let model = SubspaceArap::new(&mesh, &s.marker_vertices, SubspaceParams::default()).unwrap();
    let w = stretchcap_deform::biharmonic::biharmonic_coordinates(&mesh, &s.marker_vertices).unwrap().weights;
    let m = s.marker_vertices.len();
    let t = Mat::from_fn(4 * m, 3, |r, c| {
        let x = (r * 7 + c * 13) as f64;
        if r % 4 == 3 { 50.0 * x.sin() } else { (r % 4 == c) as u8 as f64 + 0.3 * x.cos() }
    });
    let x = model.positions(&t);
    let picked = model.vertex_positions(&t, &s.marker_vertices);
    let mut worst = 0.0f64;
    for (i, p) in mesh.vertices.iter().enumerate() {
        let direct: [f64; 3] = [0, 1, 2].map(|c| {
            (0..m)
                .map(|j| {
                    w[(i, j)]
                        * (p[0] * t[(4 * j, c)]
                            + p[1] * t[(4 * j + 1, c)]
                            + p[2] * t[(4 * j + 2, c)]
                            + t[(4 * j + 3, c)])
                })
                .sum()
        });
        worst = worst.max(dist(x[i], direct));
    }
    // `positions` blends in f32 (the live path's mesh); `vertex_positions` in f64.
    assert!(worst < 1e-4, "positions differ from B T by {worst} mm");
    for (h, &v) in s.marker_vertices.iter().enumerate() {
        let p = mesh.vertices[v as usize];
        let direct: [f64; 3] = [0, 1, 2].map(|c| {
            (0..m)
                .map(|j| {
                    w[(v as usize, j)]
                        * (p[0] * t[(4 * j, c)]
                            + p[1] * t[(4 * j + 1, c)]
                            + p[2] * t[(4 * j + 2, c)]
                            + t[(4 * j + 3, c)])
                })
                .sum()
        });
        assert!(dist(picked[h], direct) < 1e-9, "marker {h}");
        assert!(dist(picked[h], x[v as usize]) < 1e-4, "marker {h}");
    }
}
