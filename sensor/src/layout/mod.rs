//! A validated layout: strips, cells, markers and topology.

pub mod geometry;
mod identity;
pub mod spec;

use geo::{Area, BooleanOps, MultiPolygon, Polygon};

use crate::error::LayoutError;
use geometry::{centroid, significant_parts, union_of};
use spec::{LayoutSpec, TopologySpec};

/// Overlaps smaller than this (mm²) are numerical noise, not cells.
const MIN_OVERLAP_MM2: f64 = 1e-3;

/// One of the two conductive layers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Layer {
    /// The top layer.
    Top,
    /// The bottom layer.
    Bottom,
}

/// The topology the sensor is worn in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Topology {
    /// A flat sheet.
    Flat,
    /// A tube whose seam joins x = `x_min` and x = `x_max`.
    Cylinder {
        /// The outline's minimum x.
        x_min: f64,
        /// The outline's maximum x.
        x_max: f64,
    },
    /// A flat sheet whose rest shape is rolled onto a cylinder of `radius` (mm), the
    /// outline's middle x (`x_mid`) at angle 0; its edges are not joined.
    Wrapped {
        /// The outline's middle x.
        x_mid: f64,
        /// The radius, mm.
        radius: f64,
    },
}

impl Topology {
    /// The circumference of the tube, if a cylinder.
    pub fn circumference(&self) -> Option<f64> {
        match *self {
            Topology::Flat | Topology::Wrapped { .. } => None,
            Topology::Cylinder { x_min, x_max } => Some(x_max - x_min),
        }
    }
}

/// One electrode strip.
#[derive(Clone, Debug)]
pub struct Strip {
    /// Its name.
    pub name: String,
    /// Its sub-sensor.
    pub group: u32,
    /// Its connector pad, if given.
    pub pad: Option<[f64; 2]>,
    /// The region it covers.
    pub region: MultiPolygon<f64>,
}

/// A sensor cell: the overlap of one top and one bottom strip.
#[derive(Clone, Debug)]
pub struct Cell {
    /// Index of its top strip.
    pub top: usize,
    /// Index of its bottom strip.
    pub bottom: usize,
    /// Its sub-sensor.
    pub group: u32,
    /// The overlap region.
    pub polygon: Polygon<f64>,
    /// Overlap area in mm².
    pub area_mm2: f64,
    /// Area centroid in the flat sensor plane, mm.
    pub centroid: [f64; 2],
}

/// A validated sensor layout.
#[derive(Clone, Debug)]
pub struct Layout {
    /// The layout's name.
    pub name: String,
    /// Its description.
    pub description: String,
    /// Flat or cylinder.
    pub topology: Topology,
    /// The outline ring (closed: last point = first).
    pub outline: Vec<[f64; 2]>,
    /// Top-layer strips.
    pub top: Vec<Strip>,
    /// Bottom-layer strips.
    pub bottom: Vec<Strip>,
    /// The cells, ordered by bottom strip then top strip (the paper's `C_1A, C_2A, C_1B, ...`).
    pub cells: Vec<Cell>,
    /// Indices (into `cells`) of the marker cells.
    pub markers: Vec<usize>,
    /// Indices (into `cells`) of the three frame markers.
    pub frame: [usize; 3],
    /// The specification it was built from.
    pub spec: LayoutSpec,
}

fn overlap_area(a: &MultiPolygon<f64>, b: &MultiPolygon<f64>) -> f64 {
    a.intersection(b).unsigned_area()
}

impl Layout {
    /// The three frame markers as indices into [`Layout::markers`] (validation guarantees
    /// that each is a marker cell).
    pub fn frame_marker_indices(&self) -> [usize; 3] {
        self.frame.map(|c| self.markers.iter().position(|&m| m == c).unwrap_or_default())
    }

