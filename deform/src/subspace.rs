//! ARAP in the linear subspace spanned by biharmonic coordinates (Wang et al. 2015): the
//! deformation the labeler's proxies and the live reconstructor use.
//!
//! Every handle `j` carries an affine transform `T_j` (4 × 3, `[Aᵀ; tᵀ]`), and a vertex goes
//! to `x_i = Σ_j W_ij T_jᵀ [p_i; 1]`, i.e. `X = B T` with `B` (vertices × 4·handles) fixed at
//! set-up. The ARAP energy is taken with one rotation per cluster of vertices (clusters by
//! farthest-point sampling), so both steps work on matrices a few handles wide:
//!
//! * local: per cluster `c`, `S_c = K_c T` (3 × 3) and its best rotation `R_c` (times the
//!   best uniform scale, if [`SubspaceParams::scale`] allows one: as-similar-as-possible);
//! * global: `min tr(Tᵀ Q T) − 2 Σ_c tr(R_c K_c T) + ε |T − T_prev|²` subject to the
//!   constrained handles' positions, a dense KKT system of size `4·handles + constrained`,
//!   LU-factored once per set of constrained handles and cached.
//!
//! `Q = Σ w_ij D_ijᵀ D_ij` and `K_c = Σ_{i ∈ c} w_ij e_ij D_ij` over directed edges, with
//! `D_ij = B_i − B_j` and `e_ij` the rest edge. The proximal term (ε relative to `Q`'s
//! scale) fixes directions that move no vertex (e.g. the out-of-plane column of a flat
//! sheet's transforms) and keeps every iteration from raising the energy. Handles that are
//! not constrained in a frame stay free: their transforms follow from the energy, so one
//! set-up serves every subset of visible markers.

use std::collections::{HashMap, VecDeque};
use std::sync::Arc;

use faer::Mat;
use faer::linalg::solvers::{PartialPivLu, Solve};

use crate::biharmonic::biharmonic_coordinates;
use crate::laplacian::cotangent_weights;
use crate::rotation::{M3, best_rotation};
use crate::trimesh::sub;
use crate::{DeformError, TriMesh, procrustes};

/// Vertices [`SubspaceArap::positions`] blends at a time: its `W T'` tile (24 KB of f32)
/// stays in the first-level cache between its product and its blend, where the whole
/// mesh's (340 KB for 7,071 vertices) would not. What this saved was within this VM's
/// noise; it costs nothing and keeps the scratch small.
const POSITIONS_TILE: usize = 512;

/// Most KKT factorizations kept per model.
const CACHE_CAPACITY: usize = 512;

/// Bytes of KKT factorizations kept per model: a larger subspace keeps fewer of them, so a
/// long labeling run meeting many constraint sets stays within this.
const CACHE_BYTES: usize = 32 << 20;

/// How the subspace is built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SubspaceParams {
    /// Rotation clusters (at most the vertex count).
    pub clusters: usize,
    /// The proximal weight, relative to the mean diagonal of `Q`.
    pub proximal: f64,
    /// Let each cluster also scale uniformly within `[low, high]` (as-similar-as-possible),
    /// so skin that bunches up or stretches evenly is not forced to keep its edge lengths;
    /// `None`: rotations only (ARAP).
    pub scale: Option<[f64; 2]>,
    /// Compute the energy after every iteration ([`SubspaceSolution::energies`]); the live
    /// path turns it off, which also spares the last iteration's local step.
    pub energies: bool,
}

impl Default for SubspaceParams {
    fn default() -> Self {
        SubspaceParams { clusters: 160, proximal: 1e-6, scale: None, energies: true }
    }
}

/// A handle's constrained position in one solve: `handle` indexes the model's handles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandleTarget {
    /// Index into [`SubspaceArap::handles`].
    pub handle: usize,
    /// Where it must go.
    pub position: [f64; 3],
}

/// One solve's result.
#[derive(Clone, Debug)]
pub struct SubspaceSolution {
    /// The handles' transforms, `4·handles × 3` (warm start for the next frame).
    pub transforms: Mat<f64>,
    /// The (cluster) ARAP energy after each iteration (at least one runs: the start need
    /// not meet the constraints, every iterate does); empty when
    /// [`SubspaceParams::energies`] is off.
    pub energies: Vec<f64>,
    /// Whether this solve factored a new constraint set.
    pub factored: bool,
}

