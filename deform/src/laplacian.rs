//! The cotangent Laplacian and the lumped mass matrix.
//!
//! Edge weight `w_ij = ½ (cot α + cot β)` over the one or two angles opposite the edge. `L`
//! is positive semi-definite: `L_ij = −w_ij`, `L_ii = Σ_j w_ij`, so `L·1 = 0`. A closed
//! surface (the sensor's cylinder, whose seam vertices are shared) simply has every edge in
//! two triangles. The mass matrix is barycentric: a third of each triangle's area to each of
//! its vertices.

use std::collections::BTreeMap;

use faer::sparse::{SparseColMat, Triplet};

use crate::DeformError;
use crate::trimesh::{TriMesh, cross, dot, norm, sub};

/// The cotangent weight of every edge `(i, j)` with `i < j`.
pub fn cotangent_weights(mesh: &TriMesh) -> BTreeMap<(u32, u32), f64> {
    let mut w = BTreeMap::new();
    for t in &mesh.triangles {
        for k in 0..3 {
            let (o, a, b) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
            let (u, v) = (
                sub(mesh.vertices[a as usize], mesh.vertices[o as usize]),
                sub(mesh.vertices[b as usize], mesh.vertices[o as usize]),
            );
            let sin = norm(cross(u, v));
            let cot = if sin > 1e-300 { dot(u, v) / sin } else { 0.0 };
            *w.entry((a.min(b), a.max(b))).or_insert(0.0) += 0.5 * cot;
        }
    }
    w
}

/// The cotangent Laplacian (`n × n`, positive semi-definite) from edge weights.
pub fn laplacian_from_weights(
    n: usize,
    weights: &BTreeMap<(u32, u32), f64>,
) -> Result<SparseColMat<usize, f64>, DeformError> {
    let mut diag = vec![0.0; n];
    let mut entries = Vec::with_capacity(2 * weights.len() + n);
    for (&(i, j), &w) in weights {
        let (i, j) = (i as usize, j as usize);
        entries.push(Triplet::new(i, j, -w));
        entries.push(Triplet::new(j, i, -w));
        diag[i] += w;
        diag[j] += w;
    }
    entries.extend(diag.iter().enumerate().map(|(i, &d)| Triplet::new(i, i, d)));
    SparseColMat::try_new_from_triplets(n, n, &entries).map_err(|e| DeformError::Mesh(format!("Laplacian: {e:?}")))
}

/// The cotangent Laplacian of `mesh`.
pub fn cotangent_laplacian(mesh: &TriMesh) -> Result<SparseColMat<usize, f64>, DeformError> {
    laplacian_from_weights(mesh.len(), &cotangent_weights(mesh))
}

/// Each vertex's lumped (barycentric) mass: a third of the area of its triangles.
pub fn lumped_mass(mesh: &TriMesh) -> Vec<f64> {
    let mut m = vec![0.0; mesh.len()];
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|v| mesh.vertices[v as usize]);
        let area = 0.5 * norm(cross(sub(b, a), sub(c, a)));
        for &v in t {
            m[v as usize] += area / 3.0;
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    /// A `k × k` grid of unit squares, each split into two triangles, optionally rolled into
    /// a closed cylinder of circumference `k` (the last column joined to the first).
    pub(crate) fn grid(k: usize, closed: bool) -> TriMesh {
        let cols = if closed { k } else { k + 1 };
        let mut v = Vec::new();
        for y in 0..=k {
            for x in 0..cols {
                if closed {
                    let a = x as f64 / k as f64 * std::f64::consts::TAU;
                    let r = k as f64 / std::f64::consts::TAU;
                    v.push([r * a.cos(), r * a.sin(), y as f64]);
                } else {
                    v.push([x as f64, y as f64, 0.0]);
                }
            }
        }
        let id = |x: usize, y: usize| (y * cols + x % cols) as u32;
        let mut t = Vec::new();
        for y in 0..k {
            for x in 0..k {
                t.push([id(x, y), id(x + 1, y), id(x + 1, y + 1)]);
                t.push([id(x, y), id(x + 1, y + 1), id(x, y + 1)]);
            }
        }
        TriMesh::new(v, t).unwrap()
    }

    fn apply(l: &SparseColMat<usize, f64>, x: &[f64]) -> Vec<f64> {
        let xv = Mat::from_fn(x.len(), 1, |i, _| x[i]);
        let y = l * &xv;
        (0..x.len()).map(|i| y[(i, 0)]).collect()
    }

    #[test]
    fn grid_laplacian_is_the_five_point_stencil_and_kills_linear_functions_inside() {
        let m = grid(4, false);
        let l = cotangent_laplacian(&m).unwrap();
        // On right-isoceles triangles the cotangent Laplacian is the 5-point stencil.
        let centre = 2 * 5 + 2;
        let row: Vec<f64> = (0..m.len())
            .map(|j| apply(&l, &(0..m.len()).map(|k| f64::from(u8::from(k == j))).collect::<Vec<_>>())[centre])
            .collect();
        assert!((row[centre] - 4.0).abs() < 1e-12);
        for n in [centre - 1, centre + 1, centre - 5, centre + 5] {
            assert!((row[n] + 1.0).abs() < 1e-12, "{n}: {}", row[n]);
        }
        let lin: Vec<f64> = m.vertices.iter().map(|p| 2.0 * p[0] - 3.0 * p[1] + 1.0).collect();
        let y = apply(&l, &lin);
        for (i, p) in m.vertices.iter().enumerate() {
            let inside = p[0] > 0.0 && p[0] < 4.0 && p[1] > 0.0 && p[1] < 4.0;
            if inside {
                assert!(y[i].abs() < 1e-12, "vertex {i}: {}", y[i]);
            }
        }
        assert!(apply(&l, &vec![1.0; m.len()]).iter().all(|v| v.abs() < 1e-12));
        let mass: f64 = lumped_mass(&m).iter().sum();
        assert!((mass - 16.0).abs() < 1e-12);
    }

    #[test]
    fn closed_cylinder_has_no_boundary_and_its_laplacian_is_symmetric() {
        let m = grid(12, true);
        let w = cotangent_weights(&m);
        let l = cotangent_laplacian(&m).unwrap();
        let d = l.to_dense();
        for i in 0..m.len() {
            for j in 0..m.len() {
                assert!((d[(i, j)] - d[(j, i)]).abs() < 1e-12);
            }
        }
        // A vertex of the seam column has six edges like any other.
        let seam = 12 * 3;
        assert_eq!(w.keys().filter(|&&(i, j)| i == seam || j == seam).count(), 6);
        // The diagonals face right angles on both sides: weight zero, up to rounding.
        assert!(w.values().all(|&x| x > -1e-9));
        assert!(apply(&l, &vec![1.0; m.len()]).iter().all(|v| v.abs() < 1e-12));
    }
}
