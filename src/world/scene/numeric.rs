//! f32 rounding bounds shared by the loaders, the light list and `neelab info`, and the
//! numeric extremes of a scene (docs/next-event-estimation.md, "Precision": what each limit is and what happens past
//! it). The shaders' twins are in `shaders/lib/hit.glsl` (`hit_error_bound`).
use super::Scene;
use glam::{DVec3, Vec3};

/// γ(n) = n·u / (1 − n·u), u = 2^-24: the bound on n successive f32 roundings (pbrt-v4).
pub fn gamma_bound(n: f32) -> f32 {
    let u = f32::EPSILON * 0.5;
    n * u / (1.0 - n * u)
}

/// How far `transform · p` computed in f32 (as the ray tracer applies instance transforms)
/// can be from its exact value, plus half an ulp for our own rounding of it: the largest
/// component of γ3 (|M| |p| + |t|) + u |M p| (pbrt-v4's transform error).
pub fn transform_error_bound(transform: &glam::Mat4, p: Vec3) -> f32 {
    let abs = glam::Mat3::from_cols(
        transform.x_axis.truncate().abs(),
        transform.y_axis.truncate().abs(),
        transform.z_axis.truncate().abs(),
    );
    let hw = gamma_bound(3.0) * (abs * p.abs() + transform.w_axis.truncate().abs());
    let ours = transform.transform_point3(p).abs() * (f32::EPSILON * 0.5);
    (hw + ours).max_element()
}

/// The bound on the rounding of the point b·(p0, p1, p2) that the hit shader rebuilds from a
/// triangle's vertices: γ7 × the largest axis of Σ|b_i||p_i| (pbrt-v4's per-term bound, taken
/// isotropic: `shaders/lib/hit.glsl` says why). Twin of `hit_error_bound` there.
pub fn hit_error_bound(b: [f32; 3], p: [Vec3; 3]) -> f32 {
    let s = p[0].abs() * b[0].abs() + p[1].abs() * b[1].abs() + p[2].abs() * b[2].abs();
    gamma_bound(7.0) * s.max_element()
}

/// The world-space triangles as the device sees them: vertices through the instance
/// transform in f64, rounded to f32 once, with the bound on their distance from what the
/// device intersects (`transform_error_bound`). A mirroring transform's triangles come with
/// their winding reversed, so the counter-clockwise side is still the front the shaders see
/// (they transform normals by the inverse transpose).
pub fn world_triangles(scene: &Scene) -> impl Iterator<Item = ([Vec3; 3], f32)> + '_ {
    scene.instances.iter().flat_map(move |inst| {
        let mesh = &scene.meshes[inst.mesh];
        let m = inst.transform.as_dmat4();
        let mirrored = m.determinant() < 0.0;
        mesh.indices.iter().map(move |tri| {
            let object = tri.map(|i| mesh.positions[i as usize]);
            let [a, b, c] = object.map(|p| m.transform_point3(p.as_dvec3()).as_vec3());
            let vertex_error = object.iter().map(|&p| transform_error_bound(&inst.transform, p)).fold(0.0, f32::max);
            (if mirrored { [a, c, b] } else { [a, b, c] }, vertex_error)
        })
    })
}

/// The largest triangle of a scene (by its longest edge) and how precisely f32 places its
/// surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LargestTriangle {
    pub vertices: [Vec3; 3],
    pub longest_edge: f32,
    /// The hit points' error bound at its centroid (`hit_error_bound`, plus the transform's):
    /// how far the device can place a hit there off the true surface, and about how far the
    /// hit shader keeps points from its edges. Near a vertex it is smaller, in the middle of
    /// a huge triangle it is γ7 × its coordinates.
    pub centroid_error: f32,
}