/// `[pᵀ 1] M` for a vertex at rest position `p` and its blended transform `M` as a row
/// of 12 (`M[3k + c]` = row `k`, column `c`).
fn apply(p: [f64; 3], m: &[f64]) -> [f64; 3] {
    [0, 1, 2].map(|c| p[0] * m[c] + p[1] * m[3 + c] + p[2] * m[6 + c] + m[9 + c])
}

/// The subspace ARAP model of one rest mesh and handle set.
pub struct SubspaceArap {
    /// The handle vertices, in column order of the coordinates.
    handles: Vec<u32>,
    rest: Vec<[f64; 3]>,
    /// The rest positions by coordinate (`rest_by_axis[k][i]` = `rest[i][k]`) in f32, so
    /// the blend of [`SubspaceArap::positions`] runs down whole columns.
    rest_by_axis: [Vec<f32>; 3],
    /// The biharmonic coordinates `W` (vertices × handles) in f32, for
    /// [`SubspaceArap::positions`].
    weights: Mat<f32>,
    /// The biharmonic coordinates transposed, `Wᵀ` (handles × vertices): column `i` is
    /// vertex `i`'s weights, as [`SubspaceArap::vertex_positions`] reads them.
    weights_t: Mat<f64>,
    /// `W T'` and the three coordinate columns of the result for one tile of
    /// [`POSITIONS_TILE`] vertices, kept between frames.
    blended: std::cell::RefCell<(Mat<f32>, [Vec<f32>; 3])>,
    q: Mat<f64>,
    /// Every cluster's `K_c` stacked: rows `3c..3c + 3` are cluster `c`'s (3·clusters ×
    /// 4·handles), so each iteration's `S_c = K_c T` and `Σ K_cᵀ R_cᵀ` are one product each.
    k: Mat<f64>,
    /// `Kᵀ` stored as its own matrix: a product through the transposed view packed it again
    /// on every iteration.
    k_t: Mat<f64>,
    /// Per cluster, `Σ w_ij |e_ij|²` over its directed edges.
    cluster_rest: Vec<f64>,
    scale: Option<[f64; 2]>,
    energies: bool,
    epsilon: f64,
    cache: HashMap<Vec<usize>, Arc<PartialPivLu<f64>>>,
    order: VecDeque<Vec<usize>>,
}

/// Farthest-point samples of `points`, then every point's nearest sample.
fn clusters(points: &[[f64; 3]], k: usize) -> Vec<usize> {
    let n = points.len();
    let k = k.clamp(1, n.max(1));
    let d2 = |a: [f64; 3], b: [f64; 3]| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2);
    let mut nearest = vec![f64::INFINITY; n];
    let mut label = vec![0usize; n];
    let mut next = 0usize;
    for c in 0..k {
        let s = points[next];
        for i in 0..n {
            let d = d2(points[i], s);
            if d < nearest[i] {
                nearest[i] = d;
                label[i] = c;
            }
        }
        next = (0..n).max_by(|&a, &b| nearest[a].total_cmp(&nearest[b])).unwrap_or(0);
    }
    label
}

