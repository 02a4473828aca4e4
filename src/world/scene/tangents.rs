//! MikkTSpace tangent frames for normal-mapped meshes that come without tangents (glTF
//! requires exactly this when TANGENT is absent; OBJ never has tangents). The tangents are
//! per face corner; vertices whose corners get different tangents are split, the rest shared.
//!
//! MikkTSpace takes v to run up the image (OpenGL); glTF's (and so neelab's, OBJ's v being
//! flipped at load) runs down. Its sign w is therefore negated — as three.js does for glTF —
//! so that the bitangent cross(n, t)·w points up the image, the normal texture's +Y ("+Y is
//! up", glTF 2.0 §3.9.3), and a generated frame agrees with the TANGENT an exporter writes.
use super::Mesh;
use glam::{Vec2, Vec3, Vec4};
use std::collections::HashMap;

struct Corners<'a> {
    mesh: &'a Mesh,
    /// Per triangle, its geometric normal (for meshes without vertex normals).
    face_normals: Vec<Vec3>,
    tangents: Vec<Vec4>,
}

impl mikktspace::Geometry for Corners<'_> {
    fn num_faces(&self) -> usize {
        self.mesh.indices.len()
    }
    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }
    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.mesh.positions[self.mesh.indices[face][vert] as usize].to_array()
    }
    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        let i = self.mesh.indices[face][vert] as usize;
        match &self.mesh.normals {
            Some(n) if n[i] != Vec3::ZERO => n[i].to_array(),
            _ => self.face_normals[face].to_array(),
        }
    }
    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        let i = self.mesh.indices[face][vert] as usize;
        self.mesh.uvs.as_ref().map_or(Vec2::ZERO, |t| t[i]).to_array()
    }
    fn set_tangent_encoded(&mut self, tangent: [f32; 4], face: usize, vert: usize) {
        let [x, y, z, w] = tangent;
        self.tangents[face * 3 + vert] = Vec4::new(x, y, z, -w);
    }
}

/// Gives `mesh` MikkTSpace tangents (it needs texture coordinates). Returns false, leaving
/// the mesh alone, when it has none or the generator gives up.
pub fn generate(mesh: &mut Mesh) -> bool {
    if mesh.uvs.is_none() || mesh.indices.is_empty() {
        return false;
    }
    let face_normals = mesh
        .indices
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            (b - a).cross(c - a).normalize_or_zero()
        })
        .collect();
    let mut corners = Corners { mesh, face_normals, tangents: vec![Vec4::ZERO; mesh.indices.len() * 3] };
    if !mikktspace::generate_tangents(&mut corners) {
        return false;
    }
    let tangents = corners.tangents;
    // Weld: one vertex per (original vertex, tangent bits); new ones appended.
    let mut split: HashMap<(u32, [u32; 4]), u32> = HashMap::new();
    let mut out_tangents = vec![Vec4::ZERO; mesh.positions.len()];
    let mut claimed = vec![false; mesh.positions.len()];
    for (face, tri) in mesh.indices.iter_mut().enumerate() {
        for (vert, index) in tri.iter_mut().enumerate() {
            let t = tangents[face * 3 + vert];
            let t = if t.is_finite() { t } else { Vec4::ZERO };
            let key = (*index, t.to_array().map(f32::to_bits));
            if let Some(&v) = split.get(&key) {
                *index = v;
                continue;
            }
            let v = *index as usize;
            let target = if !claimed[v] {
                claimed[v] = true;
                out_tangents[v] = t;
                *index
            } else {
                mesh.positions.push(mesh.positions[v]);
                if let Some(n) = mesh.normals.as_mut() {
                    n.push(n[v]);
                }
                if let Some(uv) = mesh.uvs.as_mut() {
                    uv.push(uv[v]);
                }
                out_tangents.push(t);
                (mesh.positions.len() - 1) as u32
            };
            split.insert(key, target);
            *index = target;
        }
    }
    mesh.tangents = Some(out_tangents);
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A quad in the xy plane with u along +x and v growing along −y (glTF's v runs down the
    /// image): the tangent is +x everywhere, and the bitangent cross(n, t)·w must point up
    /// the image, +y, so w = +1.
    #[test]
    fn a_planar_quad_gets_its_uv_axes() {
        let mut mesh = Mesh {
            name: "quad".into(),
            positions: vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
                Vec3::new(0.0, 1.0, 0.0),
            ],
            normals: Some(vec![Vec3::Z; 4]),
            uvs: Some(vec![Vec2::new(0.0, 1.0), Vec2::new(1.0, 1.0), Vec2::new(1.0, 0.0), Vec2::new(0.0, 0.0)]),
            tangents: None,
            indices: vec![[0, 1, 2], [0, 2, 3]],
            material_ids: vec![0, 0],
        };
        assert!(generate(&mut mesh));
        let t = mesh.tangents.as_ref().unwrap();
        assert_eq!(mesh.positions.len(), 4, "one tangent per vertex: nothing split");
        for v in t {
            assert!((v.truncate() - Vec3::X).length() < 1e-5, "tangent {v}");
            // cross(n, t) = cross(z, x) = +y, up the image: w = +1.
            assert_eq!(v.w, 1.0);
        }
    }
}
