//! As-rigid-as-possible deformation (Sorkine & Alexa 2007) over every vertex, with
//! positional constraints.
//!
//! Local step: per vertex the rotation that best maps its rest one-ring edges onto the
//! deformed ones. Global step: the positions solving `L_ff x_f = b_f − L_fc x_c` for the
//! free vertices, with the cotangent Laplacian's free block factored by sparse Cholesky
//! once per constraint set. Factorizations are cached by constraint set, so a sequence of
//! frames that constrain the same vertices (or come back to a set seen before) factors
//! nothing. Cotangent weights are clamped at zero so that every step lowers the energy.

use std::collections::{HashMap, VecDeque};
use std::sync::Arc;

use faer::Mat;
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::Llt;
use faer::sparse::{SparseColMat, Triplet};

use crate::laplacian::cotangent_weights;
use crate::rotation::{M3, apply, best_rotation};
use crate::trimesh::sub;
use crate::{DeformError, Rigid, TriMesh, procrustes};

/// Factorizations kept per solver (the least recently made are dropped first).
const CACHE_CAPACITY: usize = 256;

/// A constrained vertex and where it must go.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Handle {
    /// The vertex.
    pub vertex: u32,
    /// Its target position.
    pub position: [f64; 3],
}

/// A solved deformation.
#[derive(Clone, Debug)]
pub struct ArapSolution {
    /// Every vertex's position.
    pub positions: Vec<[f64; 3]>,
    /// The ARAP energy before the first iteration and after each one.
    pub energies: Vec<f64>,
    /// Whether this solve factored a new constraint set (false: taken from the cache).
    pub factored: bool,
}

struct Factor {
    /// For each vertex, its index among the free vertices.
    free_index: Vec<Option<usize>>,
    free: Vec<u32>,
    llt: Llt<usize, f64>,
}

/// An ARAP solver for one rest mesh.
pub struct Arap {
    rest: Vec<[f64; 3]>,
    /// Per vertex: (neighbour, weight ≥ 0).
    ring: Vec<Vec<(u32, f64)>>,
    cache: HashMap<Vec<u32>, Arc<Factor>>,
    order: VecDeque<Vec<u32>>,
}

impl Arap {
    /// A solver for `mesh` at rest.
    pub fn new(mesh: &TriMesh) -> Arap {
        let mut ring = vec![Vec::new(); mesh.len()];
        for ((i, j), w) in cotangent_weights(mesh) {
            let w = w.max(0.0);
            ring[i as usize].push((j, w));
            ring[j as usize].push((i, w));
        }
        Arap { rest: mesh.vertices.clone(), ring, cache: HashMap::new(), order: VecDeque::new() }
    }

    /// Constraint sets factored and kept.
    pub fn cached_factorizations(&self) -> usize {
        self.cache.len()
    }

    /// The ARAP energy `Σ_i Σ_j w_ij |(x_i − x_j) − R_i (p_i − p_j)|²` of `x` with rotations
    /// `rotations`.
    fn energy_with(&self, x: &[[f64; 3]], rotations: &[M3]) -> f64 {
        let mut e = 0.0;
        for (i, ring) in self.ring.iter().enumerate() {
            for &(j, w) in ring {
                let d = sub(x[i], x[j as usize]);
                let r = apply(&rotations[i], sub(self.rest[i], self.rest[j as usize]));
                e += w * ((d[0] - r[0]).powi(2) + (d[1] - r[1]).powi(2) + (d[2] - r[2]).powi(2));
            }
        }
        e
    }

    fn rotations(&self, x: &[[f64; 3]]) -> Vec<M3> {
        self.ring
            .iter()
            .enumerate()
            .map(|(i, ring)| {
                let mut s = [[0.0; 3]; 3];
                for &(j, w) in ring {
                    let (e, d) = (sub(self.rest[i], self.rest[j as usize]), sub(x[i], x[j as usize]));
                    for a in 0..3 {
                        for b in 0..3 {
                            s[a][b] += w * e[a] * d[b];
                        }
                    }
                }
                best_rotation(&s)
            })
            .collect()
    }

