//! Point and spot lights that lie in a surface (docs/next-event-estimation.md, "Shadow rays").
//!
//! A shadow ray to a point light ends at the light. When the light lies in a surface — a lamp
//! placed exactly on a floor, or within the floor's rounding of it — the device intersects
//! that surface at t ≈ t_max, and whether the hit counts is decided by rounding: about one
//! NEE sample in four was shadowed at random on a wall lit by a light on the floor (−5 % to
//! −10 % on the wall). How far the device's t can be off there grows with the surface's own
//! coordinates (measured on lavapipe: a floor of 10 units rotated off the axes needed a cut
//! of 64 ulps of t, one of 100 units 256), so no cut at the shadow ray's end can both clear
//! every such surface and keep a wall 1e-6 from the light in its shadow.
//!
//! So the light list moves such a light off the surface instead, once, at load. Every
//! triangle whose rounding slab holds the light — |distance to its plane| ≤ γ4·S + its
//! vertices' transform error, S being the per-term size max_axis Σ|b_i||p_i| at the light's
//! foot (or |light|, if larger), the same measure as the hit points' error bound — takes the
//! light to twice that distance on its front side (the side its normal faces, as the shaders
//! define it). Within the slab, which side of the plane rounding left the light on means
//! nothing: a lamp placed on a rotated floor lands above or below it at random, and it is a
//! lamp on the floor, lighting the room above. The light moves by about 5e-7 of the surface's
//! coordinates, less than the device can resolve there; the shadow ray's end is exact for it
//! again. A light in a box's corner is taken clear of all three walls. A light 1e-6 from a
//! unit wall is beyond the slab (2.4e-7 there) and stays where it is, in the wall's shadow on
//! the other side.
use crate::scene::numeric::{gamma_bound, world_triangles};
use crate::scene::Scene;
use glam::{DVec3, Vec3};

/// A light's position moved off the surfaces whose rounding slab held it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceContact {
    /// How many triangles' slabs held the light.
    pub triangles: usize,
    /// How far it moved (world units).
    pub moved: f64,
}

/// One triangle the light lies in (within rounding): a point of its plane, its unit front
/// normal and the distance the light must keep in front of it.
struct Contact {
    p0: DVec3,
    normal: DVec3,
    clearance: f64,
}

/// The contact of `y` with triangle `v` (f32 vertices, exact in f64), if `y` lies within
/// its rounding slab and over it.
fn contact(v: [Vec3; 3], vertex_error: f32, y: DVec3) -> Option<Contact> {
    let [p0, p1, p2] = v.map(|p| p.as_dvec3());
    let n = (p1 - p0).cross(p2 - p0);
    let twice_area = n.length();
    if !(twice_area > 0.0) {
        return None;
    }
    let normal = n / twice_area;
    let distance = normal.dot(y - p0);
    // Barycentrics of the foot of y (signed areas over the whole).
    let foot = y - normal * distance;
    let b = [(p2 - p1).cross(foot - p1), (p0 - p2).cross(foot - p2), (p1 - p0).cross(foot - p0)]
        .map(|c| c.dot(normal) / twice_area);
    let a = [p0.abs(), p1.abs(), p2.abs()];
    let per_term = a[0] * b[0].abs() + a[1] * b[1].abs() + a[2] * b[2].abs();
    let size = per_term.max_element().max(y.abs().max_element());
    let slab = gamma_bound(4.0) as f64 * size + vertex_error as f64;
    if distance.abs() > slab {
        return None;
    }
    // Over the triangle, edges included: b_i ≥ −slab / altitude_i (altitude = 2A / edge).
    let edges = [(p2 - p1).length(), (p0 - p2).length(), (p1 - p0).length()];
    let inside = (0..3).all(|i| b[i] >= -slab * edges[i] / twice_area);
    inside.then_some(Contact { p0, normal, clearance: 2.0 * slab })
}

