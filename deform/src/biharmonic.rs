//! Biharmonic coordinates of a set of point handles (Wang et al. 2015, "Linear Subspace
//! Design for Real-Time Shape Deformation").
//!
//! `W` (vertices × handles) minimizes `tr(Wᵀ A W)` with `A = L M⁻¹ L` (cotangent Laplacian
//! `L`, lumped mass `M`) subject to `W = I` on the handles: `A_ff W_f = −A_fh`. Because
//! `L·1 = 0`, every row sums to one (partition of unity), which is what the subspace ARAP
//! of [`crate::subspace`] needs to reproduce rigid and affine motions exactly.
//!
//! libigl's `biharmonic_coordinates` corrects the paper's boundary discretization so that
//! point handles alone have linear precision on a *planar* or volumetric domain. On a
//! surface in 3D (the sensor wrapped on a limb) no Laplacian has that, and the subspace
//! here carries an affine transform per handle, which reproduces any affine map through
//! the partition of unity instead; so the plain `L M⁻¹ L` with natural boundary conditions
//! is used.

use faer::Mat;
use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};

use crate::laplacian::{cotangent_laplacian, lumped_mass};
use crate::{DeformError, TriMesh};

/// Biharmonic coordinates of a handle set.
#[derive(Clone, Debug)]
pub struct BiharmonicCoordinates {
    /// The handle vertices, in column order.
    pub handles: Vec<u32>,
    /// `vertices × handles`.
    pub weights: Mat<f64>,
}

/// Computes the biharmonic coordinates of `handles` on `mesh`.
pub fn biharmonic_coordinates(mesh: &TriMesh, handles: &[u32]) -> Result<BiharmonicCoordinates, DeformError> {
    let n = mesh.len();
    let m = handles.len();
    let mut column = vec![None; n];
    for (k, &h) in handles.iter().enumerate() {
        let slot = column
            .get_mut(h as usize)
            .ok_or_else(|| DeformError::Constraint(format!("handle vertex {h} does not exist; the mesh has {n}")))?;
        if slot.is_some() {
            return Err(DeformError::Constraint(format!("vertex {h} is a handle twice")));
        }
        *slot = Some(k);
    }
    if m == 0 {
        return Err(DeformError::Constraint("at least one handle is needed".into()));
    }
    // Rows of L (its columns: L is symmetric), and the mass normalized to at most one.
    let l = cotangent_laplacian(mesh)?;
    let lr = l.as_ref();
    let rows: Vec<Vec<(usize, f64)>> =
        (0..n).map(|k| lr.row_idx_of_col(k).zip(lr.val_of_col(k).iter().copied()).collect()).collect();
    let mass = lumped_mass(mesh);
    let max_mass = mass.iter().copied().fold(0.0, f64::max);
    if max_mass <= 0.0 {
        return Err(DeformError::Mesh("the mesh has no area".into()));
    }
    let mut free_index = vec![None; n];
    let mut free = Vec::new();
    for v in 0..n {
        if column[v].is_none() {
            free_index[v] = Some(free.len());
            free.push(v);
        }
    }
    // A = L M⁻¹ L, split into its free block and its free × handle block.
    let mut aff = Vec::new();
    let mut afh = Mat::<f64>::zeros(free.len(), m);
    for (k, row) in rows.iter().enumerate() {
        let mk = (mass[k] / max_mass).max(1e-12);
        for &(i, lik) in row {
            let Some(fi) = free_index[i] else { continue };
            for &(j, lkj) in row {
                let a = lik * lkj / mk;
                match (free_index[j], column[j]) {
                    (Some(fj), _) => aff.push(Triplet::new(fi, fj, a)),
                    (None, Some(h)) => afh[(fi, h)] += a,
                    (None, None) => {}
                }
            }
        }
    }
    let mut weights = Mat::<f64>::zeros(n, m);
    for (k, &h) in handles.iter().enumerate() {
        weights[(h as usize, k)] = 1.0;
    }
    if !free.is_empty() {
        let a = SparseColMat::try_new_from_triplets(free.len(), free.len(), &aff)
            .map_err(|e| DeformError::Factor(format!("{e:?}")))?;
        let llt = a
            .sp_cholesky(faer::Side::Lower)
            .map_err(|e| DeformError::Factor(format!("{e:?}: every connected part of the mesh needs a handle")))?;
        let mut rhs = Mat::from_fn(free.len(), m, |i, j| -afh[(i, j)]);
        llt.solve_in_place(rhs.as_mut());
        for (fi, &v) in free.iter().enumerate() {
            for k in 0..m {
                weights[(v, k)] = rhs[(fi, k)];
            }
        }
    }
    Ok(BiharmonicCoordinates { handles: handles.to_vec(), weights })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coordinates_interpolate_the_handles_and_sum_to_one() {
        // A 6 × 6 grid of unit squares.
        let k = 6usize;
        let v: Vec<[f64; 3]> = (0..=k).flat_map(|y| (0..=k).map(move |x| [x as f64, y as f64, 0.0])).collect();
        let id = |x: usize, y: usize| (y * (k + 1) + x) as u32;
        let t: Vec<[u32; 3]> = (0..k)
            .flat_map(|y| {
                (0..k).flat_map(move |x| {
                    [[id(x, y), id(x + 1, y), id(x + 1, y + 1)], [id(x, y), id(x + 1, y + 1), id(x, y + 1)]]
                })
            })
            .collect();
        let mesh = TriMesh::new(v, t).unwrap();
        let handles = [id(0, 0), id(6, 0), id(3, 6), id(3, 3)];
        let w = biharmonic_coordinates(&mesh, &handles).unwrap().weights;
        for (j, &h) in handles.iter().enumerate() {
            for c in 0..handles.len() {
                assert_eq!(w[(h as usize, c)], f64::from(u8::from(c == j)));
            }
        }
        for i in 0..mesh.len() {
            let s: f64 = (0..handles.len()).map(|c| w[(i, c)]).sum();
            assert!((s - 1.0).abs() < 1e-9, "row {i} sums to {s}");
        }
        // The centre handle dominates next to it.
        let near = id(3, 2) as usize;
        assert!(w[(near, 3)] > 0.5 && (0..3).all(|c| w[(near, c)] < w[(near, 3)]));
        assert!(biharmonic_coordinates(&mesh, &[1, 1]).is_err());
        assert!(biharmonic_coordinates(&mesh, &[999]).is_err());
    }
}
