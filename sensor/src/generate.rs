//! Generators of the shipped layouts (`config/sensors/*.toml`), so their geometry is
//! reproducible and documented in code.
//!
//! * [`paper_3x2`]: the paper's Fig. 6 example: 2 top × 3 bottom rectangular strips, 6 cells.
//! * [`prototype_92`]: like the paper's prototype (Fig. 3c). It has 12 top and 12 bottom
//!   strips on a warped grid that brings every lead to the bottom edge, 92 circular cells,
//!   and 21 marker cells. It is 250 × 140 mm, to be glued into a cylinder of 250 mm
//!   circumference around a forearm near the elbow or wrist.
//! * [`biceps_144`]: 300 × 250 mm with four identical 6 × 6 sub-sensors read in parallel
//!   (144 cells). The lower two have their connectors on the bottom edge and the upper two,
//!   mirrored, on the top edge.
//!
//! The warped grid: a top strip runs up from the lead edge at `x_t` and turns right at
//! height `y_t` (an ⌐ shape); a bottom strip runs straight up at `x_b`. Top strip `t` and
//! bottom strip `b` cross, once, iff `x_b > x_t`. The tops are a staircase (further right means
//! lower), so tops never touch each other, and the order of the `x_t` and `x_b` slots sets
//! which pairs cross. Each crossing gets a disc on both layers, which is the circular cell.

use crate::layout::spec::{LayoutSpec, MarkerSpec, OutlineSpec, ShapeSpec, StripSpec, TopologySpec};

const TRACE_MM: f64 = 1.5;

fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<[f64; 2]> {
    vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]
}

/// The paper's 3×2 example (Fig. 6): top strips `1`, `2`; bottom strips `A`, `B`, `Γ`.
pub fn paper_3x2() -> LayoutSpec {
    let top = [("1", 8.0), ("2", 34.0)]
        .iter()
        .map(|&(name, y)| StripSpec {
            name: name.into(),
            group: 0,
            pad: Some([2.0, y + 9.0]),
            shapes: vec![ShapeSpec::Polygon { polygon: rect(0.0, y, 90.0, y + 18.0)[..4].to_vec() }],
        })
        .collect();
    let bottom = [("A", 8.0), ("B", 36.0), ("Γ", 64.0)]
        .iter()
        .map(|&(name, x)| StripSpec {
            name: name.into(),
            group: 0,
            pad: Some([x + 9.0, 2.0]),
            shapes: vec![ShapeSpec::Polygon { polygon: rect(x, 0.0, x + 18.0, 60.0)[..4].to_vec() }],
        })
        .collect();
    let pair = |t: &str, b: &str| [t.to_string(), b.to_string()];
    let cells: Vec<[String; 2]> =
        ["A", "B", "Γ"].iter().flat_map(|b| ["1", "2"].iter().map(move |t| pair(t, b))).collect();
    LayoutSpec {
        name: "paper-3x2".into(),
        description: "The paper's Fig. 6 example: 2 top and 3 bottom strips, 6 cells; every cell carries a marker."
            .into(),
        topology: TopologySpec::Flat,
        outline: OutlineSpec { points: rect(0.0, 0.0, 90.0, 60.0) },
        top,
        bottom,
        markers: MarkerSpec { frame: [pair("1", "A"), pair("2", "A"), pair("1", "B")], cells },
    }
}

/// One warped-grid sub-sensor in local coordinates (leads at y = 0).
struct Grid {
    /// `'T'`/`'B'` per column slot, left to right.
    slots: &'static str,
    slot_x0: f64,
    slot_dx: f64,
    /// Height of the lowest top strip's horizontal run, and the spacing of the others above it.
    y0: f64,
    dy: f64,
    /// Where the top strips' horizontal runs end, and the bottom strips' top end.
    x_end: f64,
    y_end: f64,
    radius: f64,
}

struct GridStrips {
    /// (x, y_turn, crossings (x, y)) per top strip, left to right.
    tops: Vec<(f64, f64, Vec<[f64; 2]>)>,
    /// (x, crossings) per bottom strip, left to right.
    bottoms: Vec<(f64, Vec<[f64; 2]>)>,
}

