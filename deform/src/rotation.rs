//! The rotation that best maps rest edges onto deformed ones.

/// A row-major 3 × 3 matrix.
pub(crate) type M3 = [[f64; 3]; 3];

/// The identity.
pub(crate) const IDENTITY: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// The rotation `R` maximizing `tr(R · s)`, where `s = Σ w · e · dᵀ` over rest edges `e` and
/// deformed edges `d` (Sorkine & Alexa 2007's local step), as Horn's (1987) unit quaternion:
/// the eigenvector of the largest eigenvalue of a symmetric 4 × 4 matrix made from `s`,
/// found from its characteristic polynomial (Theobald's QCP), or by cyclic Jacobi sweeps
/// where that is ill-conditioned. The maximizer over proper rotations is the one the SVD
/// gives (`R = V diag(1, 1, det) Uᵀ` from `s = U Σ Vᵀ`); this is written here instead of a
/// general SVD because the live path takes hundreds of these a frame: a 3 × 3 SVD through
/// faer's general routine took 1–2 µs, Jacobi sweeps alone 1.4 µs, this 0.23 µs (random
/// matrices, one core).
pub(crate) fn best_rotation(s: &M3) -> M3 {
    let [[sxx, sxy, sxz], [syx, syy, syz], [szx, szy, szz]] = *s;
    let mut n = [
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, syy - sxx - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, szz - sxx - syy],
    ];
    // One test for every entry: the squares' sum is finite only if each entry of `s` is
    // (and small enough that `n`'s sums of them are too).
    let frobenius2: f64 = s.iter().flatten().map(|x| x * x).sum();
    if !frobenius2.is_finite() {
        return IDENTITY;
    }
    let q = top_eigenvector_qcp(&n, frobenius2, det(s)).unwrap_or_else(|| top_eigenvector(&mut n));
    let [w, x, y, z] = q;
    [
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
    ]
}

/// The top eigenvector of Horn's `n` by Theobald's (2005) quaternion characteristic
/// polynomial: `n` is traceless with `P(λ) = λ⁴ − 2|s|²λ² − 8 det(s) λ + det(n)`, whose
/// largest root Newton's method reaches from above (from `√3 |s|`, at or above the sum of
/// `s`'s singular values); the eigenvector is the longest column of `adj(n − λI)`. `None`
/// when that column is too short to trust (a repeated top eigenvalue: `s` of rank 1 or
/// less), for the Jacobi sweeps to decide.
/// How long the longest adjugate column must be, relative to `|s|⁶`, to be trusted: below
/// it (a top eigenvalue nearly repeated) the Jacobi sweeps decide. Set by the test below:
/// at 1e-16 a random near-degenerate case came out 1.5e-8 from the SVD's rotation.
const GAP_TRUSTED: f64 = 1e-8;

fn top_eigenvector_qcp(n: &[[f64; 4]; 4], frobenius2: f64, det_s: f64) -> Option<[f64; 4]> {
    if frobenius2 <= 0.0 {
        return None;
    }
    let (c2, c1, c0) = (-2.0 * frobenius2, -8.0 * det_s, det4(n));
    let mut lambda = (3.0 * frobenius2).sqrt();
    for _ in 0..50 {
        let l2 = lambda * lambda;
        let p = (l2 + c2) * l2 + c1 * lambda + c0;
        let dp = (4.0 * l2 + 2.0 * c2) * lambda + c1;
        if dp == 0.0 {
            break;
        }
        let step = p / dp;
        lambda -= step;
        if step.abs() <= 1e-15 * lambda.abs() {
            break;
        }
    }
    let mut a = *n;
    for (i, row) in a.iter_mut().enumerate() {
        row[i] -= lambda;
    }
    let mut best = [0.0; 4];
    let mut best_norm = 0.0;
    for col in Cofactors::new(&a).columns() {
        let norm: f64 = col.iter().map(|x| x * x).sum();
        if norm > best_norm {
            (best, best_norm) = (col, norm);
        }
    }
    // adj(a) of a rank-3 a is (gap terms)³ in size; next to |s|⁶ too small means a nearly
    // repeated eigenvalue, where these digits are noise.
    let scale = frobenius2 * frobenius2 * frobenius2;
    if best_norm.is_nan() || best_norm <= GAP_TRUSTED * scale || !best_norm.is_finite() {
        return None;
    }
    let norm = best_norm.sqrt();
    Some(best.map(|x| x / norm))
}