    /// Parses and validates the layout TOML `text`, read from `file` (for error messages).
    pub fn from_toml(text: &str, file: &str) -> Result<Layout, LayoutError> {
        let spec: LayoutSpec = toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map_or((1, 1), |s| {
                let before = &text[..s.start.min(text.len())];
                (before.matches('\n').count() + 1, before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1)
            });
            LayoutError::Parse { file: file.to_string(), line, column, message: e.message().to_string() }
        })?;
        Layout::from_spec(spec, file)
    }

    /// Validates `spec` (named `file` in errors) and computes its cells.
    pub fn from_spec(spec: LayoutSpec, file: &str) -> Result<Layout, LayoutError> {
        let outline = validate_outline(&spec.outline.points, file)?;
        let top = build_strips(&spec.top, file)?;
        let bottom = build_strips(&spec.bottom, file)?;
        check_disjoint(&top, "top", file)?;
        check_disjoint(&bottom, "bottom", file)?;
        let cells = compute_cells(&top, &bottom, file)?;
        let find = |pair: &[String; 2]| -> Result<usize, LayoutError> {
            let t = top.iter().position(|s| s.name == pair[0]);
            let b = bottom.iter().position(|s| s.name == pair[1]);
            let (Some(t), Some(b)) = (t, b) else {
                return Err(LayoutError::Reference {
                    file: file.to_string(),
                    what: format!("marker cell [{}, {}] names an unknown strip", pair[0], pair[1]),
                });
            };
            cells.iter().position(|c| c.top == t && c.bottom == b).ok_or_else(|| LayoutError::Reference {
                file: file.to_string(),
                what: format!("marker cell [{}, {}] does not exist: those strips do not overlap", pair[0], pair[1]),
            })
        };
        let markers = spec.markers.cells.iter().map(find).collect::<Result<Vec<_>, _>>()?;
        let frame = [find(&spec.markers.frame[0])?, find(&spec.markers.frame[1])?, find(&spec.markers.frame[2])?];
        if frame[0] == frame[1] || frame[1] == frame[2] || frame[0] == frame[2] {
            return Err(LayoutError::Reference {
                file: file.to_string(),
                what: "the three frame markers must be three different cells".into(),
            });
        }
        if let Some(f) = frame.iter().find(|f| !markers.contains(f)) {
            let c = &cells[*f];
            return Err(LayoutError::Reference {
                file: file.to_string(),
                what: format!(
                    "frame marker [{}, {}] is not among the marker cells",
                    top[c.top].name, bottom[c.bottom].name
                ),
            });
        }
        let xs = outline.iter().map(|p| p[0]);
        let (x_min, x_max) = (xs.clone().fold(f64::INFINITY, f64::min), xs.fold(f64::NEG_INFINITY, f64::max));
        let topology = match spec.topology {
            TopologySpec::Flat => Topology::Flat,
            TopologySpec::Cylinder => Topology::Cylinder { x_min, x_max },
            TopologySpec::Wrapped { radius_mm } => {
                if !(radius_mm.is_finite() && radius_mm > 0.0) {
                    return Err(LayoutError::Topology {
                        file: file.to_string(),
                        detail: format!("radius_mm must be a positive number of mm, got {radius_mm}"),
                    });
                }
                if x_max - x_min > std::f64::consts::TAU * radius_mm {
                    return Err(LayoutError::Topology {
                        file: file.to_string(),
                        detail: format!(
                            "radius_mm: the {:.1} mm wide sheet wrapped at {radius_mm} mm overlaps itself (use kind = \"cylinder\" for a closed tube)",
                            x_max - x_min
                        ),
                    });
                }
                Topology::Wrapped { x_mid: 0.5 * (x_min + x_max), radius: radius_mm }
            }
        };
        Ok(Layout {
            name: spec.name.clone(),
            description: spec.description.clone(),
            topology,
            outline,
            top,
            bottom,
            cells,
            markers,
            frame,
            spec,
        })
    }

    /// Each cell's `[top, bottom]` strip indices, in cell order.
    pub fn cell_strips(&self) -> Vec<[usize; 2]> {
        self.cells.iter().map(|c| [c.top, c.bottom]).collect()
    }

    /// The sub-sensor groups, ascending.
    pub fn groups(&self) -> Vec<u32> {
        let mut g: Vec<u32> = self.top.iter().chain(&self.bottom).map(|s| s.group).collect();
        g.sort_unstable();
        g.dedup();
        g
    }

    /// A cell's human name, `TOP×BOTTOM`.
    pub fn cell_name(&self, cell: usize) -> String {
        let c = &self.cells[cell];
        format!("{}×{}", self.top[c.top].name, self.bottom[c.bottom].name)
    }
}

