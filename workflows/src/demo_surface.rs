//! The demo report's surface figure: the live reconstruction of the test take at its most
//! deformed round and at its worst-error round, triangles coloured by their area against
//! the rest mesh, the mocap's markers (dots) beside the model's predictions (rings).
//!
//! Most deformed: the largest mean |ln(area / rest area)| over the mesh's triangles, a
//! measure that needs no frame. Worst error: the largest mean distance between the live
//! prediction and the labeled mocap marker over the markers seen in that round. The view
//! looks along the reconstructed surface's least principal axis, the largest one across
//! the picture; triangles are drawn far first.

use std::collections::HashMap;
use std::path::Path;

use crate::Context;
use stretchcap_charts::{MeshPicture, stretch_colour, surface_panels};
use stretchcap_schemas::streams::{ModelPrediction, ReconstructedMesh};
use stretchcap_sessions::StreamReader;
use stretchcap_stages::reconstruction_model::load_reconstruction;
use stretchcap_stages::training_data::load_training_set;

/// The figure and the rounds it shows.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SurfaceFigure {
    /// The SVG.
    #[serde(skip)]
    pub svg: String,
    /// The most deformed round, and its mean |ln area ratio|.
    pub most_deformed: (u64, f64),
    /// The worst-error round, and its mean marker error (mm).
    pub worst_error: (u64, f64),
}

type V3 = [f64; 3];

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn area(p: &[V3], t: [u32; 3]) -> f64 {
    let (a, b, c) = (p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]);
    let (u, v) = (sub(b, a), sub(c, a));
    let n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
    0.5 * dot(n, n).sqrt()
}

fn to_f64(v: &[[f32; 3]]) -> Vec<V3> {
    v.iter().map(|p| p.map(f64::from)).collect()
}

/// The screen axes (x, y) and the view direction for `p`: its principal axes, largest first.
fn view_axes(p: &[V3]) -> crate::Result<[V3; 3]> {
    let n = p.len().max(1) as f64;
    let mean = p.iter().fold([0.0; 3], |m, q| [m[0] + q[0] / n, m[1] + q[1] / n, m[2] + q[2] / n]);
    let cov = faer::Mat::from_fn(3, 3, |i, j| p.iter().map(|q| (q[i] - mean[i]) * (q[j] - mean[j])).sum::<f64>() / n);
    let eig = cov
        .self_adjoint_eigen(faer::Side::Lower)
        .map_err(|e| crate::Error::msg(format!("the surface's principal axes: {e:?}")))?;
    let u = eig.U();
    let axis = |k: usize| [u[(0, k)], u[(1, k)], u[(2, k)]];
    Ok([axis(2), axis(1), axis(0)])
}

fn picture(
    triangles: &[[u32; 3]],
    rest_area: &[f64],
    p: &[V3],
    axes: &[V3; 3],
    dots: &[V3],
    rings: &[V3],
    caption: String,
) -> MeshPicture {
    let flat = |q: V3| (dot(q, axes[0]), dot(q, axes[1]));
    let depth = |t: &[u32; 3]| t.iter().map(|&v| dot(p[v as usize], axes[2])).sum::<f64>();
    let mut order: Vec<usize> = (0..triangles.len()).collect();
    order.sort_by(|&a, &b| depth(&triangles[a]).total_cmp(&depth(&triangles[b])));
    MeshPicture {
        triangles: order.iter().map(|&t| triangles[t].map(|v| flat(p[v as usize]))).collect(),
        fills: order
            .iter()
            .map(|&t| stretch_colour(if rest_area[t] > 0.0 { area(p, triangles[t]) / rest_area[t] } else { 1.0 }))
            .collect(),
        dots: dots.iter().map(|&q| flat(q)).collect(),
        rings: rings.iter().map(|&q| flat(q)).collect(),
        caption,
    }
}

