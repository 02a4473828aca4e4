//! The software BVH of `--backend software` (shaders/lib/trace_software.glsl): a binary tree
//! over every instance's triangles in world space, built on the host by binned SAH, in the
//! layout the shader walks (`GpuBvhNode`: both children's boxes in the parent, so one visit
//! of a lane tests two boxes; leaves of at most `MAX_LEAF` triangles).
//!
//! Why a second acceleration structure at all: on a CPU device the driver's traversal is
//! shader code too, and lavapipe's is generic (instances, AABBs, f64 triangle tests, one node
//! per loop trip); one tree over world-space triangles with an f32 watertight test is less
//! work per ray. What it costs and gains is measured in docs/benchmarks.md ("A software
//! traversal"). The device's acceleration structures stay the reference: the hardware
//! backends never read this tree.
//!
//! [`TriangleBvh::closest_hit`] and [`intersect_triangle`] are the Rust twins of the shader's
//! traversal and triangle test, checked against a brute-force loop over every triangle.
use super::Scene;
use crate::gpu_types::{
    GpuBvhNode, GpuBvhTriangle, BVH_STACK_SIZE, BVH_TRIANGLE_ALPHA, BVH_TRIANGLE_CULL_BACK, BVH_TRIANGLE_MIRRORED,
};
use crate::materials::AlphaMode;
use glam::{Vec2, Vec3};

/// At most this many triangles in a leaf: the lanes of a subgroup test a leaf's triangles in
/// lock-step, so a long leaf costs every lane that reaches any leaf.
pub const MAX_LEAF: usize = 4;
/// SAH bins per axis.
const BINS: usize = 16;
/// The cost of visiting a node relative to one triangle test (a visit tests two boxes).
const TRAVERSAL_COST: f32 = 1.0;
/// No leaf deeper than this: the shader's stack holds one entry per level.
const MAX_DEPTH: u32 = BVH_STACK_SIZE - 1;

/// The tree (`nodes[0]` is the root) and the triangles its leaves index.
#[derive(Debug, Clone, Default)]
pub struct TriangleBvh {
    pub nodes: Vec<GpuBvhNode>,
    pub triangles: Vec<GpuBvhTriangle>,
    /// Levels below the root of the deepest leaf.
    pub depth: u32,
}

/// One child of a node as the parent stores it.
#[derive(Debug, Clone, Copy)]
struct Child {
    min: Vec3,
    max: Vec3,
    index: u32,
    /// 0: an interior node (`index`); otherwise a leaf of this many triangles from `index`.
    count: u32,
}

impl Child {
    /// No child: a point box at (f32::MAX, …), which no ray meets within `RAY_TMAX` (1e30),
    /// so the shader needs no test of its own for it (an inverted box would be met by
    /// every ray: its slabs come out as (−∞, ∞)).
    const EMPTY: Child = Child { min: Vec3::splat(f32::MAX), max: Vec3::splat(f32::MAX), index: 0, count: 0 };
}

fn node(left: Child, right: Child) -> GpuBvhNode {
    GpuBvhNode {
        left_min: left.min.into(),
        left_index: left.index,
        left_max: left.max.into(),
        left_count: left.count,
        right_min: right.min.into(),
        right_index: right.index,
        right_max: right.max.into(),
        right_count: right.count,
    }
}

struct Primitive {
    min: Vec3,
    max: Vec3,
    centroid: Vec3,
    triangle: GpuBvhTriangle,
}

/// Each triangle with its box and the box's centre (what the SAH bins).
fn primitives_of(triangles: Vec<GpuBvhTriangle>) -> Vec<Primitive> {
    triangles
        .into_iter()
        .map(|t| {
            let (a, b, c) = (Vec3::from(t.v0), Vec3::from(t.v1), Vec3::from(t.v2));
            let (min, max) = (a.min(b).min(c), a.max(b).max(c));
            Primitive { min, max, centroid: 0.5 * (min + max), triangle: t }
        })
        .collect()
}

#[derive(Clone, Copy)]
struct Bounds {
    min: Vec3,
    max: Vec3,
}

