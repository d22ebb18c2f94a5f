//! The sensor mesh: every cell a fan of triangles around its centroid, the rest of the sheet
//! a constrained Delaunay triangulation (spade) refined to quality bounds, and the rest shape
//! (flat, or the closed tube of a cylinder sensor).

use std::collections::HashMap;

use geo::{Contains, Coord, LineString, Point, Polygon};
use spade::handles::FixedVertexHandle;
use spade::{AngleLimit, ConstrainedDelaunayTriangulation, Point2, RefinementParameters, Triangulation};

use crate::{Layout, Topology};

/// Mesh quality bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshParams {
    /// Longest outline edge, and the size that bounds the refined triangles' area, mm.
    pub max_edge_mm: f64,
    /// Smallest interior angle the refinement aims for, degrees (outside the cells).
    pub min_angle_deg: f64,
}

impl Default for MeshParams {
    fn default() -> Self {
        MeshParams { max_edge_mm: 10.0, min_angle_deg: 25.0 }
    }
}

/// Why a mesh could not be built.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MeshError {
    /// spade refused a point (NaN or out of range).
    #[error("cannot triangulate point ({0}, {1})")]
    Insert(f64, f64),
    /// A cylinder's seam edges do not match vertex for vertex.
    #[error("cylinder seam: the outline point at y = {0} on one edge has no partner on the other edge")]
    Seam(f64),
}

/// A triangle mesh of the sensor sheet.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorMesh {
    /// Each vertex's position in the flat sensor plane, mm (seam vertices: the x_min copy).
    pub flat: Vec<[f64; 2]>,
    /// Each vertex's rest position in 3D, mm: `z = 0` flat, or on the cylinder.
    pub rest: Vec<[f64; 3]>,
    /// Triangles, counter-clockwise in the flat plane.
    pub triangles: Vec<[u32; 3]>,
    /// For each cell, its triangles (indices into `triangles`).
    pub cell_triangles: Vec<Vec<u32>>,
    /// For each cell, its fan-center vertex (the cell centroid).
    pub cell_center: Vec<u32>,
    /// The cylinder's circumference (flat-plane x period), if the sensor is a tube.
    pub circumference: Option<f64>,
}

fn ring_points(poly: &Polygon<f64>) -> Vec<[f64; 2]> {
    let mut pts: Vec<[f64; 2]> = poly.exterior().points().map(|p| [p.x(), p.y()]).collect();
    if pts.len() > 1 && pts.first() == pts.last() {
        pts.pop();
    }
    // Counter-clockwise.
    let signed: f64 = (0..pts.len())
        .map(|i| {
            let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum();
    if signed < 0.0 {
        pts.reverse();
    }
    simplify_ring(pts)
}

/// Drops ring points that are (numerically) duplicates or collinear with their neighbours:
/// boolean operations leave such points where traces meet a cell's rim, and kept constraint
/// edges through them would force slivers.
fn simplify_ring(mut pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    let mut changed = true;
    while changed && pts.len() > 3 {
        changed = false;
        let n = pts.len();
        for i in 0..n {
            let (a, b, c) = (pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]);
            let twice_area = ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs();
            let span = (c[0] - a[0]).hypot(c[1] - a[1]);
            // Boolean ops snap to a fixed-point grid, so "collinear" is within 0.1 µm here.
            let dup = (b[0] - a[0]).hypot(b[1] - a[1]) < 1e-3;
            if dup || twice_area < 1e-4 * span {
                pts.remove(i);
                changed = true;
                break;
            }
        }
    }
    pts
}

fn subdivide_ring(points: &[[f64; 2]], max_edge: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let n = (len / max_edge).ceil().max(1.0) as usize;
        for k in 0..n {
            let t = k as f64 / n as f64;
            out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
        }
    }
    out
}

