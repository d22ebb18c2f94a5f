//! The elastic proxy: the rest mesh deformed onto the markers labeled in a frame, cached
//! per frame until that frame gains a label.

use std::collections::HashMap;

use stretchcap_deform::DeformError;
use stretchcap_deform::subspace::{HandleTarget, SubspaceArap};

/// Predicts every marker vertex's position in a frame from the labeled ones.
pub(crate) struct Proxy {
    model: SubspaceArap,
    iterations: usize,
    cache: HashMap<usize, (u64, Vec<[f64; 3]>)>,
    /// Deformations solved.
    pub solves: usize,
}

impl Proxy {
    pub(crate) fn new(model: SubspaceArap, iterations: usize) -> Proxy {
        Proxy { model, iterations, cache: HashMap::new(), solves: 0 }
    }

    /// Every marker's position in frame `frame` whose labels are at `version`, given the
    /// labeled markers `(marker, position)`.
    pub(crate) fn predict(
        &mut self,
        frame: usize,
        version: u64,
        labeled: &[(usize, [f64; 3])],
    ) -> Result<&[[f64; 3]], DeformError> {
        let fresh = !matches!(self.cache.get(&frame), Some((v, _)) if *v == version);
        if fresh {
            let predicted = self.solve(labeled)?;
            self.cache.insert(frame, (version, predicted));
        }
        Ok(self.cache.get(&frame).map_or(&[][..], |(_, p)| p.as_slice()))
    }

    /// Every marker's position given the labeled ones, uncached.
    pub(crate) fn solve(&mut self, labeled: &[(usize, [f64; 3])]) -> Result<Vec<[f64; 3]>, DeformError> {
        let targets: Vec<HandleTarget> =
            labeled.iter().map(|&(m, p)| HandleTarget { handle: m, position: p }).collect();
        let sol = self.model.solve(&targets, None, self.iterations)?;
        self.solves += 1;
        let handles = self.model.handles().to_vec();
        Ok(self.model.vertex_positions(&sol.transforms, &handles))
    }

    /// Drops the cached proxies of frames before `frame`.
    pub(crate) fn forget_before(&mut self, frame: usize) {
        self.cache.retain(|&t, _| t >= frame);
    }

    /// Renumbers the cached frames: frame `t` becomes `t - shift`; earlier ones are dropped.
    pub(crate) fn renumber(&mut self, shift: usize) {
        self.cache = std::mem::take(&mut self.cache)
            .into_iter()
            .filter_map(|(t, v)| t.checked_sub(shift).map(|t| (t, v)))
            .collect();
    }

    /// Constraint sets factored so far.
    pub(crate) fn factorizations(&self) -> usize {
        self.model.cached_factorizations()
    }
}