impl Bounds {
    const EMPTY: Bounds = Bounds { min: Vec3::splat(f32::INFINITY), max: Vec3::splat(f32::NEG_INFINITY) };
    fn grow(&mut self, min: Vec3, max: Vec3) {
        self.min = self.min.min(min);
        self.max = self.max.max(max);
    }
    /// Half the surface area (the SAH needs only ratios); 0 when empty.
    fn half_area(&self) -> f32 {
        let d = (self.max - self.min).max(Vec3::ZERO);
        d.x * d.y + d.y * d.z + d.z * d.x
    }
}

impl TriangleBvh {
    /// The tree over every triangle of every instance of `scene`, in world space.
    pub fn build(scene: &Scene) -> TriangleBvh {
        let mut triangles = Vec::new();
        for (instance, inst) in scene.instances.iter().enumerate() {
            let mesh = &scene.meshes[inst.mesh];
            let mut flags = 0;
            if mesh.is_single_sided(&scene.materials) {
                flags |= BVH_TRIANGLE_CULL_BACK;
            }
            if inst.transform.determinant() < 0.0 {
                flags |= BVH_TRIANGLE_MIRRORED;
            }
            // Through the transform in f64, rounded once (as `numeric::world_triangles`): the
            // world triangle is then within half an ulp of the exact one.
            let m = inst.transform.as_dmat4();
            let world: Vec<Vec3> = mesh.positions.iter().map(|&p| m.transform_point3(p.as_dvec3()).as_vec3()).collect();
            for (primitive, (tri, &material)) in mesh.indices.iter().zip(&mesh.material_ids).enumerate() {
                let alpha = scene.materials[material as usize].alpha_mode != AlphaMode::Opaque;
                triangles.push(GpuBvhTriangle {
                    v0: world[tri[0] as usize].into(),
                    v1: world[tri[1] as usize].into(),
                    v2: world[tri[2] as usize].into(),
                    flags: flags | if alpha { BVH_TRIANGLE_ALPHA } else { 0 },
                    instance: instance as u32,
                    primitive: primitive as u32,
                });
            }
        }
        Self::from_triangles(triangles)
    }

    /// The tree over `triangles` (their order is not kept: `triangles` of the result is
    /// the leaves' order).
    pub fn from_triangles(triangles: Vec<GpuBvhTriangle>) -> TriangleBvh {
        let mut primitives = primitives_of(triangles);
        let mut bvh = TriangleBvh::default();
        let root = if primitives.is_empty() { Child::EMPTY } else { bvh.subtree(&mut primitives, 0, 0) };
        if root.count != 0 || primitives.is_empty() {
            // The shader starts at node 0: a tree of one leaf (or none) still needs a node.
            bvh.nodes.push(node(root, Child::EMPTY));
        }
        bvh.triangles = primitives.into_iter().map(|p| p.triangle).collect();
        bvh
    }

    /// The subtree over `primitives` (which start at `first` in the final order), returned
    /// as its parent stores it; interior nodes are pushed depth-first, parent before children.
    fn subtree(&mut self, primitives: &mut [Primitive], first: usize, depth: u32) -> Child {
        self.depth = self.depth.max(depth);
        let mut bounds = Bounds::EMPTY;
        let mut centroids = Bounds::EMPTY;
        for p in primitives.iter() {
            bounds.grow(p.min, p.max);
            centroids.grow(p.centroid, p.centroid);
        }
        let n = primitives.len();
        let leaf = Child { min: bounds.min, max: bounds.max, index: first as u32, count: n as u32 };
        if n == 1 || depth >= MAX_DEPTH {
            return leaf;
        }
        // Halves by count once the SAH's splits could run out of depth (a split may peel off
        // a triangle at a time): from here the tree still ends in leaves of at most MAX_LEAF
        // triangles by MAX_DEPTH (ceil(log2 n) halvings), where the depth cap would otherwise
        // leave one long leaf that every lane of a subgroup reaching it waits through.
        let by_count = depth + (usize::BITS - n.leading_zeros()) >= MAX_DEPTH;
        let split = if by_count { None } else { best_split(primitives, &bounds, &centroids) };
        let mid = match split {
            Some((axis, position, cost)) if n > MAX_LEAF || cost < n as f32 => {
                let mid = partition(primitives, |p| p.centroid[axis] < position);
                // Bins of equal centroids cannot separate: halve by count instead.
                if mid == 0 || mid == n {
                    n / 2
                } else {
                    mid
                }
            }
            Some(_) => return leaf,
            // All centroids coincide: a leaf if it may be one, else halves by count.
            None if n <= MAX_LEAF => return leaf,
            None => n / 2,
        };
        let index = self.nodes.len() as u32;
        self.nodes.push(node(Child::EMPTY, Child::EMPTY));
        let (left, right) = primitives.split_at_mut(mid);
        let l = self.subtree(left, first, depth + 1);
        let r = self.subtree(right, first + mid, depth + 1);
        self.nodes[index as usize] = node(l, r);
        Child { min: bounds.min, max: bounds.max, index, count: 0 }
    }

