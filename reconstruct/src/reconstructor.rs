//! [`Reconstructor`]: regressor + subspace ARAP, warm-started from frame to frame.

use std::sync::Arc;

use faer::Mat;
use stretchcap_deform::TriMesh;
use stretchcap_deform::subspace::{HandleTarget, SubspaceArap, SubspaceParams};
use stretchcap_learn::Regressor;

use crate::ReconstructError;
use crate::baseline::{BaselineChange, BaselineParams, BaselineTracker, RezeroError};

/// How the dense mesh is made from the markers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReconstructParams {
    /// Local–global steps per frame (warm-started from the previous frame).
    pub iterations: usize,
    /// Rotation clusters of the subspace ARAP energy.
    pub clusters: usize,
    /// Allow each cluster a uniform scale in this range (as-similar-as-possible); `None`:
    /// rotations only.
    pub scale: Option<[f64; 2]>,
}

impl Default for ReconstructParams {
    /// Four steps per frame with the labeler's 96 clusters, rotations only.
    fn default() -> Self {
        ReconstructParams { iterations: 4, clusters: 96, scale: None }
    }
}

/// Turns rounds of cell capacitances into dense meshes for one sensor and one model.
pub struct Reconstructor {
    regressor: Arc<Regressor>,
    model: SubspaceArap,
    params: ReconstructParams,
    vertices: usize,
    previous: Option<Mat<f64>>,
    baseline: BaselineTracker,
    /// The last round's corrected cells, for [`Reconstructor::warm`].
    last_cells: Option<Vec<f64>>,
    /// The last mesh step's handle targets, for [`Reconstructor::warm`].
    last_targets: Option<Vec<HandleTarget>>,
}

impl Reconstructor {
    /// Sets up the reconstruction of `mesh` (the sensor's rest mesh in its local frame),
    /// whose marker vertices are `marker_vertices` in the model's output order. The model
    /// must have one output triple per marker.
    pub fn new(
        regressor: Arc<Regressor>,
        mesh: &TriMesh,
        marker_vertices: &[u32],
        params: ReconstructParams,
    ) -> Result<Reconstructor, ReconstructError> {
        if regressor.n_outputs() != 3 * marker_vertices.len() {
            return Err(ReconstructError::Shape(format!(
                "the model predicts {} coordinates; the sensor has {} markers ({} coordinates)",
                regressor.n_outputs(),
                marker_vertices.len(),
                3 * marker_vertices.len()
            )));
        }
        let model = SubspaceArap::new(
            mesh,
            marker_vertices,
            SubspaceParams {
                clusters: params.clusters,
                scale: params.scale,
                energies: false,
                ..SubspaceParams::default()
            },
        )?;
        let baseline = BaselineTracker::new(regressor.n_inputs(), BaselineParams::default(), None, None);
        Ok(Reconstructor {
            regressor,
            model,
            params,
            vertices: mesh.len(),
            previous: None,
            baseline,
            last_cells: None,
            last_targets: None,
        })
    }

    /// Keeps the cells' baselines with `params`: `expected_rest_pf` is the rest reading the
    /// model expects (its card's), from which it also learns the rest prediction that drift
    /// tracking compares rounds with.
    pub fn keep_baseline(
        &mut self,
        params: BaselineParams,
        expected_rest_pf: Option<Vec<f64>>,
    ) -> Result<(), ReconstructError> {
        let rest_markers = match &expected_rest_pf {
            Some(r) => Some(self.predict(r)?),
            None => None,
        };
        self.baseline = BaselineTracker::new(self.cells(), params, expected_rest_pf, rest_markers);
        Ok(())
    }

    /// The baseline correction in force.
    pub fn baseline(&self) -> &BaselineTracker {
        &self.baseline
    }

    /// Asks for a re-zero over the next rounds (see [`BaselineTracker::request_rezero`]).
    pub fn request_rezero(&mut self) -> Result<(), RezeroError> {
        self.baseline.request_rezero()
    }