/// Builds the mesh of `layout`.
pub fn build_mesh(layout: &Layout, params: MeshParams) -> Result<SensorMesh, MeshError> {
    let mut cdt: ConstrainedDelaunayTriangulation<Point2<f64>> = ConstrainedDelaunayTriangulation::new();
    let insert = |cdt: &mut ConstrainedDelaunayTriangulation<Point2<f64>>, p: [f64; 2]| {
        cdt.insert(Point2::new(p[0], p[1])).map_err(|_| MeshError::Insert(p[0], p[1]))
    };
    let outline = subdivide_ring(&layout.outline, params.max_edge_mm);
    let outline_handles = outline.iter().map(|&p| insert(&mut cdt, p)).collect::<Result<Vec<_>, _>>()?;
    for i in 0..outline_handles.len() {
        cdt.add_constraint(outline_handles[i], outline_handles[(i + 1) % outline_handles.len()]);
    }
    let mut cell_rings: Vec<Vec<FixedVertexHandle>> = Vec::new();
    for cell in &layout.cells {
        let ring = ring_points(&cell.polygon);
        let handles = ring.iter().map(|&p| insert(&mut cdt, p)).collect::<Result<Vec<_>, _>>()?;
        for i in 0..handles.len() {
            cdt.add_constraint(handles[i], handles[(i + 1) % handles.len()]);
        }
        cell_rings.push(handles);
    }
    let max_area = 3f64.sqrt() / 4.0 * params.max_edge_mm * params.max_edge_mm;
    cdt.refine(
        RefinementParameters::new()
            .keep_constraint_edges()
            .exclude_outer_faces(true)
            .with_angle_limit(AngleLimit::from_deg(params.min_angle_deg))
            .with_max_allowed_area(max_area)
            .with_max_additional_vertices(200_000),
    );

    let outline_poly = Polygon::new(
        LineString::from(layout.outline.iter().map(|p| Coord { x: p[0], y: p[1] }).collect::<Vec<_>>()),
        vec![],
    );
    // Sheet triangles: inside the outline and outside every cell.
    let mut sheet: Vec<[usize; 3]> = Vec::new();
    for face in cdt.inner_faces() {
        let vs = face.vertices();
        let c = vs.iter().fold([0.0, 0.0], |acc, v| [acc[0] + v.position().x / 3.0, acc[1] + v.position().y / 3.0]);
        let centroid = Point::new(c[0], c[1]);
        if !outline_poly.contains(&centroid) || layout.cells.iter().any(|cell| cell.polygon.contains(&centroid)) {
            continue;
        }
        sheet.push([vs[0].fix().index(), vs[1].fix().index(), vs[2].fix().index()]);
    }

    // Vertices: CDT vertices in index order as used, then one fan center per cell.
    let mut used = vec![false; cdt.num_vertices()];
    sheet.iter().flatten().for_each(|&v| used[v] = true);
    cell_rings.iter().flatten().for_each(|h| used[h.index()] = true);
    let mut index = vec![u32::MAX; used.len()];
    let mut flat: Vec<[f64; 2]> = Vec::new();
    for (i, v) in cdt.vertices().enumerate() {
        if used[i] {
            index[i] = flat.len() as u32;
            flat.push([v.position().x, v.position().y]);
        }
    }
    let mut triangles: Vec<[u32; 3]> = sheet.iter().map(|t| [index[t[0]], index[t[1]], index[t[2]]]).collect();
    let mut cell_triangles = Vec::with_capacity(layout.cells.len());
    let mut cell_center = Vec::with_capacity(layout.cells.len());
    for (cell, ring) in layout.cells.iter().zip(&cell_rings) {
        let center = flat.len() as u32;
        flat.push(cell.centroid);
        cell_center.push(center);
        let mut tris = Vec::with_capacity(ring.len());
        for i in 0..ring.len() {
            tris.push(triangles.len() as u32);
            triangles.push([center, index[ring[i].index()], index[ring[(i + 1) % ring.len()].index()]]);
        }
        cell_triangles.push(tris);
    }

    if let Topology::Cylinder { x_min, x_max } = layout.topology {
        merge_seam(&mut flat, &mut triangles, &mut cell_center, x_min, x_max)?;
    }
    let rest = flat.iter().map(|&p| rest_position(layout.topology, p)).collect();
    Ok(SensorMesh {
        flat,
        rest,
        triangles,
        cell_triangles,
        cell_center,
        circumference: layout.topology.circumference(),
    })
}

/// The rest position of a flat-plane point.
pub fn rest_position(topology: Topology, p: [f64; 2]) -> [f64; 3] {
    match topology {
        Topology::Flat => [p[0], p[1], 0.0],
        Topology::Wrapped { x_mid, radius } => {
            let theta = (p[0] - x_mid) / radius;
            [radius * theta.cos(), radius * theta.sin(), p[1]]
        }
        Topology::Cylinder { x_min, x_max } => {
            let circumference = x_max - x_min;
            let r = circumference / std::f64::consts::TAU;
            let theta = std::f64::consts::TAU * (p[0] - x_min) / circumference;
            [r * theta.cos(), r * theta.sin(), p[1]]
        }
    }
}