    /// The closest hit along the ray within (0, tmax) — the twin of `bvh_trace` in
    /// shaders/lib/trace_software.glsl without its culling and alpha (every triangle
    /// counts): (index into `triangles`, t, barycentrics of v1 and v2).
    pub fn closest_hit(&self, origin: Vec3, direction: Vec3, tmax: f32) -> Option<(usize, f32, Vec2)> {
        let ray = WatertightRay::new(origin, direction);
        let inv = direction_inverse(direction);
        let mut best: Option<(usize, f32, Vec2)> = None;
        let mut t_best = tmax;
        let mut stack = Vec::with_capacity(BVH_STACK_SIZE as usize);
        let mut node_index = 0usize;
        loop {
            let n = &self.nodes[node_index];
            let children = [
                (n.left_min, n.left_max, n.left_index, n.left_count),
                (n.right_min, n.right_max, n.right_index, n.right_count),
            ];
            // Both boxes against the hit so far, then both leaves' triangles (as the shader).
            let near = children.map(|(min, max, _, _)| slab(origin, inv, min.into(), max.into(), t_best));
            let mut enter = [None, None];
            for (k, &(_, _, index, count)) in children.iter().enumerate() {
                let Some(t_near) = near[k] else { continue };
                if count == 0 {
                    enter[k] = Some((t_near, index as usize));
                    continue;
                }
                for i in index as usize..(index + count) as usize {
                    let t = &self.triangles[i];
                    if let Some((th, b)) = intersect_triangle(&ray, t.v0.into(), t.v1.into(), t.v2.into(), t_best) {
                        t_best = th;
                        best = Some((i, th, b));
                    }
                }
            }
            node_index = match enter {
                [Some((tl, l)), Some((tr, r))] => {
                    let (near, far) = if tl <= tr { (l, r) } else { (r, l) };
                    stack.push(far);
                    near
                }
                [Some((_, l)), None] => l,
                [None, Some((_, r))] => r,
                [None, None] => match stack.pop() {
                    Some(next) => next,
                    None => return best,
                },
            };
        }
    }
}

/// The best SAH split of `primitives`: (axis, centroid position, cost in triangle tests), or
/// `None` if their centroids all coincide.
fn best_split(primitives: &[Primitive], bounds: &Bounds, centroids: &Bounds) -> Option<(usize, f32, f32)> {
    let extent = centroids.max - centroids.min;
    let parent_area = bounds.half_area().max(f32::MIN_POSITIVE);
    let mut best: Option<(usize, f32, f32)> = None;
    for axis in 0..3 {
        if !(extent[axis] > 0.0) {
            continue;
        }
        let scale = BINS as f32 / extent[axis];
        let bin_of = |p: &Primitive| (((p.centroid[axis] - centroids.min[axis]) * scale) as usize).min(BINS - 1);
        let mut bins = [(Bounds::EMPTY, 0usize); BINS];
        for p in primitives {
            let b = &mut bins[bin_of(p)];
            b.0.grow(p.min, p.max);
            b.1 += 1;
        }
        // Sweep from the right for the right sides' areas and counts, then from the left.
        let mut right = [(0.0f32, 0usize); BINS];
        let mut acc = (Bounds::EMPTY, 0usize);
        for i in (1..BINS).rev() {
            acc.0.grow(bins[i].0.min, bins[i].0.max);
            acc.1 += bins[i].1;
            right[i] = (acc.0.half_area(), acc.1);
        }
        let mut left = (Bounds::EMPTY, 0usize);
        for i in 1..BINS {
            left.0.grow(bins[i - 1].0.min, bins[i - 1].0.max);
            left.1 += bins[i - 1].1;
            let (right_area, right_count) = right[i];
            if left.1 == 0 || right_count == 0 {
                continue;
            }
            let cost =
                TRAVERSAL_COST + (left.0.half_area() * left.1 as f32 + right_area * right_count as f32) / parent_area;
            if best.is_none_or(|b| cost < b.2) {
                best = Some((axis, centroids.min[axis] + i as f32 / scale, cost));
            }
        }
    }
    best
}

