//! ASCII PLY meshes, written from vertices and triangles (for MeshLab, Blender, CloudCompare).

use std::fmt::Write;

/// ASCII PLY text of `vertices` (float x, y, z) and `triangles` (0-based), with `comment`.
pub fn write_ply(vertices: &[[f64; 3]], triangles: &[[u32; 3]], comment: &str) -> String {
    let mut s = format!(
        "ply\nformat ascii 1.0\ncomment {comment}\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        vertices.len(),
        triangles.len()
    );
    for v in vertices {
        let _ = writeln!(s, "{} {} {}", v[0], v[1], v[2]);
    }
    for t in triangles {
        let _ = writeln!(s, "3 {} {} {}", t[0], t[1], t[2]);
    }
    s
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_header_counts_what_follows() {
        let s = super::write_ply(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], &[[0, 1, 2]], "test");
        assert!(s.contains("element vertex 3\n") && s.contains("element face 1\n"));
        assert!(s.ends_with("end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"), "{s}");
    }
}
