use glam::{Vec2, Vec3, Vec4};

/// A triangle mesh in its own object space, with per-triangle material ids.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    pub name: String,
    pub positions: Vec<Vec3>,
    /// Per-vertex shading normals; `None` = flat shading.
    pub normals: Option<Vec<Vec3>>,
    /// Per-vertex texture coordinates (glTF TEXCOORD_0, OBJ `vt`; v down the image, as glTF
    /// has it — OBJ's v is flipped at load); `None` = no texture can be applied.
    pub uvs: Option<Vec<Vec2>>,
    /// Per-vertex tangent frames for normal maps: xyz the tangent (along +u), w = ±1 the
    /// bitangent's sign (glTF TANGENT, or MikkTSpace at load); `None` = no normal map.
    pub tangents: Option<Vec<Vec4>>,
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

/// Meshes with at least this many triangles are put in Morton order at load
/// (`Mesh::sort_triangles_spatially`).
pub const SPATIAL_SORT_MIN_TRIANGLES: usize = 256;

/// 10 bits of `v` spread to every third bit (for a 30-bit Morton code).
fn spread_bits(v: u32) -> u32 {
    let mut x = v & 0x3ff;
    x = (x | x << 16) & 0x0300_00ff;
    x = (x | x << 8) & 0x0300_f00f;
    x = (x | x << 4) & 0x030c_30c3;
    x = (x | x << 2) & 0x0924_9249;
    x
}

impl Mesh {
    /// Reorders the triangles (with their materials) along a Z-order curve of their
    /// centroids over the mesh's bounds, ties in file order. The image does not change; the
    /// ray tracer does: lavapipe's BLAS builder follows the triangles' order, and 10k small
    /// triangles scattered in random order over a 12 m ceiling traced at 0.036 M rays/s, 2.2
    /// once sorted (in a grid order: 3.1; measured, 48², `bsdf`). Vertices stay where they are.
    pub fn sort_triangles_spatially(&mut self) {
        let (lo, hi) =
            self.positions.iter().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(l, h), p| (l.min(*p), h.max(*p)));
        let extent = (hi - lo).max(Vec3::splat(f32::MIN_POSITIVE));
        let key = |tri: &[u32; 3]| {
            let c = tri.iter().fold(Vec3::ZERO, |a, &i| a + self.positions[i as usize]) / 3.0;
            let q = ((c - lo) / extent * 1023.0).clamp(Vec3::ZERO, Vec3::splat(1023.0));
            spread_bits(q.x as u32) << 2 | spread_bits(q.y as u32) << 1 | spread_bits(q.z as u32)
        };
        let mut order: Vec<(u32, usize)> = self.indices.iter().enumerate().map(|(i, t)| (key(t), i)).collect();
        order.sort_by_key(|&(k, i)| (k, i));
        self.indices = order.iter().map(|&(_, i)| self.indices[i]).collect();
        self.material_ids = order.iter().map(|&(_, i)| self.material_ids[i]).collect();
    }

    /// Whether every triangle's material is single-sided (glTF doubleSided false): then the
    /// mesh's back faces are culled. A mesh mixing single- and double-sided materials stays
    /// two-sided (culling is per TLAS instance; the loader warns).
    pub fn is_single_sided(&self, materials: &[crate::materials::Material]) -> bool {
        !self.material_ids.is_empty() && self.material_ids.iter().all(|&m| !materials[m as usize].double_sided)
    }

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
    fn spatial_sort_keeps_every_triangle_with_its_material() {
        let positions: Vec<Vec3> = (0..30).map(|i| Vec3::new((i * 7 % 30) as f32, (i % 3) as f32, 0.0)).collect();
        let indices: Vec<[u32; 3]> = (0..10).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect();
        let material_ids: Vec<u32> = (0..10).collect();
        let mut m = Mesh {
            name: "m".into(),
            positions,
            normals: None,
            uvs: None,
            tangents: None,
            indices: indices.clone(),
            material_ids,
        };
        m.sort_triangles_spatially();
        let mut pairs: Vec<([u32; 3], u32)> = m.indices.iter().copied().zip(m.material_ids.iter().copied()).collect();
        pairs.sort();
        assert_eq!(pairs, indices.iter().copied().zip(0..10).collect::<Vec<_>>());
        assert_eq!(spread_bits(0b11), 0b1001);
    }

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