fn validate_outline(points: &[[f64; 2]], file: &str) -> Result<Vec<[f64; 2]>, LayoutError> {
    let err = |detail: String| LayoutError::Outline { file: file.to_string(), detail };
    let (Some(first), Some(last)) = (points.first(), points.last()) else {
        return Err(err("no points".into()));
    };
    if first != last {
        return Err(err(format!(
            "the outline is open: it ends at {last:?}, not at its first point {first:?}; repeat the first point to close it"
        )));
    }
    if points.len() < 4 {
        return Err(err(format!("a closed outline needs at least 3 distinct points, has {}", points.len() - 1)));
    }
    geometry::check_coordinates(points).map_err(err)?;
    let poly = Polygon::new(points.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>().into(), vec![]);
    if poly.unsigned_area() <= 0.0 {
        return Err(err("the outline encloses no area".into()));
    }
    Ok(points.to_vec())
}

fn build_strips(specs: &[spec::StripSpec], file: &str) -> Result<Vec<Strip>, LayoutError> {
    let mut strips: Vec<Strip> = Vec::with_capacity(specs.len());
    for s in specs {
        if strips.iter().any(|o| o.name == s.name) {
            return Err(LayoutError::Strip {
                file: file.into(),
                strip: s.name.clone(),
                detail: "duplicate name in its layer".into(),
            });
        }
        let region = union_of(&s.shapes).map_err(|detail| LayoutError::Strip {
            file: file.into(),
            strip: s.name.clone(),
            detail,
        })?;
        strips.push(Strip { name: s.name.clone(), group: s.group, pad: s.pad, region });
    }
    Ok(strips)
}

fn check_disjoint(strips: &[Strip], layer: &'static str, file: &str) -> Result<(), LayoutError> {
    for (i, a) in strips.iter().enumerate() {
        for b in &strips[i + 1..] {
            let area = overlap_area(&a.region, &b.region);
            if area > MIN_OVERLAP_MM2 {
                return Err(LayoutError::SameLayerOverlap {
                    file: file.into(),
                    layer,
                    a: a.name.clone(),
                    b: b.name.clone(),
                    area_mm2: area,
                });
            }
        }
    }
    Ok(())
}

fn compute_cells(top: &[Strip], bottom: &[Strip], file: &str) -> Result<Vec<Cell>, LayoutError> {
    let mut cells = Vec::new();
    for (bi, b) in bottom.iter().enumerate() {
        for (ti, t) in top.iter().enumerate() {
            if t.group != b.group {
                continue;
            }
            let overlap = t.region.intersection(&b.region);
            let mut parts = significant_parts(&overlap, MIN_OVERLAP_MM2);
            if parts.len() > 1 {
                return Err(LayoutError::MultipleCrossings {
                    file: file.into(),
                    top: t.name.clone(),
                    bottom: b.name.clone(),
                    count: parts.len(),
                });
            }
            if let Some(polygon) = parts.pop() {
                let area_mm2 = polygon.unsigned_area();
                let centroid = centroid(&MultiPolygon::new(vec![polygon.clone()]));
                cells.push(Cell { top: ti, bottom: bi, group: t.group, polygon, area_mm2, centroid });
            }
        }
    }
    Ok(cells)
}
