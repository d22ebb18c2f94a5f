//! What the page needs once: the sensor's rest mesh, which cell each triangle belongs to,
//! the flat layout for the 2D view, the marker vertices and, in a replay, the timeline.

use serde::Serialize;
use stretchcap_sensor::SensorMesh;

/// The take's span, for a replay's timeline (host time, ns).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Timeline {
    /// First instant.
    pub start_ns: u64,
    /// Last instant.
    pub end_ns: u64,
}

/// The static scene, sent as JSON from `/api/scene`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Scene {
    /// The layout's name.
    pub name: String,
    /// `live` or `replay`.
    pub mode: String,
    /// Rest vertex positions, mm, flattened `x, y, z`.
    pub rest: Vec<f32>,
    /// Flat-plane vertex positions, mm, flattened `x, y`.
    pub flat: Vec<f32>,
    /// Triangles, flattened vertex indices.
    pub triangles: Vec<u32>,
    /// Each triangle's cell, or −1 between cells.
    pub triangle_cell: Vec<i32>,
    /// Number of cells.
    pub cells: usize,
    /// Marker vertices, in the model's order.
    pub markers: Vec<u32>,
    /// The replay's span, if a replay.
    pub timeline: Option<Timeline>,
}

impl Scene {
    /// The scene of `mesh` with `markers` (vertex indices).
    pub fn new(name: &str, mesh: &SensorMesh, markers: &[u32], timeline: Option<Timeline>) -> Scene {
        let mut triangle_cell = vec![-1i32; mesh.triangles.len()];
        for (c, tris) in mesh.cell_triangles.iter().enumerate() {
            for &t in tris {
                if let Some(slot) = triangle_cell.get_mut(t as usize) {
                    *slot = c as i32;
                }
            }
        }
        Scene {
            name: name.to_string(),
            mode: if timeline.is_some() { "replay".into() } else { "live".into() },
            rest: mesh.rest.iter().flat_map(|p| p.map(|x| x as f32)).collect(),
            flat: mesh.flat.iter().flat_map(|p| p.map(|x| x as f32)).collect(),
            triangles: mesh.triangles.iter().flatten().copied().collect(),
            triangle_cell,
            cells: mesh.cell_triangles.len(),
            markers: markers.to_vec(),
            timeline,
        }
    }
}