    fn factor(&mut self, constrained: &[u32]) -> Result<(Arc<Factor>, bool), DeformError> {
        if let Some(f) = self.cache.get(constrained) {
            return Ok((f.clone(), false));
        }
        let n = self.rest.len();
        let mut free_index = vec![None; n];
        let mut free = Vec::with_capacity(n);
        let mut is_constrained = vec![false; n];
        for &c in constrained {
            is_constrained[c as usize] = true;
        }
        for v in 0..n {
            if !is_constrained[v] {
                free_index[v] = Some(free.len());
                free.push(v as u32);
            }
        }
        let mut entries = Vec::new();
        for (fi, &v) in free.iter().enumerate() {
            let mut diag = 0.0;
            for &(j, w) in &self.ring[v as usize] {
                diag += w;
                if let Some(fj) = free_index[j as usize] {
                    entries.push(Triplet::new(fi, fj, -w));
                }
            }
            // A vertex with no weight at all (isolated) is pinned where it starts.
            entries.push(Triplet::new(fi, fi, if diag > 0.0 { diag } else { 1.0 }));
        }
        let m = SparseColMat::try_new_from_triplets(free.len(), free.len(), &entries)
            .map_err(|e| DeformError::Factor(format!("{e:?}")))?;
        let llt = m
            .sp_cholesky(faer::Side::Lower)
            .map_err(|e| DeformError::Factor(format!("{e:?}: every connected part of the mesh needs a constraint")))?;
        let f = Arc::new(Factor { free_index, free, llt });
        if self.cache.len() >= CACHE_CAPACITY
            && let Some(old) = self.order.pop_front()
        {
            self.cache.remove(&old);
        }
        self.cache.insert(constrained.to_vec(), f.clone());
        self.order.push_back(constrained.to_vec());
        Ok((f, true))
    }

    /// Deforms the rest mesh so that every handle sits at its position, running `iterations`
    /// local–global steps from `start` (e.g. the previous frame's solution), or, without it,
    /// from the rest mesh moved rigidly onto the handles.
    pub fn solve(
        &mut self,
        handles: &[Handle],
        start: Option<&[[f64; 3]]>,
        iterations: usize,
    ) -> Result<ArapSolution, DeformError> {
        let n = self.rest.len();
        let mut constrained: Vec<u32> = handles.iter().map(|h| h.vertex).collect();
        constrained.sort_unstable();
        if let Some(w) = constrained.windows(2).find(|w| w[0] == w[1]) {
            return Err(DeformError::Constraint(format!("vertex {} is constrained twice", w[0])));
        }
        if let Some(&v) = constrained.iter().find(|&&v| v as usize >= n) {
            return Err(DeformError::Constraint(format!("vertex {v} does not exist; the mesh has {n}")));
        }
        if constrained.is_empty() {
            return Err(DeformError::Constraint("at least one handle is needed".into()));
        }
        let (factor, factored) = self.factor(&constrained)?;
        let mut x: Vec<[f64; 3]> = match start {
            Some(s) if s.len() == n => s.to_vec(),
            Some(s) => {
                return Err(DeformError::Constraint(format!("the start has {} positions; the mesh has {n}", s.len())));
            }
            None => {
                let src: Vec<[f64; 3]> = handles.iter().map(|h| self.rest[h.vertex as usize]).collect();
                let dst: Vec<[f64; 3]> = handles.iter().map(|h| h.position).collect();
                let rigid: Rigid = procrustes(&src, &dst);
                self.rest.iter().map(|&p| rigid.apply(p)).collect()
            }
        };
        for h in handles {
            x[h.vertex as usize] = h.position;
        }
        let mut rotations = self.rotations(&x);
        let mut energies = vec![self.energy_with(&x, &rotations)];
        let nf = factor.free.len();
        for _ in 0..iterations {
            let mut b = Mat::<f64>::zeros(nf, 3);
            for (fi, &v) in factor.free.iter().enumerate() {
                let i = v as usize;
                let mut acc = [0.0; 3];
                for &(j, w) in &self.ring[i] {
                    let e = sub(self.rest[i], self.rest[j as usize]);
                    let (ri, rj) = (apply(&rotations[i], e), apply(&rotations[j as usize], e));
                    for k in 0..3 {
                        acc[k] += 0.5 * w * (ri[k] + rj[k]);
                    }
                    if factor.free_index[j as usize].is_none() {
                        let xj = x[j as usize];
                        for k in 0..3 {
                            acc[k] += w * xj[k];
                        }
                    }
                }
                for k in 0..3 {
                    b[(fi, k)] = acc[k];
                }
            }
            factor.llt.solve_in_place(b.as_mut());
            for (fi, &v) in factor.free.iter().enumerate() {
                x[v as usize] = [b[(fi, 0)], b[(fi, 1)], b[(fi, 2)]];
            }
            rotations = self.rotations(&x);
            energies.push(self.energy_with(&x, &rotations));
        }
        Ok(ArapSolution { positions: x, energies, factored })
    }
}
