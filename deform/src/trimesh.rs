//! A triangle mesh: the only input the deformations need.

use crate::DeformError;

/// Vertex positions and triangles (indices into the positions).
#[derive(Clone, Debug, PartialEq)]
pub struct TriMesh {
    /// Vertex positions.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles.
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// A mesh, checked: indices in range, no degenerate index triples, finite positions.
    pub fn new(vertices: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Result<TriMesh, DeformError> {
        if let Some(i) = vertices.iter().position(|v| v.iter().any(|c| !c.is_finite())) {
            return Err(DeformError::Mesh(format!("vertex {i} has a non-finite coordinate")));
        }
        for (t, tri) in triangles.iter().enumerate() {
            if let Some(&v) = tri.iter().find(|&&v| v as usize >= vertices.len()) {
                return Err(DeformError::Mesh(format!("triangle {t} uses vertex {v}; there are {}", vertices.len())));
            }
            if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
                return Err(DeformError::Mesh(format!("triangle {t} repeats a vertex: {tri:?}")));
            }
        }
        if triangles.is_empty() {
            return Err(DeformError::Mesh("no triangles".into()));
        }
        Ok(TriMesh { vertices, triangles })
    }

    /// The number of vertices.
    pub fn len(&self) -> usize {
        self.vertices.len()
    }

    /// Whether the mesh has no vertices.
    pub fn is_empty(&self) -> bool {
        self.vertices.is_empty()
    }

    /// Parses Wavefront OBJ text: `v x y z` lines in file order (vertex `k` is the `k`-th
    /// `v`, from 0) and `f` lines (`a`, `a/t`, `a//n`, `a/t/n`; negative indices count back
    /// from the last vertex; polygons are split into a fan). Other lines are ignored.
    /// `name` names the text in errors.
    ///
    /// Written here rather than with `tobj` because `tobj` renumbers vertices in the order
    /// faces use them, and handle files name vertices by their place in the file.
    pub fn from_obj(text: &str, name: &str) -> Result<TriMesh, DeformError> {
        let bad = |line: usize, what: String| DeformError::Mesh(format!("{name}: line {line}: {what}"));
        let mut vertices = Vec::new();
        let mut triangles = Vec::new();
        for (k, raw) in text.lines().enumerate() {
            let line = k + 1;
            let mut parts = raw.split_whitespace();
            match parts.next() {
                Some("v") => {
                    let c: Vec<f64> = parts
                        .take(3)
                        .map(|p| p.parse::<f64>().map_err(|_| bad(line, format!("{p:?} is not a coordinate"))))
                        .collect::<Result<_, _>>()?;
                    let [x, y, z] = c[..] else { return Err(bad(line, "a vertex needs x, y and z".into())) };
                    vertices.push([x, y, z]);
                }
                Some("f") => {
                    let mut ids = Vec::new();
                    for p in parts {
                        let first = p.split('/').next().unwrap_or("");
                        let i: i64 =
                            first.parse().map_err(|_| bad(line, format!("{p:?} is not a vertex reference")))?;
                        let n = vertices.len() as i64;
                        let idx = if i < 0 { n + i } else { i - 1 };
                        if !(0..n).contains(&idx) {
                            return Err(bad(line, format!("vertex {i} is not defined above (there are {n})")));
                        }
                        ids.push(idx as u32);
                    }
                    if ids.len() < 3 {
                        return Err(bad(line, "a face needs three vertices".into()));
                    }
                    for w in 1..ids.len() - 1 {
                        triangles.push([ids[0], ids[w], ids[w + 1]]);
                    }
                }
                _ => {}
            }
        }
        TriMesh::new(vertices, triangles).map_err(|e| DeformError::Mesh(format!("{name}: {e}")))
    }

    /// The mesh as Wavefront OBJ text (1-based indices).
    pub fn to_obj(&self) -> String {
        use std::fmt::Write;
        let mut s = String::with_capacity(self.vertices.len() * 40 + self.triangles.len() * 24);
        for v in &self.vertices {
            let _ = writeln!(s, "v {:.6} {:.6} {:.6}", v[0], v[1], v[2]);
        }
        for t in &self.triangles {
            let _ = writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
        }
        s
    }
}

/// `a − b`.
pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `a · b`.
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `a × b`.
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// `|a|`.
pub(crate) fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obj_round_trips_and_bad_lines_are_named() {
        let text = "# a quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1 4//1\n";
        let m = TriMesh::from_obj(text, "quad.obj").unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        let again = TriMesh::from_obj(&m.to_obj(), "again").unwrap();
        assert_eq!(again, m);
        let neg = TriMesh::from_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n", "neg").unwrap();
        assert_eq!(neg.triangles, vec![[0, 1, 2]]);
        let e = TriMesh::from_obj("v 0 0 0\nv 1 0 0\nf 1 2 7\n", "bad.obj").unwrap_err().to_string();
        assert!(e.contains("bad.obj: line 3") && e.contains("vertex 7"), "{e}");
        let e = TriMesh::from_obj("v 0 zero 0\n", "c.obj").unwrap_err().to_string();
        assert!(e.contains("c.obj: line 1") && e.contains("\"zero\""), "{e}");
    }
}