impl LargestTriangle {
    /// How far `p` is from this triangle's plane, if its foot lies over the triangle.
    pub fn distance_over(&self, p: Vec3) -> Option<f64> {
        let [a, b, c] = self.vertices.map(|v| v.as_dvec3());
        let n = (b - a).cross(c - a);
        let twice_area = n.length();
        if !(twice_area > 0.0) {
            return None;
        }
        let n = n / twice_area;
        let p = p.as_dvec3();
        let d = n.dot(p - a);
        let foot = p - n * d;
        let inside =
            [(c - b).cross(foot - b), (a - c).cross(foot - c), (b - a).cross(foot - a)].iter().all(|e| e.dot(n) >= 0.0);
        inside.then_some(d.abs())
    }
}

/// A scene's numeric extremes (`neelab info`): what decides whether f32 holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct Extremes {
    /// The diagonal of the bounds.
    pub extent: f32,
    /// The largest |coordinate| of any vertex (relative to the render origin).
    pub farthest_coordinate: f32,
    pub largest: Option<LargestTriangle>,
    /// The shortest longest-edge of any triangle (the smallest triangle's size).
    pub smallest_edge: f32,
}

impl Extremes {
    pub fn of(scene: &Scene) -> Extremes {
        let (lo, hi) = scene.bounds();
        let mut farthest = 0.0f32;
        let mut smallest = f32::INFINITY;
        let mut largest: Option<LargestTriangle> = None;
        for (v, vertex_error) in world_triangles(scene) {
            farthest = v.iter().fold(farthest, |m, p| m.max(p.abs().max_element()));
            let longest = (v[1] - v[0]).length().max((v[2] - v[1]).length()).max((v[0] - v[2]).length());
            smallest = smallest.min(longest);
            if largest.is_none_or(|l| longest > l.longest_edge) {
                let third = 1.0 / 3.0;
                let centroid_error = hit_error_bound([third; 3], v) + vertex_error;
                largest = Some(LargestTriangle { vertices: v, longest_edge: longest, centroid_error });
            }
        }
        Extremes {
            extent: (hi - lo).length(),
            farthest_coordinate: farthest,
            largest,
            smallest_edge: if smallest.is_finite() { smallest } else { 0.0 },
        }
    }

    /// The spacing of f32 values at the farthest coordinate: what the scene's coordinates are
    /// rounded to there.
    pub fn resolution_at_farthest(&self) -> f32 {
        ulp(self.farthest_coordinate)
    }
}

/// The distance from |x| to the next f32 above it.
pub fn ulp(x: f32) -> f32 {
    let x = x.abs();
    if !x.is_finite() {
        return f32::INFINITY;
    }
    f32::from_bits(x.to_bits() + 1) - x
}

/// Whether `p` (f64) is within `factor` × the bound of the triangle `t` of the triangle's
/// surface: used by `neelab info` to warn that a light sits closer to a huge triangle than that
/// triangle's precision allows for.
pub fn closer_than(t: &LargestTriangle, p: DVec3, factor: f64) -> Option<f64> {
    let d = t.distance_over(p.as_vec3())?;
    (d < factor * t.centroid_error as f64).then_some(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hit_bound_follows_the_terms() {
        let ground = [Vec3::ZERO, Vec3::new(1e9, 0.0, 1e9), Vec3::new(1e9, 0.0, -1e9)];
        // Near the small vertex: about γ7 × 1, not γ7 × 1e9.
        let near = hit_error_bound([1.0 - 2e-9, 1e-9, 1e-9], ground);
        assert!(near < 1e-5, "{near}");
        // In the middle: γ7 × about 1e9 / 2 (420 / 2 units).
        let middle = hit_error_bound([0.0, 0.5, 0.5], ground);
        assert!((middle / (gamma_bound(7.0) * 1e9) - 1.0).abs() < 1e-6, "{middle}");
        // A floor at y = 0 still gets a bound along y (isotropic).
        assert!(hit_error_bound([0.3, 0.3, 0.4], [Vec3::X, Vec3::Z, -Vec3::X]) > 0.0);
    }

    #[test]
    fn ulps() {
        assert_eq!(ulp(1.0), f32::EPSILON);
        assert_eq!(ulp(1e9), 64.0);
        assert_eq!(ulp(0.0), f32::from_bits(1));
    }
}