/// Moves the primitives for which `left` holds to the front; returns how many they are.
fn partition(primitives: &mut [Primitive], left: impl Fn(&Primitive) -> bool) -> usize {
    let mut mid = 0;
    for i in 0..primitives.len() {
        if left(&primitives[i]) {
            primitives.swap(i, mid);
            mid += 1;
        }
    }
    mid
}

/// 1/direction with zero components replaced by ±1e-30 first, so the slab test never
/// multiplies 0 by ∞ (twin of the shader's).
fn direction_inverse(d: Vec3) -> Vec3 {
    let safe = |x: f32| if x.abs() < 1e-30 { 1e-30f32.copysign(x) } else { x };
    Vec3::new(1.0 / safe(d.x), 1.0 / safe(d.y), 1.0 / safe(d.z))
}

/// Where the ray enters the box, if it meets it within [0, tmax]. The far distance is
/// widened by 2γ3 (pbrt-v4's conservative slab test), so rounding never loses a box a
/// triangle's hit lies in — the flat boxes of axis-aligned walls included.
fn slab(origin: Vec3, inv: Vec3, min: Vec3, max: Vec3, tmax: f32) -> Option<f32> {
    let t0 = (min - origin) * inv;
    let t1 = (max - origin) * inv;
    let near = t0.min(t1).max_element().max(0.0);
    let far = t0.max(t1).min_element() * (1.0 + 2.0 * super::numeric::gamma_bound(3.0));
    (near <= far && near <= tmax).then_some(near)
}

/// A ray prepared for the watertight test (Woop, Benthin and Wald 2013): which axis is
/// dominant (it becomes z) and the direction; the shear onto +z is computed by each precision.
pub struct WatertightRay {
    origin: Vec3,
    direction: Vec3,
    axes: [usize; 3],
}

impl WatertightRay {
    pub fn new(origin: Vec3, direction: Vec3) -> WatertightRay {
        let a = direction.abs();
        let kz = if a.x > a.y {
            if a.x > a.z {
                0
            } else {
                2
            }
        } else if a.y > a.z {
            1
        } else {
            2
        };
        let kx = (kz + 1) % 3;
        let ky = (kx + 1) % 3;
        WatertightRay { origin, direction, axes: [kx, ky, kz] }
    }
}

/// What the watertight test found: a hit, no hit, or (f32 only) a hit too near the origin for
/// its precision to tell from the surface the ray leaves.
enum Watertight {
    Hit(f32, Vec2),
    Miss,
    Undecided,
}

