//! `stretchcap mesh deform` on a user's OBJ and handle CSV, both methods.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::process::Command;

fn grid_obj(k: usize) -> String {
    let mut s = String::new();
    for y in 0..=k {
        for x in 0..=k {
            s.push_str(&format!("v {x} {y} 0\n"));
        }
    }
    let id = |x: usize, y: usize| y * (k + 1) + x + 1;
    for y in 0..k {
        for x in 0..k {
            s.push_str(&format!("f {} {} {} {}\n", id(x, y), id(x + 1, y), id(x + 1, y + 1), id(x, y + 1)));
        }
    }
    s
}

fn read_obj(text: &str) -> Vec<[f64; 3]> {
    text.lines()
        .filter_map(|l| l.strip_prefix("v "))
        .map(|l| {
            let c: Vec<f64> = l.split_whitespace().map(|p| p.parse().unwrap()).collect();
            [c[0], c[1], c[2]]
        })
        .collect()
}

#[test]
fn mesh_deform_moves_the_handles_and_keeps_a_rigid_motion_rigid() {
    let dir = tempfile::tempdir().unwrap();
    let k = 10;
    let mesh = dir.path().join("grid.obj");
    std::fs::write(&mesh, grid_obj(k)).unwrap();
    // A rotation by 90° about z and a shift, applied to four scattered vertices.
    let rigid = |p: [f64; 3]| [-p[1] + 3.0, p[0] - 2.0, p[2] + 7.0];
    let picks = [0usize, k, 60, 118];
    let coords = |v: usize| [(v % (k + 1)) as f64, (v / (k + 1)) as f64, 0.0];
    let mut csv = String::from("vertex,x,y,z\n");
    for &v in &picks {
        let q = rigid(coords(v));
        csv.push_str(&format!("{v},{},{},{}\n", q[0], q[1], q[2]));
    }
    let handles = dir.path().join("h.csv");
    std::fs::write(&handles, csv).unwrap();
    for method in ["arap", "biharmonic"] {
        let out = dir.path().join(format!("{method}.obj"));
        let o = Command::new(env!("CARGO_BIN_EXE_stretchcap"))
            .args(["mesh", "deform", "--mesh", mesh.to_str().unwrap(), "--handles", handles.to_str().unwrap()])
            .args(["--method", method, "--iterations", "5", "--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let x = read_obj(&std::fs::read_to_string(&out).unwrap());
        assert_eq!(x.len(), (k + 1) * (k + 1));
        let worst = (0..x.len())
            .map(|v| {
                let q = rigid(coords(v));
                (0..3).map(|c| (x[v][c] - q[c]).abs()).fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        assert!(worst < 1e-4, "{method}: {worst}");
    }
    // A handle that names a vertex the mesh lacks is reported with its line.
    std::fs::write(&handles, "vertex,x,y,z\n0,0,0,0\n500,1,2,3\n").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_stretchcap"))
        .args(["mesh", "deform", "--mesh", mesh.to_str().unwrap(), "--handles", handles.to_str().unwrap()])
        .args(["--out", dir.path().join("x.obj").to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("line 3") && err.contains("vertex 500"), "{err}");
}