impl Grid {
    fn strips(&self) -> GridStrips {
        let xs: Vec<(char, f64)> =
            self.slots.chars().enumerate().map(|(k, c)| (c, self.slot_x0 + k as f64 * self.slot_dx)).collect();
        let top_x: Vec<f64> = xs.iter().filter(|(c, _)| *c == 'T').map(|&(_, x)| x).collect();
        let bottom_x: Vec<f64> = xs.iter().filter(|(c, _)| *c == 'B').map(|&(_, x)| x).collect();
        let n_top = top_x.len();
        let tops = top_x
            .iter()
            .enumerate()
            .map(|(t, &x)| {
                let y = self.y0 + (n_top - 1 - t) as f64 * self.dy;
                let crossings = bottom_x.iter().filter(|&&xb| xb > x).map(|&xb| [xb, y]).collect();
                (x, y, crossings)
            })
            .collect::<Vec<_>>();
        let bottoms = bottom_x
            .iter()
            .map(|&xb| {
                let crossings = tops.iter().filter(|(xt, _, _)| *xt < xb).map(|(_, y, _)| [xb, *y]).collect();
                (xb, crossings)
            })
            .collect();
        GridStrips { tops, bottoms }
    }
}

/// Maps local grid coordinates into the sheet.
type Place = dyn Fn([f64; 2]) -> [f64; 2];

fn grid_specs(grid: &Grid, group: u32, prefix: &str, place: &Place) -> (Vec<StripSpec>, Vec<StripSpec>) {
    let s = grid.strips();
    let disc = |c: [f64; 2]| ShapeSpec::Circle { circle: place(c), radius: grid.radius };
    let tops = s
        .tops
        .iter()
        .enumerate()
        .map(|(i, (x, y, crossings))| {
            let mut shapes = vec![ShapeSpec::Polyline {
                polyline: vec![place([*x, 1.0]), place([*x, *y]), place([grid.x_end, *y])],
                width: TRACE_MM,
            }];
            shapes.extend(crossings.iter().map(|&c| disc(c)));
            StripSpec { name: format!("{prefix}T{}", i + 1), group, pad: Some(place([*x, 1.0])), shapes }
        })
        .collect();
    let bottoms = s
        .bottoms
        .iter()
        .enumerate()
        .map(|(i, (x, crossings))| {
            let mut shapes = vec![ShapeSpec::Polyline {
                polyline: vec![place([*x, 1.0]), place([*x, grid.y_end])],
                width: TRACE_MM,
            }];
            shapes.extend(crossings.iter().map(|&c| disc(c)));
            StripSpec { name: format!("{prefix}B{}", i + 1), group, pad: Some(place([*x, 1.0])), shapes }
        })
        .collect();
    (tops, bottoms)
}

/// Cells (top name, bottom name, position) of a set of strips, by matching disc centers.
fn grid_cells(tops: &[StripSpec], bottoms: &[StripSpec]) -> Vec<(String, String, [f64; 2])> {
    let centers = |s: &StripSpec| -> Vec<[f64; 2]> {
        s.shapes
            .iter()
            .filter_map(|sh| if let ShapeSpec::Circle { circle, .. } = sh { Some(*circle) } else { None })
            .collect()
    };
    let mut out = Vec::new();
    for b in bottoms {
        for t in tops.iter().filter(|t| t.group == b.group) {
            for c in centers(t) {
                if centers(b).iter().any(|d| (d[0] - c[0]).abs() < 1e-9 && (d[1] - c[1]).abs() < 1e-9) {
                    out.push((t.name.clone(), b.name.clone(), c));
                }
            }
        }
    }
    out
}

/// Distance in the sheet, wrapping around the seam of a cylinder of `circumference`.
pub fn sheet_distance(a: [f64; 2], b: [f64; 2], circumference: Option<f64>) -> f64 {
    let mut dx = (a[0] - b[0]).abs();
    if let Some(c) = circumference {
        dx = dx.min(c - dx);
    }
    dx.hypot(a[1] - b[1])
}