impl SubspaceArap {
    /// Builds the model of `mesh` with `handles` (vertex indices).
    pub fn new(mesh: &TriMesh, handles: &[u32], params: SubspaceParams) -> Result<SubspaceArap, DeformError> {
        let coordinates = biharmonic_coordinates(mesh, handles)?;
        let (n, m) = (mesh.len(), handles.len());
        let w = &coordinates.weights;
        let p = &mesh.vertices;
        let basis = Mat::from_fn(n, 4 * m, |i, c| {
            let (j, k) = (c / 4, c % 4);
            w[(i, j)] * if k == 3 { 1.0 } else { p[i][k] }
        });
        let label = clusters(p, params.clusters);
        let nc = label.iter().copied().max().map_or(0, |x| x + 1);
        let mut k = Mat::<f64>::zeros(3 * nc, 4 * m);
        let mut q = Mat::<f64>::zeros(4 * m, 4 * m);
        let mut cluster_rest = vec![0.0; nc];
        let mut d = vec![0.0; 4 * m];
        for ((a, b), wt) in cotangent_weights(mesh) {
            let wt = wt.max(0.0);
            if wt == 0.0 {
                continue;
            }
            for (i, j) in [(a as usize, b as usize), (b as usize, a as usize)] {
                let e = sub(p[i], p[j]);
                cluster_rest[label[i]] += wt * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
                for (c, dc) in d.iter_mut().enumerate() {
                    *dc = basis[(i, c)] - basis[(j, c)];
                }
                let base = 3 * label[i];
                for (c, &dc) in d.iter().enumerate() {
                    if dc == 0.0 {
                        continue;
                    }
                    for r in 0..3 {
                        k[(base + r, c)] += wt * e[r] * dc;
                    }
                    for (c2, &dc2) in d.iter().enumerate() {
                        q[(c, c2)] += wt * dc * dc2;
                    }
                }
            }
        }
        let mean_diag = (0..4 * m).map(|c| q[(c, c)]).sum::<f64>() / (4 * m) as f64;
        let weights_t = w.transpose().to_owned();
        let epsilon = params.proximal * mean_diag.max(1e-300);
        Ok(SubspaceArap {
            handles: coordinates.handles,
            rest: mesh.vertices.clone(),
            rest_by_axis: [0, 1, 2].map(|k| p.iter().map(|v| v[k] as f32).collect()),
            blended: std::cell::RefCell::new((
                Mat::zeros(POSITIONS_TILE, 12),
                [0, 1, 2].map(|_| vec![0.0; POSITIONS_TILE]),
            )),
            weights: Mat::from_fn(n, m, |i, j| w[(i, j)] as f32),
            weights_t,
            q,
            k_t: k.transpose().to_owned(),
            k,
            cluster_rest,
            scale: params.scale,
            energies: params.energies,
            epsilon,
            cache: HashMap::new(),
            order: VecDeque::new(),
        })
    }

    /// The handle vertices, in order.
    pub fn handles(&self) -> &[u32] {
        &self.handles
    }

    /// Constraint sets whose KKT system is factored and kept.
    pub fn cached_factorizations(&self) -> usize {
        self.cache.len()
    }

    /// Every vertex's position under `transforms`: `B T`, computed as `x_i = [p_iᵀ 1] M_i`
    /// with `M_i = Σ_j W_ij T'_j` (`W` the coordinates; `T'_j` handle `j`'s 4 × 3 transform
    /// as a row of 12): the same sums as `B T` in another order, reading `W` (a quarter of
    /// `B`'s bytes, so that it stays in cache beside a large model's weights). `M` is one
    /// product `W T'` (vertices × 12), and each coordinate of the result a pass down four of
    /// its columns, which the compiler vectorizes across vertices, a tile at a time. Both
    /// run in f32 (twice the lanes of f64, half the bytes): positions within a millionth of
    /// the coordinates' size of the f64 sums, at most 2.3e-4 mm on `bench live`'s frames.
    /// [`SubspaceArap::vertex_positions`] stays in f64.
    pub fn positions(&self, transforms: &Mat<f64>) -> Vec<[f64; 3]> {
        let t = Mat::from_fn(12, self.handles.len(), |c, j| transforms[(4 * j + c / 3, c % 3)] as f32);
        let mut scratch = self.blended.borrow_mut();
        let (blended, axes) = &mut *scratch;
        let n = self.rest.len();
        let mut out = Vec::with_capacity(n);
        for start in (0..n).step_by(POSITIONS_TILE) {
            let len = POSITIONS_TILE.min(n - start);
            faer::linalg::matmul::matmul(
                blended.as_mut().subrows_mut(0, len),
                faer::Accum::Replace,
                self.weights.as_ref().subrows(start, len),
                t.transpose(),
                1.0,
                faer::Par::Seq,
            );
            // Slices of one known length, so the loop below carries no bounds checks.
            let [p0, p1, p2] = [0, 1, 2].map(|k| &self.rest_by_axis[k][start..start + len]);
            for (c, axis) in axes.iter_mut().enumerate() {
                let [m0, m1, m2, m3] = [c, 3 + c, 6 + c, 9 + c].map(|k| &blended.col_as_slice(k)[..len]);
                for (i, x) in axis[..len].iter_mut().enumerate() {
                    *x = p0[i] * m0[i] + p1[i] * m1[i] + p2[i] * m2[i] + m3[i];
                }
            }
            let [x, y, z] = [0, 1, 2].map(|c| &axes[c][..len]);
            out.extend(x.iter().zip(y).zip(z).map(|((&x, &y), &z)| [f64::from(x), f64::from(y), f64::from(z)]));
        }
        out
    }

