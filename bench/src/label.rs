//! `stretchcap bench label` and `stretchcap bench deform`: the labeler on a long simulated
//! take, and one deformation per method on the sensor mesh.

use std::time::Instant;

use stretchcap_deform::TriMesh;
use stretchcap_deform::arap::{Arap, Handle};
use stretchcap_deform::subspace::{HandleTarget, SubspaceArap, SubspaceParams};
use stretchcap_emulators::shipped::load_scenario;
use stretchcap_label::{Corrections, Frame, LabelParams, Labeler, MarkerModel};
use stretchcap_sim::{MocapEmulator, Scenario};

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
    out: &mut dyn std::io::Write,
) -> stretchcap_workflows::Result<()> {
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
    row!(
        out,
        "| scenario | frames | markers | track ids | pieces | set-up (s) | labeling (s) | proxies | factorizations | right | wrong |"
    );
    row!(out, "|---|---|---|---|---|---|---|---|---|---|---|");
    row!(
        out,
        "| {name} | {n_frames} | {} | {} | {} | {setup:.2} | {run:.2} | {} | {} | {:.3} % | {:.3} % |",
        s.marker_vertices.len(),
        tracks.len(),
        labeling.pieces.len(),
        labeling.proxies,
        labeling.factorizations,
        100.0 * right as f64 / marker_obs.max(1) as f64,
        100.0 * wrong as f64 / marker_obs.max(1) as f64,
    );
    Ok(())
}

/// Runs `bench deform`.
pub fn deform(name: &str, iterations: usize, out: &mut dyn std::io::Write) -> stretchcap_workflows::Result<()> {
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
    row!(
        out,
        "| method | set-up (ms) | first solve, {iterations} it. (ms) | same set again (ms) | new set: 11 handles (ms) | mean / max error, 21 handles (mm) |"
    );
    row!(out, "|---|---|---|---|---|---|");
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
    row!(
        out,
        "| ARAP, {} vertices | {setup:.1} | {first_ms:.1} | {again:.1} | {new_set:.1} | {mean:.2} / {max:.2} |",
        mesh.len()
    );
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
    row!(
        out,
        "| subspace ARAP, {} handles, {} clusters | {setup:.1} | {first_ms:.2} | {again:.2} | {new_set:.2} | {mean:.2} / {max:.2} |",
        markers.len(),
        SubspaceParams::default().clusters
    );
    Ok(())
}
