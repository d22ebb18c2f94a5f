//! Exports for building and reading a real sensor: the firmware's switching schedule, the
//! readout matrix, and laser-etching SVGs. Pure: every function returns text.

use geo::{BooleanOps, Coord, LineString, MultiPolygon, Polygon};
use serde::Serialize;

use crate::layout::{Layer, Layout};
use crate::readout::{Part, Readout};

/// One step of the switching schedule for one sub-sensor.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScheduleEntry {
    /// The step (sub-sensors are switched in parallel, so one step per row index).
    pub step: usize,
    /// The sub-sensor.
    pub group: u32,
    /// The row of `M` this step measures.
    pub row: usize,
    /// `"I"` for `M^I`, `"II"` for `M^II`.
    pub part: &'static str,
    /// Strips driven as the source (top strips first).
    pub source: Vec<String>,
    /// Strips grounded: every other strip of the sub-sensor.
    pub ground: Vec<String>,
}

/// The switching schedule: per step and sub-sensor, which strips are source and ground.
pub fn schedule(layout: &Layout, readout: &Readout) -> Vec<ScheduleEntry> {
    let mut out = Vec::new();
    for (step, rows) in readout.steps().iter().enumerate() {
        for &row in rows {
            let r = &readout.rows[row];
            let source: Vec<String> = r
                .source_top
                .iter()
                .map(|&t| layout.top[t].name.clone())
                .chain(r.source_bottom.iter().map(|&b| layout.bottom[b].name.clone()))
                .collect();
            let ground = layout
                .top
                .iter()
                .chain(&layout.bottom)
                .filter(|s| s.group == r.group && !source.contains(&s.name))
                .map(|s| s.name.clone())
                .collect();
            let part = if r.part == Part::Mandatory { "I" } else { "II" };
            out.push(ScheduleEntry { step, group: r.group, row, part, source, ground });
        }
    }
    out
}

/// The schedule as CSV: `step,group,row,part,source,ground` (strip names joined by `+`).
pub fn schedule_csv(entries: &[ScheduleEntry]) -> String {
    let mut s = String::from("step,group,row,part,source,ground\n");
    for e in entries {
        s.push_str(&format!(
            "{},{},{},{},{},{}\n",
            e.step,
            e.group,
            e.row,
            e.part,
            e.source.join("+"),
            e.ground.join("+")
        ));
    }
    s
}

/// The schedule as JSON (an array of entries).
pub fn schedule_json(entries: &[ScheduleEntry]) -> String {
    serde_json::to_string_pretty(entries).unwrap_or_else(|_| "[]".into())
}

/// `M` as CSV: one row per measurement: step, source strips, then its 0/1 entry per cell in
/// cell order (the header names each cell `TOP×BOTTOM`).
pub fn matrix_csv(layout: &Layout, readout: &Readout) -> String {
    let cells: Vec<String> = (0..layout.cells.len()).map(|c| layout.cell_name(c)).collect();
    let mut s = format!("step,source,{}\n", cells.join(","));
    let matrix = readout.matrix();
    for entry in schedule(layout, readout) {
        let entries: Vec<&str> = matrix[entry.row].iter().map(|&v| if v > 0.5 { "1" } else { "0" }).collect();
        s.push_str(&format!("{},{},{}\n", entry.step, entry.source.join("+"), entries.join(",")));
    }
    s
}

fn bounds(layout: &Layout) -> (f64, f64, f64, f64) {
    let xs = layout.outline.iter().map(|p| p[0]);
    let ys = layout.outline.iter().map(|p| p[1]);
    (
        xs.clone().fold(f64::INFINITY, f64::min),
        ys.clone().fold(f64::INFINITY, f64::min),
        xs.fold(f64::NEG_INFINITY, f64::max),
        ys.fold(f64::NEG_INFINITY, f64::max),
    )
}

/// An SVG document in mm for `layout`'s outline box; y points up as in the layout.
fn svg_document(layout: &Layout, body: &str) -> String {
    let (x0, y0, x1, y1) = bounds(layout);
    let (w, h) = (x1 - x0, y1 - y0);
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}mm\" height=\"{h}mm\" viewBox=\"{x0} {y0} {w} {h}\">\n\
         <g transform=\"translate(0 {}) scale(1 -1)\">\n{body}</g>\n</svg>\n",
        y0 + y1
    )
}

