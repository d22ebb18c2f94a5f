//! Wavefront OBJ meshes: read into a [`TriMesh`] (for `mesh deform` handles), written from
//! vertices and triangles (sensor meshes, deformed meshes).
//!
//! Written here rather than with `tobj` because `tobj` renumbers vertices in the order faces
//! use them, and handle files name vertices by their place in the file.

use std::fmt::Write;

use stretchcap_deform::{DeformError, TriMesh};

/// An OBJ file that could not be read, naming the file and line.
#[derive(Debug, thiserror::Error)]
pub enum ObjError {
    /// A line that is not valid OBJ.
    #[error("{name}: line {line}: {what}")]
    Line {
        /// The file.
        name: String,
        /// Its 1-based line.
        line: usize,
        /// What is wrong.
        what: String,
    },
    /// Parsed, but not a valid triangle mesh.
    #[error("{name}: {source}")]
    Mesh {
        /// The file.
        name: String,
        /// Why.
        source: DeformError,
    },
}

/// Parses OBJ text: `v x y z` lines in file order (vertex `k` is the `k`-th `v`, from 0) and
/// `f` lines (`a`, `a/t`, `a//n`, `a/t/n`; negative indices count back from the last
/// vertex; polygons are split into a fan). Other lines are ignored. `name` names the text
/// in errors.
pub fn read_obj(text: &str, name: &str) -> Result<TriMesh, ObjError> {
    let bad = |line: usize, what: String| ObjError::Line { name: name.to_string(), line, what };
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
                    let i: i64 = first.parse().map_err(|_| bad(line, format!("{p:?} is not a vertex reference")))?;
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
    TriMesh::new(vertices, triangles).map_err(|source| ObjError::Mesh { name: name.to_string(), source })
}

/// OBJ text of `vertices` and `triangles` (1-based indices in the file), with `comment` as
/// its first line when given. Coordinates are written with `decimals` decimals, or in full
/// (the shortest text that reads back the same number) when `None`.
pub fn write_obj(
    vertices: &[[f64; 3]],
    triangles: &[[u32; 3]],
    comment: Option<&str>,
    decimals: Option<usize>,
) -> String {
    let mut s = String::with_capacity(vertices.len() * 40 + triangles.len() * 24);
    if let Some(c) = comment {
        let _ = writeln!(s, "# {c}");
    }
    for v in vertices {
        let _ = match decimals {
            Some(p) => writeln!(s, "v {:.p$} {:.p$} {:.p$}", v[0], v[1], v[2]),
            None => writeln!(s, "v {} {} {}", v[0], v[1], v[2]),
        };
    }
    for t in triangles {
        let _ = writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obj_round_trips_and_bad_lines_are_named() {
        let text = "# a quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1 4//1\n";
        let m = read_obj(text, "quad.obj").unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        let again = read_obj(&write_obj(&m.vertices, &m.triangles, Some("again"), Some(6)), "again").unwrap();
        assert_eq!(again, m);
        let neg = read_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n", "neg").unwrap();
        assert_eq!(neg.triangles, vec![[0, 1, 2]]);
        let e = read_obj("v 0 0 0\nv 1 0 0\nf 1 2 7\n", "bad.obj").unwrap_err().to_string();
        assert!(e.contains("bad.obj: line 3") && e.contains("vertex 7"), "{e}");
        let e = read_obj("v 0 zero 0\n", "c.obj").unwrap_err().to_string();
        assert!(e.contains("c.obj: line 1") && e.contains("\"zero\""), "{e}");
    }

    #[test]
    fn the_comment_and_one_based_faces_are_written() {
        let s =
            write_obj(&[[0.0, 0.0, 0.0], [1.5, 0.0, 0.0], [0.0, 1.0, 0.0]], &[[0, 1, 2]], Some("rest, mm"), Some(1));
        assert_eq!(s, "# rest, mm\nv 0.0 0.0 0.0\nv 1.5 0.0 0.0\nv 0.0 1.0 0.0\nf 1 2 3\n");
        let full = write_obj(&[[0.1, 1.0 / 3.0, 2.0]], &[], None, None);
        assert_eq!(full, format!("v 0.1 {} 2\n", 1.0 / 3.0));
    }
}