/// The surface figure of the live session `test_dir`, reconstructed with the model in
/// `model_dir` and labeled (its mocap markers are the dots).
pub fn surface_figure(test_dir: &Path, model_dir: &Path) -> crate::Result<SurfaceFigure> {
    let set = load_training_set(&[test_dir.to_path_buf()])?;
    let loaded = load_reconstruction(model_dir, &set.layout, false)
        .with_context(|| format!("loading {} for the surface figure", model_dir.display()))?;
    let mesh = &loaded.reconstruction.model.mesh;
    let rest_area: Vec<f64> = mesh.triangles.iter().map(|&t| area(&mesh.vertices, t)).collect();
    let meshes = StreamReader::<ReconstructedMesh>::open(test_dir)?.read_all()?;
    let predictions = StreamReader::<ModelPrediction>::open(test_dir)?.read_all()?;
    if let Some(m) = meshes.iter().find(|m| m.vertices_mm.len() != mesh.vertices.len()) {
        crate::bail!(
            "{}: round {} has {} mesh vertices, the model's mesh {}",
            test_dir.display(),
            m.round_seq,
            m.vertices_mm.len(),
            mesh.vertices.len()
        );
    }
    let deformation = |m: &ReconstructedMesh| {
        let p = to_f64(&m.vertices_mm);
        let (sum, n) = mesh
            .triangles
            .iter()
            .zip(&rest_area)
            .filter(|(_, a)| **a > 0.0)
            .fold((0.0, 0usize), |acc, (t, a)| (acc.0 + (area(&p, *t) / a).max(1e-9).ln().abs(), acc.1 + 1));
        sum / n.max(1) as f64
    };
    let (deformed, deformed_score) = meshes
        .iter()
        .map(|m| (m, deformation(m)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .context(format!("{}: no reconstructed meshes", test_dir.display()))?;
    // The worst-error round among the labeled rounds the model predicted.
    let by_round: HashMap<u64, &ModelPrediction> = predictions.iter().map(|p| (p.round_seq, p)).collect();
    let rows = &set.rows;
    let m = rows.n_markers;
    let mut worst: Option<(usize, f64)> = None;
    for (r, round) in rows.round_seq.iter().enumerate() {
        let Some(pred) = by_round.get(round) else { continue };
        let (mut sum, mut seen) = (0.0, 0usize);
        for k in 0..m.min(pred.markers_mm.len()) {
            if !rows.observed[r * m + k] {
                continue;
            }
            let t = &rows.targets[(r * m + k) * 3..(r * m + k) * 3 + 3];
            let d = sub(pred.markers_mm[k].map(f64::from), [t[0], t[1], t[2]].map(f64::from));
            sum += dot(d, d).sqrt();
            seen += 1;
        }
        if seen > 0 && worst.is_none_or(|(_, e)| sum / seen as f64 > e) {
            worst = Some((r, sum / seen as f64));
        }
    }
    let (worst_row, worst_mm) = worst.context(format!("{}: no labeled round was predicted", test_dir.display()))?;
    let worst_round = rows.round_seq[worst_row];
    let worst_mesh = meshes
        .iter()
        .find(|x| x.round_seq == worst_round)
        .context(format!("{}: round {worst_round} has no reconstructed mesh", test_dir.display()))?;
    let markers_at = |round: u64| -> (Vec<V3>, Vec<V3>) {
        let pred = by_round.get(&round).map(|p| to_f64(&p.markers_mm)).unwrap_or_default();
        let truth = rows
            .round_seq
            .iter()
            .position(|&x| x == round)
            .map(|r| {
                (0..m)
                    .filter(|k| rows.observed[r * m + k])
                    .map(|k| {
                        let t = &rows.targets[(r * m + k) * 3..(r * m + k) * 3 + 3];
                        [t[0], t[1], t[2]].map(f64::from)
                    })
                    .collect()
            })
            .unwrap_or_default();
        (truth, pred)
    };
    let mut panels = Vec::new();
    for (x, caption) in [
        (deformed, format!("round {}: most deformed (mean |ln area ratio| {deformed_score:.3})", deformed.round_seq)),
        (worst_mesh, format!("round {worst_round}: worst error, {worst_mm:.2} mm mean over its markers")),
    ] {
        let p = to_f64(&x.vertices_mm);
        let axes = view_axes(&p)?;
        let (truth, pred) = markers_at(x.round_seq);
        panels.push(picture(&mesh.triangles, &rest_area, &p, &axes, &truth, &pred, caption));
    }
    let title = "live reconstruction of the test take: colour = triangle area / rest (blue 0.57, white 1, red 1.74); dots: mocap markers; rings: predicted";
    let svg = surface_panels(title, &panels)?;
    Ok(SurfaceFigure { svg, most_deformed: (deformed.round_seq, deformed_score), worst_error: (worst_round, worst_mm) })
}
