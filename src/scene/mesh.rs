use glam::Vec3;

/// A triangle mesh in its own object space, with per-triangle material ids.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    pub name: String,
    pub positions: Vec<Vec3>,
    /// Per-vertex shading normals; `None` = flat shading.
    pub normals: Option<Vec<Vec3>>,
    pub indices: Vec<[u32; 3]>,
    /// Index into `Scene::materials`, one per triangle.
    pub material_ids: Vec<u32>,
}

/// Which triangles are too degenerate to keep.
pub struct TriangleFilter;

impl TriangleFilter {
    /// A triangle is degenerate when |cross(e1, e2)| is zero, or below the rounding error of
    /// computing it in f32 (≈ 1e-7 · |e_max|²): its normal is then noise and its area pdf
    /// would be ∞ (below 1e-30 absolute, 1/area overflows f32). Such triangles are dropped at
    /// load and counted, never rendered.
    pub fn is_degenerate(v0: Vec3, v1: Vec3, v2: Vec3) -> bool {
        let (e1, e2, e3) = (v1 - v0, v2 - v0, v2 - v1);
        let cross = e1.cross(e2).length();
        let max_edge_sq = e1.length_squared().max(e2.length_squared()).max(e3.length_squared());
        !(cross > 1e-30) || !(cross > 1e-7 * max_edge_sq) || !cross.is_finite()
    }
}

impl Mesh {
    /// Removes degenerate triangles; returns how many were removed.
    pub fn drop_degenerate_triangles(&mut self) -> usize {
        let before = self.indices.len();
        let mut keep = Vec::with_capacity(before);
        for (tri, &mat) in self.indices.iter().zip(&self.material_ids) {
            let [a, b, c] = tri.map(|i| self.positions[i as usize]);
            if !TriangleFilter::is_degenerate(a, b, c) {
                keep.push((*tri, mat));
            }
        }
        self.indices = keep.iter().map(|k| k.0).collect();
        self.material_ids = keep.iter().map(|k| k.1).collect();
        before - self.indices.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degenerate_triangles_are_recognised() {
        let o = Vec3::ZERO;
        assert!(TriangleFilter::is_degenerate(o, o, Vec3::X));
        assert!(TriangleFilter::is_degenerate(o, Vec3::X, 2.0 * Vec3::X));
        assert!(TriangleFilter::is_degenerate(o, Vec3::X * 1e6, Vec3::new(1e6, 1e-9, 0.0)));
        assert!(!TriangleFilter::is_degenerate(o, Vec3::X, Vec3::Y));
        assert!(!TriangleFilter::is_degenerate(o, Vec3::X * 1e-3, Vec3::Y * 1e-3));
    }
}
