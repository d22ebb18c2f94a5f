//! The reconstructor against known answers on a small plate.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code

use std::sync::Arc;

use stretchcap_deform::TriMesh;
use stretchcap_learn::{Dataset, LinearRegression, Regressor};
use stretchcap_reconstruct::{ReconstructParams, Reconstructor};

/// A `k × k` vertex plate, 10 mm pitch, in z = 0.
fn plate(k: usize) -> TriMesh {
    let mut v = Vec::new();
    for j in 0..k {
        for i in 0..k {
            v.push([10.0 * i as f64, 10.0 * j as f64, 0.0]);
        }
    }
    let mut t = Vec::new();
    for j in 0..k - 1 {
        for i in 0..k - 1 {
            let a = (j * k + i) as u32;
            let (b, c, d) = (a + 1, a + k as u32, a + k as u32 + 1);
            t.push([a, b, d]);
            t.push([a, d, c]);
        }
    }
    TriMesh::new(v, t).unwrap()
}

/// A linear model whose markers are the rest markers translated by `(c0, 2·c1, −c2)`.
fn translating_model(mesh: &TriMesh, markers: &[u32]) -> Arc<Regressor> {
    let mut set = Dataset::new(3, markers.len());
    for r in 0..40 {
        let c = [(r % 7) as f32 - 3.0, ((r * 3) % 5) as f32 * 0.5, ((r * 5) % 11) as f32 * 0.25];
        let targets: Vec<[f32; 3]> = markers
            .iter()
            .map(|&m| {
                let p = mesh.vertices[m as usize];
                [p[0] as f32 + c[0], p[1] as f32 + 2.0 * c[1], p[2] as f32 - c[2]]
            })
            .collect();
        set.push(0, r, &c, &targets, &vec![true; markers.len()]).unwrap();
    }
    Arc::new(Regressor::Linear(LinearRegression::fit(&set, 0.0).unwrap()))
}

#[test]
fn a_rigidly_moved_marker_set_moves_the_whole_mesh_rigidly() {
    let mesh = plate(8);
    let markers = [0u32, 7, 27, 36, 56, 63];
    let mut r =
        Reconstructor::new(translating_model(&mesh, &markers), &mesh, &markers, ReconstructParams::default()).unwrap();
    assert_eq!((r.cells(), r.markers(), r.vertices()), (3, 6, 64));
    for cells in [[1.0, 2.0, 3.0], [-2.0, 0.5, 1.0], [0.0, 0.0, 0.0]] {
        let predicted = r.predict(&cells).unwrap();
        let shift = [cells[0], 2.0 * cells[1], -cells[2]];
        for (p, &m) in predicted.iter().zip(&markers) {
            let rest = mesh.vertices[m as usize];
            for k in 0..3 {
                assert!((p[k] - rest[k] - shift[k]).abs() < 1e-3, "marker {m}: {p:?}");
            }
        }
        let dense = r.deform(&predicted).unwrap();
        let worst = dense
            .iter()
            .zip(&mesh.vertices)
            .map(|(d, v)| (0..3).map(|k| (d[k] - v[k] - shift[k]).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max);
        assert!(worst < 1e-2, "the dense mesh is {worst} mm off the translated plate");
    }
}

#[test]
fn markers_pulled_apart_stretch_the_mesh_between_them_and_warm_starts_repeat() {
    let mesh = plate(8);
    let markers = [0u32, 7, 56, 63];
    let model = translating_model(&mesh, &markers);
    let mut a = Reconstructor::new(model, &mesh, &markers, ReconstructParams::default()).unwrap();
    // Corners pulled outward by 10 %: the centre stays, the edges' midpoints move out.
    let pulled: Vec<[f64; 3]> = markers
        .iter()
        .map(|&m| {
            let p = mesh.vertices[m as usize];
            [35.0 + 1.1 * (p[0] - 35.0), 35.0 + 1.1 * (p[1] - 35.0), 0.0]
        })
        .collect();
    let first = a.deform(&pulled).unwrap();
    // The dense mesh is blended in f32: within a millionth of its ~80 mm coordinates.
    for (i, &m) in markers.iter().enumerate() {
        let d = first[m as usize];
        assert!((0..3).all(|k| (d[k] - pulled[i][k]).abs() < 1e-4), "marker {m} not at its target: {d:?}");
    }
    let spread = |v: &[[f64; 3]]| v.iter().map(|p| (p[0] - 35.0).abs()).sum::<f64>();
    assert!(spread(&first) > spread(&mesh.vertices), "the mesh did not widen");
    // Same inputs in the same order give the same meshes (the warm start is part of the state).
    let second = a.deform(&pulled).unwrap();
    let model = translating_model(&mesh, &markers);
    let mut b = Reconstructor::new(model, &mesh, &markers, ReconstructParams::default()).unwrap();
    assert_eq!(b.deform(&pulled).unwrap(), first);
    assert_eq!(b.deform(&pulled).unwrap(), second);
    b.reset();
    assert_eq!(b.deform(&pulled).unwrap(), first);
}

#[test]
fn wrong_shapes_are_refused_with_what_differs() {
    let mesh = plate(5);
    let markers = [0u32, 4, 20, 24];
    let model = translating_model(&mesh, &[0, 4, 20]);
    let e = Reconstructor::new(model, &mesh, &markers, ReconstructParams::default()).err().unwrap();
    assert!(e.to_string().contains("9 coordinates") && e.to_string().contains("4 markers"), "{e}");
    let mut r =
        Reconstructor::new(translating_model(&mesh, &markers), &mesh, &markers, ReconstructParams::default()).unwrap();
    let e = r.predict(&[1.0, 2.0]).unwrap_err();
    assert!(e.to_string().contains("2 cells") && e.to_string().contains("reads 3"), "{e}");
    let e = r.predict(&[1.0, f64::NAN, 0.0]).unwrap_err();
    assert!(e.to_string().contains("cell 1"), "{e}");
    let e = r.deform(&[[0.0; 3]; 3]).unwrap_err();
    assert!(e.to_string().contains("3 marker positions for 4"), "{e}");
}

#[test]
fn warming_between_rounds_changes_nothing_a_round_computes() {
    let mesh = plate(8);
    let markers = [0u32, 7, 27, 36, 56, 63];
    let rounds = [[1.0, 2.0, 3.0], [-2.0, 0.5, 1.0], [0.5, -1.0, 2.0]];
    let run = |warms: usize| {
        let model = translating_model(&mesh, &markers);
        let mut r = Reconstructor::new(model, &mesh, &markers, ReconstructParams::default()).unwrap();
        assert!(!r.warm().unwrap(), "nothing to warm before a first round");
        let mut out = Vec::new();
        for (t, cells) in rounds.iter().enumerate() {
            let (m, _) = r.predict_round(t as u64 * 125_000_000, cells).unwrap();
            out.push((m.clone(), r.deform(&m).unwrap()));
            for _ in 0..warms {
                assert!(r.warm().unwrap());
            }
        }
        r.reset();
        assert!(!r.warm().unwrap(), "a reset leaves no warm start to run again");
        out
    };
    assert_eq!(run(3), run(0), "the same markers and meshes to the bit");
}