    /// The positions of some `vertices` only (e.g. the marker vertices), cheaper than all.
    pub fn vertex_positions(&self, transforms: &Mat<f64>, vertices: &[u32]) -> Vec<[f64; 3]> {
        let t = self.transform_matrix(transforms);
        vertices
            .iter()
            .map(|&v| {
                let w = self.weights_t.col_as_slice(v as usize);
                let m: [f64; 12] = std::array::from_fn(|c| w.iter().enumerate().map(|(j, wj)| wj * t[(c, j)]).sum());
                apply(self.rest[v as usize], &m)
            })
            .collect()
    }

    /// `T` (4·handles × 3) as `T'ᵀ` (12 × handles): column `j` is handle `j`'s 4 × 3
    /// transform row after row.
    fn transform_matrix(&self, transforms: &Mat<f64>) -> Mat<f64> {
        Mat::from_fn(12, self.handles.len(), |c, j| transforms[(4 * j + c / 3, c % 3)])
    }

    /// The local step from `s = K T` (3·clusters × 3): per cluster the best rotation, times
    /// the best uniform scale if scaling is allowed. Returns `(s·R, s)` per cluster.
    fn rotations(&self, s: &Mat<f64>) -> Vec<(M3, f64)> {
        self.cluster_rest
            .iter()
            .enumerate()
            .map(|(c, &rest)| {
                let sm = [0, 1, 2].map(|i| [0, 1, 2].map(|j| s[(3 * c + i, j)]));
                let r = best_rotation(&sm);
                let scale = match self.scale {
                    Some([lo, hi]) if rest > 0.0 => {
                        let trace: f64 = (0..3).map(|i| (0..3).map(|j| r[j][i] * sm[i][j]).sum::<f64>()).sum();
                        (trace / rest).clamp(lo, hi)
                    }
                    _ => 1.0,
                };
                (r.map(|row| row.map(|x| x * scale)), scale)
            })
            .collect()
    }

    /// The cluster ARAP energy of `t`, with `s = K t` and the rotations taken from it.
    fn energy(&self, t: &Mat<f64>, s: &Mat<f64>, rotations: &[(M3, f64)]) -> f64 {
        let qt = &self.q * t;
        let mut e: f64 = rotations.iter().zip(&self.cluster_rest).map(|((_, sc), rest)| sc * sc * rest).sum();
        for r in 0..t.nrows() {
            for c in 0..3 {
                e += t[(r, c)] * qt[(r, c)];
            }
        }
        for (c, (rot, _)) in rotations.iter().enumerate() {
            for i in 0..3 {
                for j in 0..3 {
                    e -= 2.0 * rot[j][i] * s[(3 * c + i, j)];
                }
            }
        }
        e
    }