/// Every cofactor of a 4 × 4 matrix from its twelve 2 × 2 minors: those of rows 0–1 and of
/// rows 2–3 for each pair of columns, which every 3 × 3 minor shares (expanded along the row
/// left over). Sharing them takes a third of the multiplications of sixteen separate 3 × 3
/// determinants, on the live path's hottest small function.
struct Cofactors {
    a: [[f64; 4]; 4],
    upper: [f64; 6],
    lower: [f64; 6],
}

/// The index of the column pair `i < j` among `(0,1), (0,2), (0,3), (1,2), (1,3), (2,3)`.
#[inline(always)]
const fn pair(i: usize, j: usize) -> usize {
    match (i, j) {
        (0, 1) => 0,
        (0, 2) => 1,
        (0, 3) => 2,
        (1, 2) => 3,
        (1, 3) => 4,
        _ => 5,
    }
}

/// The three columns other than `c`, in order.
const OTHERS: [[usize; 3]; 4] = [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]];

impl Cofactors {
    #[inline(always)]
    fn new(a: &[[f64; 4]; 4]) -> Cofactors {
        const PAIRS: [(usize, usize); 6] = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];
        let minor = |r: usize, (i, j): (usize, usize)| a[r][i] * a[r + 1][j] - a[r][j] * a[r + 1][i];
        Cofactors { a: *a, upper: PAIRS.map(|p| minor(0, p)), lower: PAIRS.map(|p| minor(2, p)) }
    }

    /// `(-1)^(R+C) · M_RC`; `R` and `C` are constants so that the row and column lists fold
    /// away (through a closure over run-time indices they took 7 % of the live mesh step).
    #[inline(always)]
    fn get<const R: usize, const C: usize>(&self) -> f64 {
        let [k0, k1, k2] = OTHERS[C];
        // Rows 0 and 1 leave rows 2–3 whole (expand along the other of 0, 1); rows 2 and 3
        // leave rows 0–1 whole (expand along the other of 2, 3).
        let (row, minors) = match R {
            0 => (1, &self.lower),
            1 => (0, &self.lower),
            2 => (3, &self.upper),
            _ => (2, &self.upper),
        };
        let x = &self.a[row];
        let m = x[k0] * minors[pair(k1, k2)] - x[k1] * minors[pair(k0, k2)] + x[k2] * minors[pair(k0, k1)];
        // Rows 0 and 1 expand along the top row of the 3 × 3 minor (+), rows 2 and 3 along
        // its bottom row (also + for a 3 × 3); the checkerboard sign comes last.
        if (R + C).is_multiple_of(2) { m } else { -m }
    }

    /// Column `J` of the adjugate: row `J`'s cofactors (the matrix is symmetric).
    #[inline(always)]
    fn column<const J: usize>(&self) -> [f64; 4] {
        [self.get::<J, 0>(), self.get::<J, 1>(), self.get::<J, 2>(), self.get::<J, 3>()]
    }

    /// The adjugate's four columns.
    #[inline(always)]
    fn columns(&self) -> [[f64; 4]; 4] {
        [self.column::<0>(), self.column::<1>(), self.column::<2>(), self.column::<3>()]
    }
}

/// The determinant of the 4 × 4 `a`, by its first row's cofactors.
fn det4(a: &[[f64; 4]; 4]) -> f64 {
    let c = Cofactors::new(a).column::<0>();
    a[0][0] * c[0] + a[0][1] * c[1] + a[0][2] * c[2] + a[0][3] * c[3]
}

