//! How far the sheet is stretched: per triangle, the principal stretches of the map from the
//! flat sheet to its deformed shape, and whether a triangle turned over.

use stretchcap_sensor::SensorMesh;

use crate::geom::{V3, add, cross, dot, sub};

/// One triangle's stretch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleStretch {
    /// The largest principal stretch (length ratio).
    pub max: f64,
    /// The smallest principal stretch.
    pub min: f64,
    /// Area ratio (deformed / flat).
    pub area: f64,
}

/// Each triangle's principal stretches from the flat sheet to `positions`.
pub fn triangle_stretches(mesh: &SensorMesh, positions: &[V3]) -> Vec<TriangleStretch> {
    (0..mesh.triangles.len())
        .map(|t| {
            let [a, b, c] = mesh.flat_triangle(t);
            let [p, q, r] = mesh.triangles[t].map(|v| positions[v as usize]);
            // Flat edge matrix E (2×2) and deformed edges D (3×2): F = D E⁻¹, C = FᵀF.
            let (e1, e2) = ([b[0] - a[0], b[1] - a[1]], [c[0] - a[0], c[1] - a[1]]);
            let det = e1[0] * e2[1] - e2[0] * e1[1];
            let inv = [[e2[1] / det, -e2[0] / det], [-e1[1] / det, e1[0] / det]];
            let (d1, d2) = (sub(q, p), sub(r, p));
            let f_col = |j: usize| add(crate::geom::scale(d1, inv[0][j]), crate::geom::scale(d2, inv[1][j]));
            let (f1, f2) = (f_col(0), f_col(1));
            let (c11, c12, c22) = (dot(f1, f1), dot(f1, f2), dot(f2, f2));
            let mean = 0.5 * (c11 + c22);
            let disc = (0.25 * (c11 - c22).powi(2) + c12 * c12).sqrt();
            TriangleStretch {
                max: (mean + disc).max(0.0).sqrt(),
                min: (mean - disc).max(0.0).sqrt(),
                area: (c11 * c22 - c12 * c12).max(0.0).sqrt(),
            }
        })
        .collect()
}

/// How many triangles face against the surface's outward normal at their corners (turned
/// over, or degenerate).
pub fn inverted_triangles(mesh: &SensorMesh, positions: &[V3], normals: &[V3]) -> usize {
    mesh.triangles
        .iter()
        .filter(|t| {
            let [p, q, r] = t.map(|v| positions[v as usize]);
            let n = cross(sub(q, p), sub(r, p));
            let outward = t.iter().fold([0.0; 3], |acc, &v| add(acc, normals[v as usize]));
            dot(n, outward) <= 0.0
        })
        .count()
}