    fn kkt(&mut self, constrained: &[usize]) -> (Arc<PartialPivLu<f64>>, bool) {
        if let Some(f) = self.cache.get(constrained) {
            return (f.clone(), false);
        }
        let m4 = self.q.nrows();
        let size = m4 + constrained.len();
        let mut a = Mat::<f64>::zeros(size, size);
        for r in 0..m4 {
            for c in 0..m4 {
                a[(r, c)] = self.q[(r, c)];
            }
            a[(r, r)] += self.epsilon;
        }
        for (row, &h) in constrained.iter().enumerate() {
            let p = self.rest[self.handles[h] as usize];
            for k in 0..4 {
                let v = if k == 3 { 1.0 } else { p[k] };
                a[(m4 + row, 4 * h + k)] = v;
                a[(4 * h + k, m4 + row)] = v;
            }
        }
        let lu = Arc::new(a.partial_piv_lu());
        // An LU factor is a dense size × size matrix of f64.
        let capacity = (CACHE_BYTES / (size * size * 8).max(1)).clamp(8, CACHE_CAPACITY);
        while self.cache.len() >= capacity
            && let Some(old) = self.order.pop_front()
        {
            self.cache.remove(&old);
        }
        self.cache.insert(constrained.to_vec(), lu.clone());
        self.order.push_back(constrained.to_vec());
        (lu, true)
    }

    /// Solves for the handles' transforms with `targets` constrained, running `iterations`
    /// local–global steps from `start` (the previous frame's transforms), or, without it,
    /// from the rest mesh moved rigidly onto the targets.
    pub fn solve(
        &mut self,
        targets: &[HandleTarget],
        start: Option<&Mat<f64>>,
        iterations: usize,
    ) -> Result<SubspaceSolution, DeformError> {
        let m = self.handles.len();
        let mut order: Vec<usize> = (0..targets.len()).collect();
        order.sort_by_key(|&i| targets[i].handle);
        let constrained: Vec<usize> = order.iter().map(|&i| targets[i].handle).collect();
        if let Some(w) = constrained.windows(2).find(|w| w[0] == w[1]) {
            return Err(DeformError::Constraint(format!("handle {} is constrained twice", w[0])));
        }
        if let Some(&h) = constrained.iter().find(|&&h| h >= m) {
            return Err(DeformError::Constraint(format!("handle {h} does not exist; there are {m}")));
        }
        if constrained.is_empty() {
            return Err(DeformError::Constraint("at least one handle must be constrained".into()));
        }
        let mut t = match start {
            Some(s) if s.nrows() == 4 * m && s.ncols() == 3 => s.to_owned(),
            Some(s) => {
                return Err(DeformError::Constraint(format!(
                    "the start is {} × {}; the model needs {} × 3",
                    s.nrows(),
                    s.ncols(),
                    4 * m
                )));
            }
            None => {
                let src: Vec<[f64; 3]> = targets.iter().map(|h| self.rest[self.handles[h.handle] as usize]).collect();
                let dst: Vec<[f64; 3]> = targets.iter().map(|h| h.position).collect();
                let rigid = procrustes(&src, &dst);
                Mat::from_fn(4 * m, 3, |r, c| if r % 4 == 3 { rigid.t[c] } else { rigid.r[c][r % 4] })
            }
        };
        let (lu, factored) = self.kkt(&constrained);
        let m4 = 4 * m;
        let mut s = &self.k * &t;
        let mut rotations = self.rotations(&s);
        let mut energies = Vec::with_capacity(iterations);
        let last = iterations.max(1) - 1;
        for iteration in 0..=last {
            // F = Σ_c K_cᵀ (s_c R_c)ᵀ + ε T_prev, one product over the stacked clusters.
            let stacked = Mat::from_fn(self.k.nrows(), 3, |row, col| rotations[row / 3].0[col][row % 3]);
            let f = &self.k_t * &stacked;
            let mut rhs = Mat::<f64>::zeros(m4 + constrained.len(), 3);
            for r in 0..m4 {
                for c in 0..3 {
                    rhs[(r, c)] = f[(r, c)] + self.epsilon * t[(r, c)];
                }
            }
            for (row, &i) in order.iter().enumerate() {
                for c in 0..3 {
                    rhs[(m4 + row, c)] = targets[i].position[c];
                }
            }
            lu.solve_in_place(rhs.as_mut());
            t = Mat::from_fn(m4, 3, |r, c| rhs[(r, c)]);
            if iteration < last || self.energies {
                s = &self.k * &t;
                rotations = self.rotations(&s);
            }
            if self.energies {
                energies.push(self.energy(&t, &s, &rotations));
            }
        }
        Ok(SubspaceSolution { transforms: t, energies, factored })
    }
}