/// Picks `count` marker cells by farthest-point sampling, starting from the cell nearest
/// the centroid, and the frame: the first marker and its two nearest markers.
fn pick_markers(cells: &[(String, String, [f64; 2])], count: usize, circumference: Option<f64>) -> MarkerSpec {
    let n = cells.len();
    let mean = cells.iter().fold([0.0, 0.0], |acc, c| [acc[0] + c.2[0] / n as f64, acc[1] + c.2[1] / n as f64]);
    let dist = |i: usize, j: usize| sheet_distance(cells[i].2, cells[j].2, circumference);
    let first = (0..n)
        .min_by(|&i, &j| sheet_distance(cells[i].2, mean, None).total_cmp(&sheet_distance(cells[j].2, mean, None)))
        .unwrap_or(0);
    let mut chosen = vec![first];
    while chosen.len() < count.min(n) {
        let next = (0..n)
            .filter(|i| !chosen.contains(i))
            .max_by(|&i, &j| {
                let di = chosen.iter().map(|&c| dist(i, c)).fold(f64::INFINITY, f64::min);
                let dj = chosen.iter().map(|&c| dist(j, c)).fold(f64::INFINITY, f64::min);
                di.total_cmp(&dj)
            })
            .unwrap_or(first);
        chosen.push(next);
    }
    let mut by_distance: Vec<usize> = chosen[1..].to_vec();
    by_distance.sort_by(|&i, &j| dist(first, i).total_cmp(&dist(first, j)));
    let name = |i: usize| [cells[i].0.clone(), cells[i].1.clone()];
    let frame = [
        name(first),
        name(by_distance.first().copied().unwrap_or(first)),
        name(by_distance.get(1).copied().unwrap_or(first)),
    ];
    MarkerSpec { cells: chosen.iter().map(|&i| name(i)).collect(), frame }
}

/// A prototype like the paper's: 12 + 12 strips on a warped grid, all leads at the bottom
/// edge, 92 circular cells (r = 4 mm), 21 marker cells, 250 × 140 mm, cylinder.
pub fn prototype_92() -> LayoutSpec {
    // Bottom strip k crosses the tops to its left: 2,3,3,4,5,7,9,11,12,12,12,12 = 92 cells.
    let grid = Grid {
        slots: "TTBTBBTBTBTTBTTBTTBTBBBB",
        slot_x0: 10.0,
        slot_dx: 10.0,
        y0: 20.0,
        dy: 10.0,
        x_end: 245.0,
        y_end: 135.0,
        radius: 4.0,
    };
    let (top, bottom) = grid_specs(&grid, 0, "", &|p| p);
    let cells = grid_cells(&top, &bottom);
    let markers = pick_markers(&cells, 21, Some(250.0));
    LayoutSpec {
        name: "prototype-92".into(),
        description: "Like the paper's prototype (Fig. 3c): 12 top + 12 bottom strips on a warped grid routing every \
                      lead to the bottom edge, 92 circular cells (r = 4 mm), 21 marker cells; 250 x 140 mm, glued into \
                      a cylinder of 250 mm circumference (forearm near the elbow or wrist)."
            .into(),
        topology: TopologySpec::Cylinder,
        outline: OutlineSpec { points: rect(0.0, 0.0, 250.0, 140.0) },
        top,
        bottom,
        markers,
    }
}

/// A biceps sensor: 300 × 250 mm, four identical 6 × 6 warped-grid sub-sensors read in
/// parallel (144 cells, r = 4.5 mm), connectors on the top and bottom edges, 30 marker cells.
pub fn biceps_144() -> LayoutSpec {
    let grid = Grid {
        slots: "TTTTTTBBBBBB",
        slot_x0: 9.0,
        slot_dx: 11.5,
        y0: 22.0,
        dy: 18.0,
        x_end: 145.0,
        y_end: 120.0,
        radius: 4.5,
    };
    let mut top = Vec::new();
    let mut bottom = Vec::new();
    for (group, (dx, upper)) in [(0.0, false), (150.0, false), (0.0, true), (150.0, true)].into_iter().enumerate() {
        let place = move |p: [f64; 2]| if upper { [p[0] + dx, 250.0 - p[1]] } else { [p[0] + dx, p[1]] };
        let (t, b) = grid_specs(&grid, group as u32, &format!("Q{}", group + 1), &place);
        top.extend(t);
        bottom.extend(b);
    }
    let cells = grid_cells(&top, &bottom);
    let markers = pick_markers(&cells, 30, None);
    LayoutSpec {
        name: "biceps-144".into(),
        description: "A biceps sensor: 300 x 250 mm, four identical 6 x 6 warped-grid sub-sensors (groups) read in \
                      parallel, 144 circular cells (r = 4.5 mm), connectors on the top and bottom edges, 30 marker \
                      cells; worn wrapped around the upper arm (r = 55 mm), which is its rest shape."
            .into(),
        topology: TopologySpec::Wrapped { radius_mm: 55.0 },
        outline: OutlineSpec { points: rect(0.0, 0.0, 300.0, 250.0) },
        top,
        bottom,
        markers,
    }
}

/// Every shipped layout with its file name under `config/sensors/`.
pub fn shipped() -> Vec<(&'static str, LayoutSpec)> {
    vec![("paper-3x2.toml", paper_3x2()), ("prototype-92.toml", prototype_92()), ("biceps-144.toml", biceps_144())]
}
