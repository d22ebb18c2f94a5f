//! `stretchcap bench label` and `stretchcap bench deform`: the labeler on a long simulated
//! take, and one deformation per method on the sensor mesh.

use std::time::Instant;

use serde::Serialize;
use stretchcap_deform::TriMesh;
use stretchcap_deform::arap::{Arap, Handle};
use stretchcap_deform::subspace::{HandleTarget, SubspaceArap, SubspaceParams};
use stretchcap_emulators::shipped::load_scenario;
use stretchcap_label::{Corrections, Frame, LabelParams, Labeler, MarkerModel};
use stretchcap_sim::{MocapEmulator, Scenario};

use crate::Table;

/// `bench label`'s figures.
#[derive(Debug, Clone, Serialize)]
pub struct LabelFigures {
    /// The scenario.
    pub scenario: String,
    /// Mocap frames labeled.
    pub frames: usize,
    /// Markers of the sensor.
    pub markers: usize,
    /// Distinct track ids in the take.
    pub track_ids: usize,
    /// Pieces the labeler cut the tracks into.
    pub pieces: usize,
    /// The labeler's set-up, s.
    pub setup_s: f64,
    /// Labeling the take, s.
    pub labeling_s: f64,
    /// Elastic proxies solved.
    pub proxies: usize,
    /// Matrix factorizations.
    pub factorizations: usize,
    /// Marker observations labeled as the truth has them, %.
    pub right_percent: f64,
    /// Marker observations labeled otherwise, %.
    pub wrong_percent: f64,
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Runs `bench label`; `verbose` lists every piece labeled differently from the truth.
pub fn label(
    name: &str,
    n_frames: usize,
    dropouts_per_min: f64,
    seed: u64,
    verbose: bool,
) -> stretchcap_workflows::Result<LabelFigures> {
    let l = load_scenario(name, None)?;
    let mut spec = l.spec.clone();
    spec.mocap.dropouts_per_min = dropouts_per_min;
    let seconds = n_frames as f64 / spec.mocap.rate_hz;
    let s = Scenario::new(spec, &l.layout, l.mesh.clone(), seed, seconds + 1.0)?;
    let mut mocap = MocapEmulator::new(&s.spec.mocap, &s.mesh, &s.marker_vertices, 0, seed);
    let (mut frames, mut truth) = (Vec::with_capacity(n_frames), Vec::with_capacity(n_frames));
    for _ in 0..n_frames {
        let t = mocap.next_exposure_ns() as f64 * 1e-9;
        let sample = mocap.step(&s.pose(t));
        frames.push(Frame { markers: sample.observed.iter().map(|o| (o.track_id, o.position_mm)).collect() });
        truth.push(sample.observed.iter().map(|o| o.marker).collect::<Vec<_>>());
    }
    let model = MarkerModel {
        mesh: TriMesh::new(s.mesh.rest.clone(), s.mesh.triangles.clone())?,
        marker_vertices: s.marker_vertices.clone(),
        frame_markers: s.frame_markers,
    };
    let t0 = Instant::now();
    let mut labeler = Labeler::new(model, LabelParams::default())?;
    let setup = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let labeling = labeler.label(&frames, &Corrections::default())?;
    let run = t1.elapsed().as_secs_f64();
    let tracks: std::collections::BTreeSet<i32> = frames.iter().flat_map(|f| f.markers.iter().map(|m| m.0)).collect();
    let (mut marker_obs, mut right, mut wrong) = (0usize, 0usize, 0usize);
    for (t, frame) in frames.iter().enumerate() {
        for (k, &(track, _)) in frame.markers.iter().enumerate() {
            let got = labeling.frame_labels[t]
                .iter()
                .find(|&&(p, _)| labeling.pieces[p].piece.source_track == track)
                .map(|&(_, m)| m);
            match (truth[t][k], got) {
                (Some(m), Some(g)) => {
                    marker_obs += 1;
                    if g == m { right += 1 } else { wrong += 1 }
                }
                (Some(_), None) => marker_obs += 1,
                (None, Some(_)) => wrong += 1,
                (None, None) => {}
            }
        }
    }
    if verbose {
        for (i, p) in labeling.pieces.iter().enumerate() {
            let (t0, _) = p.piece.observations[0];
            let k = frames[t0].markers.iter().position(|m| m.0 == p.piece.source_track).unwrap_or(0);
            let true_m = truth[t0][k];
            if p.marker.is_some() && p.marker != true_m || p.marker.is_none() && true_m.is_some() {
                tracing::info!(
                    "piece {i} track {} frames {}..{} ({} obs, cut {:?}): {:?} -> {:?} (true {:?}) at {:.1} mm over {}, constraints at start {}",
                    p.piece.source_track,
                    p.piece.first(),
                    p.piece.last(),
                    p.piece.observations.len(),
                    p.piece.cut,
                    p.verdict,
                    p.marker,
                    true_m,
                    p.mean_distance_mm,
                    p.frames_used,
                    labeling.frame_labels[t0].len()
                );
            }
        }
    }
    Ok(LabelFigures {
        scenario: name.to_string(),
        frames: n_frames,
        markers: s.marker_vertices.len(),
        track_ids: tracks.len(),
        pieces: labeling.pieces.len(),
        setup_s: setup,
        labeling_s: run,
        proxies: labeling.proxies,
        factorizations: labeling.factorizations,
        right_percent: 100.0 * right as f64 / marker_obs.max(1) as f64,
        wrong_percent: 100.0 * wrong as f64 / marker_obs.max(1) as f64,
    })
}

impl Table for LabelFigures {
    fn write_table(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        row!(
            out,
            "| scenario | frames | markers | track ids | pieces | set-up (s) | labeling (s) | proxies | factorizations | right | wrong |"
        );
        row!(out, "|---|---|---|---|---|---|---|---|---|---|---|");
        row!(
            out,
            "| {} | {} | {} | {} | {} | {:.2} | {:.2} | {} | {} | {:.3} % | {:.3} % |",
            self.scenario,
            self.frames,
            self.markers,
            self.track_ids,
            self.pieces,
            self.setup_s,
            self.labeling_s,
            self.proxies,
            self.factorizations,
            self.right_percent,
            self.wrong_percent,
        );
        Ok(())
    }
}

/// `bench deform`'s figures.
#[derive(Debug, Clone, Serialize)]
pub struct DeformFigures {
    /// The scenario.
    pub scenario: String,
    /// Local–global iterations per solve.
    pub iterations: usize,
    /// One row per method.
    pub methods: Vec<DeformMethod>,
}

/// One method of `bench deform`.
#[derive(Debug, Clone, Serialize)]
pub struct DeformMethod {
    /// The method and its size.
    pub method: String,
    /// Set-up, ms.
    pub setup_ms: f64,
    /// The first solve, ms.
    pub first_solve_ms: f64,
    /// The same handle set again, warm-started, ms.
    pub same_set_ms: f64,
    /// A new handle set (every other handle), ms.
    pub new_set_ms: f64,
    /// Mean distance from the simulator's skin over the vertices, mm.
    pub mean_error_mm: f64,
    /// Largest distance from the simulator's skin, mm.
    pub max_error_mm: f64,
}

impl Table for DeformFigures {
    fn write_table(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        row!(
            out,
            "| method | set-up (ms) | first solve, {} it. (ms) | same set again (ms) | new set: 11 handles (ms) | mean / max error, 21 handles (mm) |",
            self.iterations
        );
        row!(out, "|---|---|---|---|---|---|");
        for m in &self.methods {
            row!(
                out,
                "| {} | {:.1} | {:.2} | {:.2} | {:.2} | {:.2} / {:.2} |",
                m.method,
                m.setup_ms,
                m.first_solve_ms,
                m.same_set_ms,
                m.new_set_ms,
                m.mean_error_mm,
                m.max_error_mm
            );
        }
        Ok(())
    }
}

/// Runs `bench deform`.
pub fn deform(name: &str, iterations: usize) -> stretchcap_workflows::Result<DeformFigures> {
    let l = load_scenario(name, None)?;
    let s = Scenario::new(l.spec.clone(), &l.layout, l.mesh.clone(), 3, 20.0)?;
    let mesh = TriMesh::new(s.mesh.rest.clone(), s.mesh.triangles.clone())?;
    let bent = (0..200)
        .map(|k| s.pose(k as f64 * 0.1).vertices)
        .max_by(|a, b| {
            let d = |v: &Vec<[f64; 3]>| v.iter().zip(&mesh.vertices).map(|(p, q)| dist(*p, *q)).sum::<f64>();
            d(a).total_cmp(&d(b))
        })
        .unwrap_or_else(|| mesh.vertices.clone());
    let markers = &s.marker_vertices;
    let handles: Vec<Handle> = markers.iter().map(|&v| Handle { vertex: v, position: bent[v as usize] }).collect();
    let some: Vec<Handle> = handles.iter().copied().step_by(2).collect();
    let err = |x: &[[f64; 3]]| {
        let d: Vec<f64> = x.iter().zip(&bent).map(|(a, b)| dist(*a, *b)).collect();
        (d.iter().sum::<f64>() / d.len() as f64, d.iter().copied().fold(0.0, f64::max))
    };
    let mut methods = Vec::new();
    let t = Instant::now();
    let mut arap = Arap::new(&mesh);
    let setup = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    let first = arap.solve(&handles, None, iterations)?;
    let first_ms = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    arap.solve(&handles, Some(&first.positions), iterations)?;
    let again = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    arap.solve(&some, Some(&first.positions), iterations)?;
    let new_set = t.elapsed().as_secs_f64() * 1e3;
    let (mean, max) = err(&first.positions);
    methods.push(DeformMethod {
        method: format!("ARAP, {} vertices", mesh.len()),
        setup_ms: setup,
        first_solve_ms: first_ms,
        same_set_ms: again,
        new_set_ms: new_set,
        mean_error_mm: mean,
        max_error_mm: max,
    });
    let t = Instant::now();
    let mut model = SubspaceArap::new(&mesh, markers, SubspaceParams::default())?;
    let setup = t.elapsed().as_secs_f64() * 1e3;
    let targets: Vec<HandleTarget> =
        handles.iter().enumerate().map(|(k, h)| HandleTarget { handle: k, position: h.position }).collect();
    let t = Instant::now();
    let sol = model.solve(&targets, None, iterations)?;
    let x = model.positions(&sol.transforms);
    let first_ms = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    let again_sol = model.solve(&targets, Some(&sol.transforms), iterations)?;
    let _ = model.positions(&again_sol.transforms);
    let again = t.elapsed().as_secs_f64() * 1e3;
    let half: Vec<HandleTarget> = targets.iter().copied().step_by(2).collect();
    let t = Instant::now();
    let half_sol = model.solve(&half, Some(&sol.transforms), iterations)?;
    let _ = model.positions(&half_sol.transforms);
    let new_set = t.elapsed().as_secs_f64() * 1e3;
    let (mean, max) = err(&x);
    methods.push(DeformMethod {
        method: format!("subspace ARAP, {} handles, {} clusters", markers.len(), SubspaceParams::default().clusters),
        setup_ms: setup,
        first_solve_ms: first_ms,
        same_set_ms: again,
        new_set_ms: new_set,
        mean_error_mm: mean,
        max_error_mm: max,
    });
    Ok(DeformFigures { scenario: name.to_string(), iterations, methods })
}