    /// One round's markers (as [`Reconstructor::predict`]) from its readings corrected by
    /// the baseline in force; the round then goes to the baseline's tracking, whose change
    /// (if any) comes back beside the markers.
    pub fn predict_round(
        &mut self,
        host_time_ns: u64,
        cells_pf: &[f64],
    ) -> Result<(Vec<[f64; 3]>, Option<BaselineChange>), ReconstructError> {
        let mut corrected = cells_pf.to_vec();
        self.baseline.correct(&mut corrected);
        let markers = self.predict(&corrected)?;
        self.last_cells = Some(corrected);
        let change = self.baseline.observe(host_time_ns, cells_pf, &markers);
        Ok((markers, change))
    }

    /// Cells the model reads per round.
    pub fn cells(&self) -> usize {
        self.regressor.n_inputs()
    }

    /// Markers it predicts.
    pub fn markers(&self) -> usize {
        self.model.handles().len()
    }

    /// Vertices of the dense mesh.
    pub fn vertices(&self) -> usize {
        self.vertices
    }

    /// The markers' local positions (mm) predicted from one round's cells (pF).
    pub fn predict(&self, cells_pf: &[f64]) -> Result<Vec<[f64; 3]>, ReconstructError> {
        if cells_pf.len() != self.cells() {
            return Err(ReconstructError::Shape(format!(
                "the round has {} cells; the model reads {}",
                cells_pf.len(),
                self.cells()
            )));
        }
        if let Some(i) = cells_pf.iter().position(|c| !c.is_finite()) {
            return Err(ReconstructError::Shape(format!("cell {i} is not finite ({})", cells_pf[i])));
        }
        let inputs: Vec<f32> = cells_pf.iter().map(|&c| c as f32).collect();
        let out = self.regressor.predict(&inputs)?;
        if let Some(i) = out.iter().position(|v| !v.is_finite()) {
            return Err(ReconstructError::Shape(format!("the model predicted a non-finite coordinate {i}")));
        }
        Ok(out.chunks_exact(3).map(|c| [f64::from(c[0]), f64::from(c[1]), f64::from(c[2])]).collect())
    }

    /// The dense mesh (every vertex, mm, local frame) through the markers at `markers`,
    /// started from the previous frame's deformation (or, after [`Reconstructor::reset`],
    /// from the rest mesh moved rigidly onto the markers).
    pub fn deform(&mut self, markers: &[[f64; 3]]) -> Result<Vec<[f64; 3]>, ReconstructError> {
        if markers.len() != self.markers() {
            return Err(ReconstructError::Shape(format!(
                "{} marker positions for {} markers",
                markers.len(),
                self.markers()
            )));
        }
        let targets: Vec<HandleTarget> =
            markers.iter().enumerate().map(|(handle, &position)| HandleTarget { handle, position }).collect();
        let solution = self.model.solve(&targets, self.previous.as_ref(), self.params.iterations)?;
        let vertices = self.model.positions(&solution.transforms);
        self.previous = Some(solution.transforms);
        self.last_targets = Some(targets);
        Ok(vertices)
    }

    /// Runs the last round's prediction and mesh step again and throws the results away, so
    /// that the next round finds the weights, the factorization and the blend's coordinates
    /// in cache (and the pool's threads awake). It changes nothing a round computes: the
    /// warm start, the baseline and the markers stay as the last round left them. Before a
    /// first round it does nothing. Returns whether it ran.
    pub fn warm(&mut self) -> Result<bool, ReconstructError> {
        let (Some(cells), Some(targets)) = (&self.last_cells, &self.last_targets) else {
            return Ok(false);
        };
        std::hint::black_box(self.predict(cells)?);
        let solution = self.model.solve(targets, self.previous.as_ref(), self.params.iterations)?;
        std::hint::black_box(self.model.positions(&solution.transforms));
        Ok(true)
    }

    /// The last frame's mesh with every vertex blended in f64
    /// ([`SubspaceArap::vertex_positions`]), against which `bench live` measures what the
    /// f32 blend of [`Reconstructor::deform`] costs; `None` before the first frame.
    pub fn exact_mesh(&self) -> Option<Vec<[f64; 3]>> {
        let all: Vec<u32> = (0..self.vertices as u32).collect();
        self.previous.as_ref().map(|t| self.model.vertex_positions(t, &all))
    }

    /// Forgets the warm start (after a board reset or a long gap), so the next frame
    /// starts from the rest mesh.
    pub fn reset(&mut self) {
        self.previous = None;
        self.last_targets = None;
    }
}