/// Moves each position in `positions` off the surfaces it lies in (see the module doc);
/// returns what happened to each (`None`: it lay in none). Triangles are matched to lights
/// through the lights sorted by x, so the cost is one binary search per triangle plus the
/// lights inside its box.
pub fn move_off_surfaces(scene: &Scene, positions: &mut [Vec3]) -> Vec<Option<SurfaceContact>> {
    let mut contacts: Vec<Vec<Contact>> = (0..positions.len()).map(|_| Vec::new()).collect();
    if positions.is_empty() {
        return Vec::new();
    }
    let mut by_x: Vec<usize> = (0..positions.len()).collect();
    by_x.sort_by(|&a, &b| positions[a].x.total_cmp(&positions[b].x));
    let xs: Vec<f32> = by_x.iter().map(|&i| positions[i].x).collect();
    for (v, vertex_error) in world_triangles(scene) {
        let lo = v[0].min(v[1]).min(v[2]);
        let hi = v[0].max(v[1]).max(v[2]);
        // The slab is at most γ4 × the largest coordinate (of the box or the light) plus the
        // transform error: widen the box by that much (twice, for the light's own size).
        let reach = 2.0 * (gamma_bound(4.0) * lo.abs().max(hi.abs()).max_element() + vertex_error);
        let (lo, hi) = (lo - Vec3::splat(reach), hi + Vec3::splat(reach));
        let first = xs.partition_point(|&x| x < lo.x);
        for &i in by_x[first..].iter().take_while(|&&i| positions[i].x <= hi.x) {
            let y = positions[i];
            if y.y < lo.y || y.y > hi.y || y.z < lo.z || y.z > hi.z {
                continue;
            }
            if let Some(c) = contact(v, vertex_error, y.as_dvec3()) {
                contacts[i].push(c);
            }
        }
    }
    positions
        .iter_mut()
        .zip(&contacts)
        .map(|(position, found)| {
            if found.is_empty() {
                return None;
            }
            let start = position.as_dvec3();
            let mut y = start;
            // Each push clears one plane; a few rounds settle corners (pushes along
            // perpendicular walls do not undo each other; the rounds only matter for
            // surfaces meeting at other angles).
            for _ in 0..4 {
                for c in found {
                    let d = c.normal.dot(y - c.p0);
                    if d < c.clearance {
                        y += c.normal * (c.clearance - d);
                    }
                }
            }
            *position = y.as_vec3();
            Some(SurfaceContact { triangles: found.len(), moved: (position.as_dvec3() - start).length() })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri(v: [[f32; 3]; 3]) -> [Vec3; 3] {
        v.map(Vec3::from_array)
    }

    #[test]
    fn a_light_in_a_floor_is_a_contact_and_one_above_its_slab_is_not() {
        let floor = tri([[-1.0, 0.0, -1.0], [-1.0, 0.0, 1.0], [1.0, 0.0, 1.0]]);
        let at = |y: f64| contact(floor, 0.0, DVec3::new(-0.5, y, 0.2));
        let on = at(0.0).expect("exactly in the plane");
        assert!(on.normal.y > 0.99, "the floor faces up (counter-clockwise from above)");
        // The slab at unit coordinates: γ4 · 1 ≈ 2.4e-7.
        assert!(at(-2e-7).is_some() && at(2e-7).is_some(), "within the slab on either side");
        assert!(at(1e-6).is_none() && at(-1e-6).is_none(), "1e-6 from a unit floor is beyond its slab");
        assert!(contact(floor, 0.0, DVec3::new(0.9, 0.0, -0.5)).is_none(), "beside the triangle, not over it");
        // Its edge counts (the light on the quad's diagonal lies in both triangles).
        assert!(contact(floor, 0.0, DVec3::new(0.0, 0.0, 0.0)).is_some());
    }

    #[test]
    fn the_slab_follows_the_terms_not_the_largest_vertex() {
        // A ground of ±1e9 as a fan around the origin: at 1 m from the centre vertex the slab
        // is γ8 × about 1, not γ8 × 1e9.
        let ground = tri([[0.0, 0.0, 0.0], [1e9, 0.0, 1e9], [1e9, 0.0, -1e9]]);
        assert!(contact(ground, 0.0, DVec3::new(1.0, 1e-6, 0.0)).is_none());
        assert!(contact(ground, 0.0, DVec3::new(1.0, 1e-7, 0.0)).is_some());
        // At its middle, far from every vertex, the slab is γ4 × about 1e9.
        assert!(contact(ground, 0.0, DVec3::new(5e8, 100.0, 0.0)).is_some());
    }
}
