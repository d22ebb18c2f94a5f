//! A picture of a scenario as SVG: the mesh at its most deformed instant, triangles colored
//! by area stretch, and every cell's capacitance ratio over the take with the driving value.

use std::fmt::Write;

use crate::geom::{V3, axis_angle, mul_m, mul_v};
use crate::scenario::Scenario;
use crate::scenario::stretch::triangle_stretches;

/// Blue (compressed) through white (rest) to red (stretched) for an area ratio.
fn stretch_color(ratio: f64) -> String {
    let u = (ratio.max(1e-6).log2() / 0.8).clamp(-1.0, 1.0);
    let (r, g, b) = if u >= 0.0 {
        (255.0, 255.0 * (1.0 - u), 255.0 * (1.0 - u))
    } else {
        (255.0 * (1.0 + u), 255.0 * (1.0 + u), 255.0)
    };
    format!("rgb({:.0},{:.0},{:.0})", r, g, b)
}

/// The figure for `scenario`, sampling the take every `step_s`.
pub fn scenario_figure(scenario: &Scenario, step_s: f64) -> String {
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
    let (w, h) = (1100.0, 460.0);
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(svg, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    let _ = writeln!(
        svg,
        r#"<text x="10" y="20" font-size="15">{}: {} (seed-drawn take, {:.0} s)</text>"#,
        scenario.spec.name,
        escape(&scenario.spec.description),
        scenario.duration_s
    );
    render_mesh(&mut svg, scenario, best_t, [10.0, 35.0, 420.0, 415.0]);
    plot_series(&mut svg, &series, step_s, [470.0, 40.0, 610.0, 260.0], "cell capacitance ratio C/C0 (every cell)");
    let names = scenario.drive_names();
    let label = names.first().cloned().unwrap_or_default();
    plot_series(&mut svg, &[drive], step_s, [470.0, 330.0, 610.0, 100.0], &label);
    svg.push_str("</svg>\n");
    svg
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

fn render_mesh(svg: &mut String, scenario: &Scenario, t: f64, [x0, y0, w, h]: [f64; 4]) {
    let mesh = &scenario.mesh;
    let pose = scenario.pose(t);
    let on_limb = scenario.mesh.circumference.is_some() || scenario.spec.limb.radius_mm.is_some();
    // A three-quarter view: limbs lie along the screen's x, tables are seen from above-front.
    let view = if on_limb {
        mul_m(
            &axis_angle([1.0, 0.0, 0.0], -0.35),
            &mul_m(&axis_angle([0.0, 1.0, 0.0], -std::f64::consts::FRAC_PI_2), &axis_angle([0.0, 0.0, 1.0], 0.6)),
        )
    } else {
        mul_m(&axis_angle([1.0, 0.0, 0.0], -0.9), &axis_angle([0.0, 0.0, 1.0], 0.3))
    };
    let p: Vec<V3> = pose.vertices.iter().map(|v| mul_v(&view, *v)).collect();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for q in &p {
        lo = [lo[0].min(q[0]), lo[1].min(q[1])];
        hi = [hi[0].max(q[0]), hi[1].max(q[1])];
    }
    let s = (w / (hi[0] - lo[0]).max(1e-9)).min((h - 30.0) / (hi[1] - lo[1]).max(1e-9)) * 0.95;
    let to = |q: V3| (x0 + (q[0] - lo[0]) * s, y0 + h - 30.0 - (q[1] - lo[1]) * s);
    let stretch = triangle_stretches(mesh, &pose.vertices);
    let mut order: Vec<usize> = (0..mesh.triangles.len()).collect();
    let depth = |t: usize| mesh.triangles[t].iter().map(|&v| p[v as usize][2]).sum::<f64>();
    order.sort_by(|&a, &b| depth(a).total_cmp(&depth(b)));
    for t in order {
        let pts: Vec<String> = mesh.triangles[t]
            .iter()
            .map(|&v| {
                let (x, y) = to(p[v as usize]);
                format!("{x:.1},{y:.1}")
            })
            .collect();
        let _ = writeln!(
            svg,
            r##"<polygon points="{}" fill="{}" stroke="#555" stroke-width="0.2"/>"##,
            pts.join(" "),
            stretch_color(stretch[t].area)
        );
    }
    for &v in &scenario.marker_vertices {
        let (x, y) = to(p[v as usize]);
        let _ = writeln!(svg, r##"<circle cx="{x:.1}" cy="{y:.1}" r="2.5" fill="#222"/>"##);
    }
    let _ = writeln!(
        svg,
        r#"<text x="{x0}" y="{}">mesh at t = {t:.1} s (most deformed); color: area ratio, blue 0.57 · white 1 · red 1.74; dots: markers</text>"#,
        y0 + h - 5.0
    );
}

fn plot_series(svg: &mut String, series: &[Vec<f64>], step_s: f64, [x0, y0, w, h]: [f64; 4], title: &str) {
    let all = series.iter().flatten().copied().filter(|v| v.is_finite());
    let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    let (lo, hi) = if hi > lo { (lo, hi) } else { (lo - 1.0, lo + 1.0) };
    let len = series.first().map_or(1, Vec::len).max(2);
    let x = |k: usize| x0 + w * k as f64 / (len - 1) as f64;
    let y = |v: f64| y0 + h - h * (v - lo) / (hi - lo);
    let _ = writeln!(svg, r##"<rect x="{x0}" y="{y0}" width="{w}" height="{h}" fill="none" stroke="#999"/>"##);
    let _ = writeln!(svg, r#"<text x="{x0}" y="{}">{}</text>"#, y0 - 5.0, escape(title));
    let _ = writeln!(svg, r#"<text x="{}" y="{}" text-anchor="end">{hi:.2}</text>"#, x0 - 4.0, y0 + 10.0);
    let _ = writeln!(svg, r#"<text x="{}" y="{}" text-anchor="end">{lo:.2}</text>"#, x0 - 4.0, y0 + h);
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" text-anchor="end">{:.0} s</text>"#,
        x0 + w,
        y0 + h + 14.0,
        (len - 1) as f64 * step_s
    );
    for (i, s) in series.iter().enumerate() {
        let hue = (i * 47) % 360;
        let pts: Vec<String> = s
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .map(|(k, v)| format!("{:.1},{:.1}", x(k), y(*v)))
            .collect();
        let _ = writeln!(
            svg,
            r#"<polyline points="{}" fill="none" stroke="hsl({hue},60%,45%)" stroke-width="0.7" stroke-opacity="0.7"/>"#,
            pts.join(" ")
        );
    }
}