fn path_data(region: &MultiPolygon<f64>) -> String {
    let ring = |r: &LineString<f64>| {
        let mut d = String::new();
        for (i, c) in r.coords().enumerate() {
            d.push_str(&format!("{}{:.4} {:.4} ", if i == 0 { "M" } else { "L" }, c.x, c.y));
        }
        d.push('Z');
        d
    };
    region
        .0
        .iter()
        .flat_map(|p| std::iter::once(ring(p.exterior())).chain(p.interiors().iter().map(ring)))
        .collect::<Vec<_>>()
        .join(" ")
}

fn outline_polygon(layout: &Layout) -> Polygon<f64> {
    Polygon::new(
        LineString::from(layout.outline.iter().map(|p| Coord { x: p[0], y: p[1] }).collect::<Vec<_>>()),
        vec![],
    )
}

/// The laser-etching pattern of one conductive layer: the *negative*, i.e. the conductive
/// film to ablate (everything inside the outline that is not an electrode of this layer).
pub fn etching_svg(layout: &Layout, layer: Layer) -> String {
    let strips = match layer {
        Layer::Top => &layout.top,
        Layer::Bottom => &layout.bottom,
    };
    let electrodes = strips.iter().fold(MultiPolygon::new(vec![]), |acc, s| acc.union(&s.region));
    let negative = MultiPolygon::new(vec![outline_polygon(layout)]).difference(&electrodes);
    svg_document(layout, &format!("<path d=\"{}\" fill=\"black\" fill-rule=\"evenodd\"/>\n", path_data(&negative)))
}

/// The outline cut as a hairline path.
pub fn outline_svg(layout: &Layout) -> String {
    let d = path_data(&MultiPolygon::new(vec![outline_polygon(layout)]));
    svg_document(layout, &format!("<path d=\"{d}\" fill=\"none\" stroke=\"red\" stroke-width=\"0.1\"/>\n"))
}

/// A diverging color (blue–white–red) for `v` in [-1, 1].
fn color(v: f64) -> String {
    let v = v.clamp(-1.0, 1.0);
    let (r, g, b) = if v >= 0.0 {
        (255.0, 255.0 * (1.0 - v), 255.0 * (1.0 - v))
    } else {
        (255.0 * (1.0 + v), 255.0 * (1.0 + v), 255.0)
    };
    format!("rgb({},{},{})", r as u8, g as u8, b as u8)
}

/// Panels of the layout's cells colored by per-cell values (each panel: a title and one
/// value per cell, shown relative to `scale`, positive red, negative blue), side by side.
pub fn cells_figure(layout: &Layout, panels: &[(&str, Vec<f64>)], scale: f64) -> String {
    let (x0, y0, x1, y1) = bounds(layout);
    let (w, h) = (x1 - x0, y1 - y0);
    let pad = 12.0;
    let mut body = String::new();
    for (k, (title, values)) in panels.iter().enumerate() {
        let ox = k as f64 * (w + pad) - x0 + pad / 2.0;
        let oy = pad + y1;
        body.push_str(&format!(
            "<text x=\"{:.2}\" y=\"{:.2}\" font-family=\"sans-serif\" font-size=\"6\">{title}</text>\n",
            ox + x0,
            pad * 0.6
        ));
        body.push_str(&format!(
            "<g transform=\"translate({ox:.3} {oy:.3}) scale(1 -1)\">\n<path d=\"{}\" fill=\"none\" stroke=\"#888\" stroke-width=\"0.3\"/>\n",
            path_data(&MultiPolygon::new(vec![outline_polygon(layout)]))
        ));
        for (c, cell) in layout.cells.iter().enumerate() {
            let v = values.get(c).copied().unwrap_or(0.0) / scale;
            body.push_str(&format!(
                "<path d=\"{}\" fill=\"{}\" stroke=\"#444\" stroke-width=\"0.2\"/>\n",
                path_data(&MultiPolygon::new(vec![cell.polygon.clone()])),
                color(v)
            ));
        }
        body.push_str("</g>\n");
    }
    let total_w = panels.len() as f64 * (w + pad);
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{:.0}\" height=\"{:.0}\" viewBox=\"0 0 {total_w:.2} {:.2}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n{body}</svg>\n",
        total_w * 4.0,
        (h + 2.0 * pad) * 4.0,
        h + 2.0 * pad
    )
}