/// The unit eigenvector of the largest eigenvalue of the symmetric `a` (destroyed): cyclic
/// Jacobi rotations until the off-diagonal is negligible (quadratic convergence; a handful
/// of sweeps).
fn top_eigenvector(a: &mut [[f64; 4]; 4]) -> [f64; 4] {
    let mut v = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
    let scale: f64 = a.iter().flatten().map(|x| x * x).sum::<f64>();
    for _sweep in 0..30 {
        let off: f64 = (0..4).flat_map(|p| (p + 1..4).map(move |q| (p, q))).map(|(p, q)| a[p][q] * a[p][q]).sum();
        if off <= 1e-26 * scale {
            break;
        }
        for p in 0..3 {
            for q in p + 1..4 {
                if a[p][q] == 0.0 {
                    continue;
                }
                // The rotation zeroing a[p][q] (Golub & Van Loan, Alg. 8.5.1).
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in a.iter_mut() {
                    let (akp, akq) = (row[p], row[q]);
                    row[p] = c * akp - s * akq;
                    row[q] = s * akp + c * akq;
                }
                let (low, high) = a.split_at_mut(q);
                for (apk, aqk) in low[p].iter_mut().zip(high[0].iter_mut()) {
                    (*apk, *aqk) = (c * *apk - s * *aqk, s * *apk + c * *aqk);
                }
                for row in &mut v {
                    let (vp, vq) = (row[p], row[q]);
                    row[p] = c * vp - s * vq;
                    row[q] = s * vp + c * vq;
                }
            }
        }
    }
    let best = (0..4).max_by(|&i, &j| a[i][i].total_cmp(&a[j][j])).unwrap_or(0);
    let q = [v[0][best], v[1][best], v[2][best], v[3][best]];
    let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    if norm > 0.0 { q.map(|x| x / norm) } else { [1.0, 0.0, 0.0, 0.0] }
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
    use faer::Mat;

    /// The same rotation by the SVD, as it was computed before: `R = V Uᵀ` from
    /// `s = U Σ Vᵀ`, with the sign of `U`'s column of the smallest singular value flipped if
    /// that would be a reflection (Sorkine & Alexa 2007).
    fn svd_rotation(s: &M3) -> M3 {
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

    /// Against the SVD's answer on random matrices, near-reflections and rank-2 (flat) ones.
    #[test]
    fn the_quaternion_rotation_is_the_svds() {
        let mut seed = 7u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for case in 0..3000 {
            let mut s = [[0.0; 3]; 3];
            for row in &mut s {
                for x in row.iter_mut() {
                    *x = next();
                }
            }
            if case % 3 == 1 {
                // Flat: every edge in one plane.
                for row in &mut s {
                    row[2] = 0.0;
                }
            }
            if case % 3 == 2 {
                // A reflection of a rotation plus a little noise.
                let r = rot_z(next() * 3.0);
                s = [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[i][j] * if j == 0 { -1.0 } else { 1.0 } + 0.01 * next()));
            }
            let (ours, svd) = (best_rotation(&s), svd_rotation(&s));
            // The Jacobi sweeps alone (the fallback) give it too.
            let jacobi = {
                let [[sxx, sxy, sxz], [syx, syy, syz], [szx, szy, szz]] = s;
                let mut n = [
                    [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
                    [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
                    [szx - sxz, sxy + syx, syy - sxx - szz, syz + szy],
                    [sxy - syx, szx + sxz, syz + szy, szz - sxx - syy],
                ];
                let n0 = n;
                let q = top_eigenvector(&mut n);
                let qcp = top_eigenvector_qcp(&n0, s.iter().flatten().map(|x| x * x).sum(), det(&s));
                if let Some(p) = qcp {
                    let dot: f64 = p.iter().zip(&q).map(|(a, b)| a * b).sum();
                    assert!(dot.abs() > 1.0 - 1e-10, "case {case}: qcp {p:?} against jacobi {q:?}");
                }
                q
            };
            assert!(jacobi.iter().all(|x| x.is_finite()));
            let trace = |r: &M3| (0..3).map(|i| (0..3).map(|j| r[i][j] * s[j][i]).sum::<f64>()).sum::<f64>();
            assert!((det(&ours) - 1.0).abs() < 1e-12, "case {case}: det {}", det(&ours));
            assert!(trace(&ours) >= trace(&svd) - 1e-12, "case {case}: {} < {}", trace(&ours), trace(&svd));
            let diff = (0..3).flat_map(|i| (0..3).map(move |j| (i, j))).map(|(i, j)| (ours[i][j] - svd[i][j]).abs());
            assert!(diff.fold(0.0, f64::max) < 1e-8, "case {case}: {ours:?} against {svd:?}");
        }
    }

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
