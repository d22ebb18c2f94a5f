//! The scenario figure: a mesh seen from one side, triangles shaded, markers as dots, beside
//! the curves of every cell over the take and the value that drives it.

use plotters::prelude::*;

use crate::{Rgb, Why, hue, span_of};

/// A mesh already projected to the picture's plane, triangles in drawing order (far first).
#[derive(Clone, Debug, Default)]
pub struct MeshPicture {
    /// Each triangle's corners (any units; the picture fits them to its panel).
    pub triangles: Vec<[(f64, f64); 3]>,
    /// Each triangle's fill.
    pub fills: Vec<Rgb>,
    /// Points drawn over the mesh (markers).
    pub dots: Vec<(f64, f64)>,
    /// A second set of points, drawn as rings (e.g. predicted markers beside measured dots).
    pub rings: Vec<(f64, f64)>,
    /// The line under the mesh.
    pub caption: String,
}

/// The whole figure, 1100 x 460: `mesh` on the left; on the right `curves` (one per cell,
/// sampled every `step_s`) titled `curves_title`, and under it `drive` titled `drive_title`.
pub fn scenario_figure(
    title: &str,
    mesh: &MeshPicture,
    curves_title: &str,
    curves: &[Vec<f64>],
    drive_title: &str,
    drive: &[f64],
    step_s: f64,
) -> Result<String, crate::ChartError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1100, 460)).into_drawing_area();
        root.fill(&WHITE).of(title)?;
        root.draw(&Text::new(title.to_string(), (10, 8), ("sans-serif", 15).into_font())).of(title)?;
        draw_mesh(&root, mesh, [10.0, 35.0, 420.0, 415.0]).of(title)?;
        let (_, right) = root.split_horizontally(450);
        let (top, bottom) = right.split_vertically(320);
        panel(&top, curves_title, curves, step_s).of(title)?;
        panel(&bottom, drive_title, std::slice::from_ref(&drive.to_vec()), step_s).of(title)?;
        root.present().of(title)?;
    }
    Ok(svg)
}

/// Meshes side by side, 560 x 480 each, under `title`: each panel fits its own triangles,
/// dots and rings, with its caption beneath.
pub fn surface_panels(title: &str, panels: &[MeshPicture]) -> Result<String, crate::ChartError> {
    let mut svg = String::new();
    {
        let width = 560 * panels.len().max(1) as u32;
        let root = SVGBackend::with_string(&mut svg, (width, 480)).into_drawing_area();
        root.fill(&WHITE).of(title)?;
        root.draw(&Text::new(title.to_string(), (10, 8), ("sans-serif", 15).into_font())).of(title)?;
        for (i, p) in panels.iter().enumerate() {
            draw_mesh(&root, p, [10.0 + 560.0 * i as f64, 35.0, 540.0, 435.0]).of(title)?;
        }
        root.present().of(title)?;
    }
    Ok(svg)
}

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

fn draw_mesh(root: &Area<'_>, mesh: &MeshPicture, [x0, y0, w, h]: [f64; 4]) -> Result<(), String> {
    let all = || mesh.triangles.iter().flatten().chain(&mesh.dots);
    let (lx, hx) = span_of(all().map(|p| p.0));
    let (ly, hy) = span_of(all().map(|p| p.1));
    let s = (w / (hx - lx)).min((h - 30.0) / (hy - ly)) * 0.95;
    let to = |p: (f64, f64)| ((x0 + (p.0 - lx) * s) as i32, (y0 + h - 30.0 - (p.1 - ly) * s) as i32);
    let edge = Rgb(0x55, 0x55, 0x55).plotters().mix(0.25).stroke_width(1);
    // Edges help a coarse mesh; on a dense one they would hide the fills.
    let edges = mesh.triangles.len() <= 3_000;
    for (t, fill) in mesh.triangles.iter().zip(&mesh.fills) {
        let corners: Vec<(i32, i32)> = t.iter().map(|&p| to(p)).collect();
        root.draw(&Polygon::new(corners.clone(), fill.plotters().filled())).why()?;
        if edges {
            let mut outline = corners;
            outline.push(outline[0]);
            root.draw(&PathElement::new(outline, edge)).why()?;
        }
    }
    for &d in &mesh.dots {
        root.draw(&Circle::new(to(d), 3, Rgb(0x22, 0x22, 0x22).plotters().filled())).why()?;
    }
    for &r in &mesh.rings {
        root.draw(&Circle::new(to(r), 5, Rgb(0x1f, 0x78, 0xb4).plotters().stroke_width(2))).why()?;
    }
    let caption = Text::new(mesh.caption.clone(), (x0 as i32, (y0 + h - 16.0) as i32), ("sans-serif", 12));
    root.draw(&caption).why()?;
    Ok(())
}

fn panel(area: &Area<'_>, title: &str, series: &[Vec<f64>], step_s: f64) -> Result<(), String> {
    let (lo, hi) = span_of(series.iter().flatten().copied());
    let len = series.first().map_or(1, Vec::len).max(2);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 12))
        .margin(8)
        .x_label_area_size(22)
        .y_label_area_size(44)
        .build_cartesian_2d(0.0..(len - 1) as f64 * step_s, lo..hi)
        .why()?;
    chart.configure_mesh().x_desc("s").light_line_style(WHITE).draw().why()?;
    for (i, s) in series.iter().enumerate() {
        let points = s.iter().enumerate().filter(|(_, v)| v.is_finite()).map(|(k, v)| (k as f64 * step_s, *v));
        chart.draw_series(LineSeries::new(points, hue(i).mix(0.7).stroke_width(1))).why()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_figure_draws_every_triangle_and_dot() {
        let mesh = MeshPicture {
            triangles: vec![[(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)], [(1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]],
            fills: vec![Rgb(255, 0, 0), Rgb(0, 0, 255)],
            dots: vec![(0.5, 0.5)],
            rings: vec![],
            caption: "mesh at t = 1 s".into(),
        };
        let curves = vec![vec![1.0, 1.1, 1.2], vec![1.0, 0.9, 0.8]];
        let svg = scenario_figure("elbow", &mesh, "C/C0", &curves, "angle", &[0.0, 0.5, 1.0], 0.5).unwrap();
        assert_eq!(svg.matches("<polygon").count(), 2);
        assert_eq!(svg.matches("<circle").count(), 1);
        for text in ["elbow", "mesh at t = 1 s", "C/C0", "angle"] {
            assert!(svg.contains(text), "{text} missing");
        }
    }

    #[test]
    fn surface_panels_draw_each_panels_triangles_dots_and_rings() {
        let panel = |caption: &str| MeshPicture {
            triangles: vec![[(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)]],
            fills: vec![Rgb(255, 255, 255)],
            dots: vec![(0.2, 0.2), (0.4, 0.4)],
            rings: vec![(0.3, 0.3)],
            caption: caption.into(),
        };
        let svg = surface_panels("take", &[panel("most deformed"), panel("worst error")]).unwrap();
        assert_eq!(svg.matches("<polygon").count(), 2);
        assert_eq!(svg.matches("<circle").count(), 6);
        assert!(svg.contains("most deformed") && svg.contains("worst error"));
    }
}