/// pbrt-v4's watertight test in one precision (`$t`: f32 or f64, `$gamma` its γ(n)), as
/// the shader's bvh_intersect_triangle / bvh_intersect_triangle_f64 compute it.
macro_rules! watertight_test {
    ($name:ident, $t:ty, $gamma:expr) => {
        fn $name(ray: &WatertightRay, v: [Vec3; 3], tmax: f32) -> Watertight {
            let [kx, ky, kz] = ray.axes;
            let d = [ray.direction[kx] as $t, ray.direction[ky] as $t, ray.direction[kz] as $t];
            let (sx, sy, sz) = (-d[0] / d[2], -d[1] / d[2], 1.0 / d[2]);
            let p = v.map(|v| {
                let q = [0, 1, 2].map(|i| v[i] as $t - ray.origin[i] as $t);
                let z = q[kz];
                [q[kx] + sx * z, q[ky] + sy * z, z]
            });
            let e0 = p[1][0] * p[2][1] - p[1][1] * p[2][0];
            let e1 = p[2][0] * p[0][1] - p[2][1] * p[0][0];
            let e2 = p[0][0] * p[1][1] - p[0][1] * p[1][0];
            if (e0 < 0.0 || e1 < 0.0 || e2 < 0.0) && (e0 > 0.0 || e1 > 0.0 || e2 > 0.0) {
                return Watertight::Miss;
            }
            let det = e0 + e1 + e2;
            if det == 0.0 {
                return Watertight::Miss;
            }
            let z = [sz * p[0][2], sz * p[1][2], sz * p[2][2]];
            let t_scaled = e0 * z[0] + e1 * z[1] + e2 * z[2];
            let tmax = tmax as $t;
            if det < 0.0 && (t_scaled >= 0.0 || t_scaled < tmax * det) {
                return Watertight::Miss;
            }
            if det > 0.0 && (t_scaled <= 0.0 || t_scaled > tmax * det) {
                return Watertight::Miss;
            }
            let inv_det = 1.0 / det;
            let t = t_scaled * inv_det;
            // pbrt-v4's bound on the rounding of t.
            let gamma = $gamma;
            let max3 = |a: $t, b: $t, c: $t| a.abs().max(b.abs()).max(c.abs());
            let max_z = max3(z[0], z[1], z[2]);
            let max_x = max3(p[0][0], p[1][0], p[2][0]);
            let max_y = max3(p[0][1], p[1][1], p[2][1]);
            let delta_z = gamma(3.0) * max_z;
            let delta_x = gamma(5.0) * (max_x + max_z);
            let delta_y = gamma(5.0) * (max_y + max_z);
            let delta_e = 2.0 * (gamma(2.0) * max_x * max_y + delta_y * max_x + delta_x * max_y);
            let max_e = max3(e0, e1, e2);
            let delta_t = 3.0 * (gamma(3.0) * max_e * max_z + delta_e * max_z + delta_z * max_e) * inv_det.abs();
            if t <= delta_t {
                return Watertight::Undecided;
            }
            Watertight::Hit(t as f32, Vec2::new((e1 * inv_det) as f32, (e2 * inv_det) as f32))
        }
    };
}

watertight_test!(watertight_f32, f32, super::numeric::gamma_bound);
watertight_test!(watertight_f64, f64, |n: f64| {
    let u = f64::EPSILON * 0.5;
    n * u / (1.0 - n * u)
});

