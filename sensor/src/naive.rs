//! The naive mutual-capacitance scan of touch screens, computed from the capacitor network.
//!
//! One top and one bottom strip are driven; all other strips float. The strips are the nodes
//! of a network whose edges are the cells (capacitors). The capacitance between the two
//! driven nodes, with the floating nodes eliminated, is `1 / (e_t − e_b)ᵀ L⁺ (e_t − e_b)`,
//! where `L` is the network's Laplacian weighted by the cell capacitances. That is the
//! capacitor analogue of effective resistance, with admittance ∝ C. Paths through floating
//! strips add to every reading, which is the ghosting of the paper's Fig. 5.

use faer::Mat;

use crate::Layout;
use crate::solve::SolveError;

/// For every cell `(t, b)`, the capacitance the naive scan reads when driving strips `t`
/// and `b`, given the true cell capacitances `cells_pf`.
pub fn naive_scan(layout: &Layout, cells_pf: &[f64]) -> Result<Vec<f64>, SolveError> {
    let mut out = vec![0.0; layout.cells.len()];
    for group in layout.groups() {
        let tops: Vec<usize> = (0..layout.top.len()).filter(|&i| layout.top[i].group == group).collect();
        let bottoms: Vec<usize> = (0..layout.bottom.len()).filter(|&i| layout.bottom[i].group == group).collect();
        let node_top = |t: usize| tops.iter().position(|&x| x == t);
        let node_bottom = |b: usize| bottoms.iter().position(|&x| x == b).map(|i| i + tops.len());
        let n = tops.len() + bottoms.len();
        let mut lap = Mat::<f64>::zeros(n, n);
        let mut group_cells = Vec::new();
        for (ci, c) in layout.cells.iter().enumerate().filter(|(_, c)| c.group == group) {
            let (Some(i), Some(j)) = (node_top(c.top), node_bottom(c.bottom)) else { continue };
            let w = cells_pf[ci];
            lap[(i, i)] += w;
            lap[(j, j)] += w;
            lap[(i, j)] -= w;
            lap[(j, i)] -= w;
            group_cells.push((ci, i, j));
        }
        let pinv = lap.thin_svd().map_err(|_| SolveError::Svd)?.pseudoinverse();
        for (ci, i, j) in group_cells {
            let r = pinv[(i, i)] + pinv[(j, j)] - pinv[(i, j)] - pinv[(j, i)];
            out[ci] = if r > 0.0 { 1.0 / r } else { 0.0 };
        }
    }
    Ok(out)
}
