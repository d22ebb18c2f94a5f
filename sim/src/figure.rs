//! A picture of a scenario as SVG: the mesh at its most deformed instant, triangles colored
//! by area stretch, and every cell's capacitance ratio over the take with the driving value.
//! The data is computed here; `stretchcap-charts` draws it.

use stretchcap_charts::{ChartError, MeshPicture, stretch_colour as stretch_color};

use crate::geom::{V3, axis_angle, mul_m, mul_v};
use crate::scenario::Scenario;
use crate::scenario::stretch::triangle_stretches;

/// The figure for `scenario`, sampling the take every `step_s`.
pub fn scenario_figure(scenario: &Scenario, step_s: f64) -> Result<String, ChartError> {
    let mesh = &scenario.mesh;
    let n = ((scenario.duration_s / step_s).floor() as usize).max(1);
    let mut series: Vec<Vec<f64>> = vec![Vec::with_capacity(n + 1); mesh.cell_triangles.len()];
    let mut drive: Vec<f64> = Vec::with_capacity(n + 1);
    let (mut best_t, mut best) = (0.0, -1.0);
    let rest = mesh.areas_3d(&mesh.rest);
    for k in 0..=n {
        let t = k as f64 * step_s;
        let pose = scenario.pose(t);
        let r = mesh.cell_capacitance_ratios_from(&rest, &pose.vertices);
        let spread: f64 = r.iter().map(|x| (x - 1.0).abs()).sum();
        if spread > best {
            (best, best_t) = (spread, t);
        }
        for (s, v) in series.iter_mut().zip(&r) {
            s.push(*v);
        }
        drive.push(pose.drive.first().copied().unwrap_or(0.0));
    }
    let title = format!(
        "{}: {} (seed-drawn take, {:.0} s)",
        scenario.spec.name, scenario.spec.description, scenario.duration_s
    );
    stretchcap_charts::scenario_figure(
        &title,
        &mesh_picture(scenario, best_t),
        "cell capacitance ratio C/C0 (every cell)",
        &series,
        &scenario.drive_names().first().cloned().unwrap_or_default(),
        &drive,
        step_s,
    )
}

/// The mesh at `t` from a three-quarter view, far triangles first.
fn mesh_picture(scenario: &Scenario, t: f64) -> MeshPicture {
    let mesh = &scenario.mesh;
    let pose = scenario.pose(t);
    let on_limb = scenario.mesh.circumference.is_some() || scenario.spec.limb.radius_mm.is_some();
    // Limbs lie along the screen's x, tables are seen from above-front.
    let view = if on_limb {
        mul_m(
            &axis_angle([1.0, 0.0, 0.0], -0.35),
            &mul_m(&axis_angle([0.0, 1.0, 0.0], -std::f64::consts::FRAC_PI_2), &axis_angle([0.0, 0.0, 1.0], 0.6)),
        )
    } else {
        mul_m(&axis_angle([1.0, 0.0, 0.0], -0.9), &axis_angle([0.0, 0.0, 1.0], 0.3))
    };
    let p: Vec<V3> = pose.vertices.iter().map(|v| mul_v(&view, *v)).collect();
    let flat = |v: u32| (p[v as usize][0], p[v as usize][1]);
    let stretch = triangle_stretches(mesh, &pose.vertices);
    let mut order: Vec<usize> = (0..mesh.triangles.len()).collect();
    let depth = |t: usize| mesh.triangles[t].iter().map(|&v| p[v as usize][2]).sum::<f64>();
    order.sort_by(|&a, &b| depth(a).total_cmp(&depth(b)));
    MeshPicture {
        triangles: order.iter().map(|&t| mesh.triangles[t].map(flat)).collect(),
        fills: order.iter().map(|&t| stretch_color(stretch[t].area)).collect(),
        dots: scenario.marker_vertices.iter().map(|&v| flat(v)).collect(),
        rings: Vec::new(),
        caption: format!(
            "mesh at t = {t:.1} s (most deformed); color: area ratio, blue 0.57 · white 1 · red 1.74; dots: markers"
        ),
    }
}