/// The watertight ray–triangle test (pbrt-v4's; an edge value of exactly 0 counts as
/// inside, so a ray through an edge hits both triangles of it, which keeps the test
/// watertight): (t, barycentrics of v1 and v2) of a hit in (0, tmax). In f32; a hit within
/// pbrt's bound on t's rounding of the origin (the surface the ray leaves, or a true hit very
/// near it — the bound grows with the triangle's extent from the origin, so a camera 3e-4
/// above a ground of ±150 is within it) is decided again in f64, whose bound is 2^29 times
/// smaller. Twin of bvh_intersect_triangle in shaders/lib/trace_software.glsl.
pub fn intersect_triangle(ray: &WatertightRay, v0: Vec3, v1: Vec3, v2: Vec3, tmax: f32) -> Option<(f32, Vec2)> {
    let outcome = match watertight_f32(ray, [v0, v1, v2], tmax) {
        Watertight::Undecided => watertight_f64(ray, [v0, v1, v2], tmax),
        decided => decided,
    };
    match outcome {
        Watertight::Hit(t, b) => Some((t, b)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reproducible soup of `n` triangles: small ones scattered in a box, some long
    /// slivers, and a closed axis-aligned box around them (flat leaf boxes).
    fn soup(n: usize, seed: u64) -> Vec<GpuBvhTriangle> {
        let mut state = seed;
        let mut next = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 40) as f32) / (1u64 << 24) as f32
        };
        let mut v = || Vec3::new(next(), next(), next());
        let mut out = Vec::new();
        fn push(out: &mut Vec<GpuBvhTriangle>, a: Vec3, b: Vec3, c: Vec3, i: usize) {
            out.push(GpuBvhTriangle {
                v0: a.into(),
                v1: b.into(),
                v2: c.into(),
                flags: 0,
                instance: 0,
                primitive: i as u32,
            })
        }
        for i in 0..n {
            let c = v() * 10.0 - 5.0;
            let scale = if i % 7 == 0 { 4.0 } else { 0.5 };
            push(&mut out, c, c + (v() - 0.5) * scale, c + (v() - 0.5) * scale, i);
        }
        // The six faces of the cube [-6, 6]³, two triangles each.
        let k = 6.0;
        for axis in 0..3 {
            for side in [-k, k] {
                let corner = |u: f32, w: f32| {
                    let mut p = Vec3::ZERO;
                    p[axis] = side;
                    p[(axis + 1) % 3] = u;
                    p[(axis + 2) % 3] = w;
                    p
                };
                let i = n + out.len();
                push(&mut out, corner(-k, -k), corner(k, -k), corner(k, k), i);
                push(&mut out, corner(-k, -k), corner(k, k), corner(-k, k), i + 1);
            }
        }
        out
    }

    fn brute_force(tris: &[GpuBvhTriangle], o: Vec3, d: Vec3, tmax: f32) -> Option<(u32, f32)> {
        let ray = WatertightRay::new(o, d);
        let mut best: Option<(u32, f32)> = None;
        let mut t_best = tmax;
        for t in tris {
            if let Some((th, _)) = intersect_triangle(&ray, t.v0.into(), t.v1.into(), t.v2.into(), t_best) {
                t_best = th;
                best = Some((t.primitive, th));
            }
        }
        best
    }

    #[test]
    fn every_triangle_is_in_one_leaf_inside_its_box() {
        let bvh = TriangleBvh::from_triangles(soup(500, 3));
        let mut seen = vec![0u32; bvh.triangles.len()];
        for n in &bvh.nodes {
            for (min, max, index, count) in [
                (n.left_min, n.left_max, n.left_index, n.left_count),
                (n.right_min, n.right_max, n.right_index, n.right_count),
            ] {
                assert!(count as usize <= MAX_LEAF, "leaf of {count}");
                for i in index..index + count {
                    seen[i as usize] += 1;
                    let t = &bvh.triangles[i as usize];
                    for v in [t.v0, t.v1, t.v2] {
                        let v = Vec3::from(v);
                        assert!(v.cmpge(Vec3::from(min)).all() && v.cmple(Vec3::from(max)).all());
                    }
                }
            }
        }
        assert!(seen.iter().all(|&k| k == 1), "each triangle in exactly one leaf");
        assert!(bvh.depth < BVH_STACK_SIZE);
        // The SAH makes a tree much shallower than its leaf count allows in the worst case.
        assert!(bvh.depth <= 24, "depth {}", bvh.depth);
    }

    #[test]
    fn traversal_finds_the_brute_force_hit() {
        let tris = soup(400, 11);
        let bvh = TriangleBvh::from_triangles(tris.clone());
        let mut state = 99u64;
        let mut next = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 40) as f32) / (1u64 << 24) as f32
        };
        let (mut unbounded, mut hits) = (0, 0);
        for i in 0..4000 {
            let o = Vec3::new(next(), next(), next()) * 10.0 - 5.0;
            let mut d = Vec3::new(next(), next(), next()) * 2.0 - 1.0;
            // Axis-aligned rays too (zero direction components).
            if i % 5 == 0 {
                d = Vec3::ZERO;
                d[i % 3] = if next() < 0.5 { -1.0 } else { 1.0 };
            }
            let d = d.normalize();
            let tmax = if i % 3 == 0 { 2.0 } else { 1e30 };
            let expected = brute_force(&tris, o, d, tmax);
            let got = bvh.closest_hit(o, d, tmax).map(|(k, t, _)| (bvh.triangles[k].primitive, t));
            assert_eq!(got, expected, "ray {i}: {o} → {d}");
            if tmax > 1.0e29 {
                unbounded += 1;
                hits += usize::from(got.is_some());
            }
        }
        // Every ray without a bound starts inside the closed cube and must hit something.
        assert_eq!(hits, unbounded);
    }

    #[test]
    fn barycentrics_rebuild_the_hit_point() {
        let (a, b, c) = (Vec3::new(0.0, 0.0, 2.0), Vec3::new(1.0, 0.0, 2.0), Vec3::new(0.0, 1.0, 2.0));
        let o = Vec3::new(0.2, 0.3, 0.0);
        let (t, bary) = intersect_triangle(&WatertightRay::new(o, Vec3::Z), a, b, c, 1e30).expect("a hit");
        assert!((t - 2.0).abs() < 1e-6);
        let p = (1.0 - bary.x - bary.y) * a + bary.x * b + bary.y * c;
        assert!((p - Vec3::new(0.2, 0.3, 2.0)).length() < 1e-6, "{p}");
        // Beyond tmax, behind the origin, or beside the triangle: no hit.
        assert!(intersect_triangle(&WatertightRay::new(o, Vec3::Z), a, b, c, 1.9).is_none());
        assert!(intersect_triangle(&WatertightRay::new(o, -Vec3::Z), a, b, c, 1e30).is_none());
        assert!(intersect_triangle(&WatertightRay::new(Vec3::new(0.8, 0.8, 0.0), Vec3::Z), a, b, c, 1e30).is_none());
    }

    /// Rays through the shared edge of two triangles hit one of them: the test is watertight.
    #[test]
    fn no_ray_slips_between_two_triangles() {
        let (a, b, c, d) = (
            Vec3::new(-1.0, -1.0, 3.0),
            Vec3::new(1.0, -1.0, 3.0),
            Vec3::new(1.0, 1.0, 3.0),
            Vec3::new(-1.0, 1.0, 3.0),
        );
        let origin = Vec3::new(0.013, -0.021, -0.5);
        for k in 0..2000 {
            // Points along the diagonal a–c, the shared edge.
            let s = -0.99 + 1.98 * k as f32 / 1999.0;
            let target = Vec3::new(s, s, 3.0);
            let ray = WatertightRay::new(origin, (target - origin).normalize());
            let hit = intersect_triangle(&ray, a, b, c, 1e30).or_else(|| intersect_triangle(&ray, a, c, d, 1e30));
            assert!(hit.is_some(), "the ray towards {target} slipped through the edge");
        }
    }

    /// A rotated ground triangle of ±148 (a ground of ±2.3e5 at scale 6.4e-4, as
    /// tests/extremes.rs generated it) and rays near its centre vertex.
    fn huge_ground() -> [Vec3; 3] {
        let rotation = glam::Quat::from_xyzw(-0.0496, 0.4891, 0.7969, -0.3511).normalize();
        let offset = Vec3::new(1.68, -1.05, -1.89);
        let g = 148.0;
        [Vec3::ZERO, Vec3::new(g, 0.0, -g), Vec3::new(-g, 0.0, -g)].map(|v| rotation * v + offset)
    }

    /// A camera 3e-4 above the huge triangle: t lies within the f32 test's rounding bound
    /// (so f32 alone cannot tell it from the surface a ray leaves), and the f64 retest finds it.
    #[test]
    fn a_ray_just_above_a_huge_triangle_still_hits_it() {
        let v = huge_ground();
        let normal = (v[1] - v[0]).cross(v[2] - v[0]).normalize();
        let on_surface = v[0] * 0.9999 + v[1] * 0.00004 + v[2] * 0.00006;
        let height = 3.2e-4;
        let origin = on_surface + normal * height;
        let ray = WatertightRay::new(origin, -normal);
        assert!(matches!(watertight_f32(&ray, v, 1e30), Watertight::Undecided), "the case needs the f64 retest");
        let (t, _) = intersect_triangle(&ray, v[0], v[1], v[2], 1e30).expect("the ground is hit");
        assert!((t - height).abs() < 1e-3 * height, "t = {t}, expected {height}");
    }

    /// Rays leaving points of the huge triangle, their origins offset by the hit point's
    /// rounding bound (`hit_error_bound`, as the shaders offset them), never hit it again —
    /// the f64 retest must not turn the f32 test's doubt into a self-hit.
    #[test]
    fn rays_leaving_a_huge_triangle_do_not_hit_it_again() {
        let v = huge_ground();
        let normal = (v[1] - v[0]).cross(v[2] - v[0]).normalize();
        let mut state = 5u64;
        let mut next = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 40) as f32) / (1u64 << 24) as f32
        };
        for i in 0..20000 {
            // Points near the centre vertex and anywhere on the triangle.
            let (mut b1, mut b2) = (next(), next());
            if b1 + b2 > 1.0 {
                (b1, b2) = (1.0 - b1, 1.0 - b2);
            }
            if i % 2 == 0 {
                (b1, b2) = (b1 * 1e-4, b2 * 1e-4);
            }
            let b = [1.0 - b1 - b2, b1, b2];
            let p = v[0] * b[0] + v[1] * b[1] + v[2] * b[2];
            let error = super::super::numeric::hit_error_bound(b, v);
            let d = normal.abs().dot(Vec3::splat(error));
            let up = |x: f32, o: f32| {
                if o > 0.0 {
                    x.next_up()
                } else if o < 0.0 {
                    x.next_down()
                } else {
                    x
                }
            };
            let moved = p + normal * d;
            let offset = normal * d;
            let origin = Vec3::new(up(moved.x, offset.x), up(moved.y, offset.y), up(moved.z, offset.z));
            // A direction into the upper hemisphere, some of them grazing.
            let mut w = Vec3::new(next() * 2.0 - 1.0, next() * 2.0 - 1.0, next() * 2.0 - 1.0);
            w -= normal * w.dot(normal);
            let lift = if i % 3 == 0 { 1e-3 } else { next() };
            let w = (w.normalize_or(Vec3::X) + normal * lift).normalize();
            let ray = WatertightRay::new(origin, w);
            assert!(
                intersect_triangle(&ray, v[0], v[1], v[2], 1e30).is_none(),
                "ray {i} from {origin} hit its own surface"
            );
        }
    }

    #[test]
    fn small_trees_still_have_a_root_node() {
        let one = TriangleBvh::from_triangles(soup(0, 1)[..1].to_vec());
        assert_eq!(one.nodes.len(), 1);
        assert_eq!((one.nodes[0].left_count, one.nodes[0].right_count), (1, 0));
        let none = TriangleBvh::from_triangles(Vec::new());
        assert_eq!(none.nodes.len(), 1);
        assert!(none.closest_hit(Vec3::ZERO, Vec3::X, 1e30).is_none());
    }

    /// A tree whose SAH splits run out of depth (here: a subtree begun 12 levels above the
    /// stack's end, where 2 012 triangles need 9 halvings to reach leaves of 4) still ends
    /// in leaves of at most MAX_LEAF triangles within the stack's depth, and still finds the
    /// brute-force hits.
    #[test]
    fn a_tree_out_of_depth_still_ends_in_small_leaves() {
        let tris = soup(2000, 23);
        let mut primitives = primitives_of(tris.clone());
        let mut bvh = TriangleBvh::default();
        let root = bvh.subtree(&mut primitives, 0, MAX_DEPTH - 12);
        assert_eq!((root.index, root.count), (0, 0), "the root is node 0");
        bvh.triangles = primitives.into_iter().map(|p| p.triangle).collect();
        assert!(bvh.depth <= MAX_DEPTH, "depth {}", bvh.depth);
        for n in &bvh.nodes {
            for count in [n.left_count, n.right_count] {
                assert!(count as usize <= MAX_LEAF, "leaf of {count}");
            }
        }
        let mut state = 7u64;
        let mut next = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 40) as f32) / (1u64 << 24) as f32
        };
        for i in 0..500 {
            let o = Vec3::new(next(), next(), next()) * 10.0 - 5.0;
            let d = (Vec3::new(next(), next(), next()) * 2.0 - 1.0).normalize();
            let expected = brute_force(&tris, o, d, 1e30);
            let got = bvh.closest_hit(o, d, 1e30).map(|(k, t, _)| (bvh.triangles[k].primitive, t));
            assert_eq!(got, expected, "ray {i}");
        }
    }
}