/// Identifies each vertex on x = x_max with its partner on x = x_min (same y), closing the tube.
fn merge_seam(
    flat: &mut Vec<[f64; 2]>,
    triangles: &mut [[u32; 3]],
    cell_center: &mut [u32],
    x_min: f64,
    x_max: f64,
) -> Result<(), MeshError> {
    let eps = 1e-9 * (x_max - x_min).max(1.0);
    let key = |y: f64| (y / eps).round() as i64;
    let left: HashMap<i64, u32> = flat
        .iter()
        .enumerate()
        .filter(|(_, p)| (p[0] - x_min).abs() < eps)
        .map(|(i, p)| (key(p[1]), i as u32))
        .collect();
    let mut remap: Vec<u32> = (0..flat.len() as u32).collect();
    for (i, p) in flat.iter().enumerate() {
        if (p[0] - x_max).abs() < eps {
            remap[i] = *left.get(&key(p[1])).ok_or(MeshError::Seam(p[1]))?;
        }
    }
    // Compact: drop the merged right-edge copies.
    let mut new_index = vec![u32::MAX; flat.len()];
    let mut kept = Vec::new();
    for i in 0..flat.len() {
        if remap[i] as usize == i {
            new_index[i] = kept.len() as u32;
            kept.push(flat[i]);
        }
    }
    let final_index = |v: u32| new_index[remap[v as usize] as usize];
    triangles.iter_mut().for_each(|t| t.iter_mut().for_each(|v| *v = final_index(*v)));
    cell_center.iter_mut().for_each(|v| *v = final_index(*v));
    *flat = kept;
    Ok(())
}

impl SensorMesh {
    /// A triangle's corners in the flat plane, unwrapped across a cylinder's seam.
    pub fn flat_triangle(&self, t: usize) -> [[f64; 2]; 3] {
        let mut p = self.triangles[t].map(|v| self.flat[v as usize]);
        if let Some(c) = self.circumference {
            let x0 = p[0][0];
            for q in &mut p[1..] {
                if q[0] - x0 > c / 2.0 {
                    q[0] -= c;
                } else if x0 - q[0] > c / 2.0 {
                    q[0] += c;
                }
            }
        }
        p
    }

    /// Each triangle's area in the flat plane, mm².
    pub fn flat_areas(&self) -> Vec<f64> {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.flat_triangle(t);
                0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs()
            })
            .collect()
    }

    /// Edges used by exactly one triangle (the mesh boundary), as vertex pairs.
    pub fn boundary_edges(&self) -> Vec<[u32; 2]> {
        let mut count: HashMap<[u32; 2], u32> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *count.entry([a.min(b), a.max(b)]).or_default() += 1;
            }
        }
        let mut edges: Vec<[u32; 2]> = count.into_iter().filter(|(_, n)| *n == 1).map(|(e, _)| e).collect();
        edges.sort_unstable();
        edges
    }

    /// The smallest interior angle of the sheet triangles (those outside the cell fans), degrees.
    pub fn sheet_min_angle_deg(&self) -> f64 {
        let in_cells: std::collections::HashSet<u32> = self.cell_triangles.iter().flatten().copied().collect();
        self.min_angle_over((0..self.triangles.len()).filter(|t| !in_cells.contains(&(*t as u32))))
    }

    /// The smallest interior angle over all triangles, degrees.
    pub fn min_angle_deg(&self) -> f64 {
        self.min_angle_over(0..self.triangles.len())
    }

    fn min_angle_over(&self, triangles: impl Iterator<Item = usize>) -> f64 {
        let angle = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
            let (u, v) = ([b[0] - a[0], b[1] - a[1]], [c[0] - a[0], c[1] - a[1]]);
            let cos = (u[0] * v[0] + u[1] * v[1]) / (u[0].hypot(u[1]) * v[0].hypot(v[1]));
            cos.clamp(-1.0, 1.0).acos().to_degrees()
        };
        triangles
            .map(|t| {
                let [a, b, c] = self.flat_triangle(t);
                angle(a, b, c).min(angle(b, c, a)).min(angle(c, a, b))
            })
            .fold(180.0, f64::min)
    }

    /// Each triangle's area in 3D for vertex positions `positions` (same order as `rest`), mm².
    pub fn areas_3d(&self, positions: &[[f64; 3]]) -> Vec<f64> {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| positions[v as usize]);
                let (u, w) = ([b[0] - a[0], b[1] - a[1], b[2] - a[2]], [c[0] - a[0], c[1] - a[1], c[2] - a[2]]);
                let n = [u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]];
                0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
            })
            .collect()
    }

    /// Each cell's capacitance ratio `C/C0` when the mesh is deformed to `positions`, from
    /// its triangles' rest and current areas (paper eq. 7).
    pub fn cell_capacitance_ratios(&self, positions: &[[f64; 3]]) -> Vec<f64> {
        self.cell_capacitance_ratios_from(&self.areas_3d(&self.rest), positions)
    }

    /// [`SensorMesh::cell_capacitance_ratios`] with the rest areas (`areas_3d(&self.rest)`)
    /// computed once by the caller, for callers that evaluate many shapes.
    pub fn cell_capacitance_ratios_from(&self, rest: &[f64], positions: &[[f64; 3]]) -> Vec<f64> {
        let now = self.areas_3d(positions);
        self.cell_triangles
            .iter()
            .map(|tris| {
                let r: Vec<f64> = tris.iter().map(|&t| rest[t as usize]).collect();
                let a: Vec<f64> = tris.iter().map(|&t| now[t as usize]).collect();
                crate::physics::capacitance_ratio_elements(&r, &a)
            })
            .collect()
    }
}
