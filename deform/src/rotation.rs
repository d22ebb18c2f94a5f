//! The rotation that best maps rest edges onto deformed ones.

use faer::Mat;

/// A row-major 3 × 3 matrix.
pub(crate) type M3 = [[f64; 3]; 3];

/// The identity.
pub(crate) const IDENTITY: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// The rotation `R` maximizing `tr(R · s)`, where `s = Σ w · e · dᵀ` over rest edges `e` and
/// deformed edges `d`: `R = V Uᵀ` from `s = U Σ Vᵀ`, with the sign of `U`'s column of the
/// smallest singular value flipped if that would be a reflection (Sorkine & Alexa 2007).
pub(crate) fn best_rotation(s: &M3) -> M3 {
    let m = Mat::from_fn(3, 3, |i, j| s[i][j]);
    let Ok(svd) = m.svd() else { return IDENTITY };
    let (u, v) = (svd.U(), svd.V());
    let mut r = [[0.0; 3]; 3];
    let prod = |u_sign: f64, r: &mut M3| {
        for (i, row) in r.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = (0..3).map(|k| v[(i, k)] * u[(j, k)] * if k == 2 { u_sign } else { 1.0 }).sum();
            }
        }
    };
    prod(1.0, &mut r);
    if det(&r) < 0.0 {
        prod(-1.0, &mut r);
    }
    r
}

/// The determinant.
pub(crate) fn det(m: &M3) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// `m · v`.
pub(crate) fn apply(m: &M3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rot_z(a: f64) -> M3 {
        [[a.cos(), -a.sin(), 0.0], [a.sin(), a.cos(), 0.0], [0.0, 0.0, 1.0]]
    }

    #[test]
    fn recovers_a_rotation_from_rotated_edges_and_never_reflects() {
        let r = rot_z(0.7);
        let edges = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.3, 0.1, 1.5]];
        let mut s = [[0.0; 3]; 3];
        for e in edges {
            let d = apply(&r, e);
            for i in 0..3 {
                for j in 0..3 {
                    s[i][j] += e[i] * d[j];
                }
            }
        }
        let got = best_rotation(&s);
        for i in 0..3 {
            for j in 0..3 {
                assert!((got[i][j] - r[i][j]).abs() < 1e-12);
            }
        }
        // Mirrored edges: the best proper rotation, determinant +1.
        let mirror = [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!((det(&best_rotation(&mirror)) - 1.0).abs() < 1e-12);
    }
}

/// A rigid motion `x ↦ r · x + t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    /// The rotation, row-major.
    pub r: [[f64; 3]; 3],
    /// The translation.
    pub t: [f64; 3],
}

impl Rigid {
    /// The identity motion.
    pub const IDENTITY: Rigid = Rigid { r: IDENTITY, t: [0.0; 3] };

    /// Applies the motion to `p`.
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let q = apply(&self.r, p);
        [q[0] + self.t[0], q[1] + self.t[1], q[2] + self.t[2]]
    }

    /// The inverse motion.
    pub fn inverse(&self) -> Rigid {
        let rt = [0, 1, 2].map(|i| [0, 1, 2].map(|j| self.r[j][i]));
        let t = apply(&rt, self.t);
        Rigid { r: rt, t: [-t[0], -t[1], -t[2]] }
    }
}

/// The rigid motion taking `src` closest to `dst` in least squares (Kabsch / orthogonal
/// Procrustes, no scaling). With fewer than three points, or collinear ones, the rotation
/// is the best one in the remaining freedom (identity for one point).
pub fn procrustes(src: &[[f64; 3]], dst: &[[f64; 3]]) -> Rigid {
    let n = src.len().min(dst.len());
    if n == 0 {
        return Rigid::IDENTITY;
    }
    let mean = |p: &[[f64; 3]]| {
        let s = p[..n].iter().fold([0.0; 3], |a, q| [a[0] + q[0], a[1] + q[1], a[2] + q[2]]);
        s.map(|c| c / n as f64)
    };
    let (cs, cd) = (mean(src), mean(dst));
    let mut s = [[0.0; 3]; 3];
    for k in 0..n {
        let (e, d) = ([0, 1, 2].map(|i| src[k][i] - cs[i]), [0, 1, 2].map(|i| dst[k][i] - cd[i]));
        for i in 0..3 {
            for j in 0..3 {
                s[i][j] += e[i] * d[j];
            }
        }
    }
    let r = if n == 1 { IDENTITY } else { best_rotation(&s) };
    let rc = apply(&r, cs);
    Rigid { r, t: [cd[0] - rc[0], cd[1] - rc[1], cd[2] - rc[2]] }
}

#[cfg(test)]
mod procrustes_tests {
    use super::*;

    #[test]
    fn procrustes_recovers_a_rigid_motion_from_three_points() {
        let a = 0.9f64;
        let truth =
            Rigid { r: [[a.cos(), 0.0, a.sin()], [0.0, 1.0, 0.0], [-a.sin(), 0.0, a.cos()]], t: [10.0, -4.0, 2.5] };
        let src = [[0.0, 0.0, 0.0], [30.0, 0.0, 0.0], [0.0, 20.0, 5.0]];
        let dst: Vec<[f64; 3]> = src.iter().map(|&p| truth.apply(p)).collect();
        let got = procrustes(&src, &dst);
        for p in src {
            let (x, y) = (got.apply(p), truth.apply(p));
            assert!((0..3).all(|k| (x[k] - y[k]).abs() < 1e-9));
        }
        let back = got.inverse().apply(got.apply([1.0, 2.0, 3.0]));
        assert!((0..3).all(|k| (back[k] - [1.0, 2.0, 3.0][k]).abs() < 1e-12));
    }
}
