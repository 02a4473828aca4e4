//! `--light-sampler tree`: a bounding volume hierarchy over the bounded lights (triangles,
//! point and spot lights), each node bounding its lights' positions, their emission
//! directions (a cone of normals `w`, `cos_theta_o`, plus the spread of emission around them,
//! `cos_theta_e`) and their power `phi` — PBRT-v4's `BVHLightSampler` after Conty Estevez &
//! Kulla 2018. Twin of `light_tree_*` in `shaders/lib/lights.glsl`.
//!
//! Sampling walks from the root: at an interior node the two children's importances at the
//! shading point (`LightBounds::importance`: power over a squared distance — `distance_squared`
//! — times the bounded cosines at the light and at the surface) give the probability of each
//! child. So that the pmf is exact — the probability with which the walk really picks a
//! light, not an approximation of it — each child probability is quantised to a multiple of
//! 2⁻²⁴ (a child with positive importance keeps at least 2⁻²⁴) and each level draws a fresh
//! 24-bit number compared against it; the pmf of a light is the product of the quantised probabilities on
//! its path, and `pmf()` computes it by walking the same path (the light's bit trail) with
//! the same arithmetic, so NEE and the MIS weight of a BSDF hit read the same number.
//! (PBRT-v4 remaps one uniform number from level to level instead; 24 bits run out after a
//! few levels of a 100k-light tree, and the real frequencies then drift from the pmf.)
//!
//! Infinite lights (environment, directional) are not in the tree: with K of them and a
//! non-empty tree, each is chosen with probability 1/(K+1) and the tree with 1/(K+1)
//! (PBRT-v4's rule), decided by the bounce's light-selection word.
use super::Light;
use crate::gpu_types::{GpuLightTreeNode, LIGHT_TREE_DISTANCE_FLOOR, LIGHT_TREE_LEAF, LIGHT_TREE_TWO_SIDED};
use glam::{Quat, Vec3};

/// Where the walk stops adding levels: deeper than this, nodes split at the median, so a
/// path never exceeds 64 levels (the bit trail is 64 bits) for up to 2³¹ lights.
const SAH_DEPTH_LIMIT: u32 = 32;
const BUCKETS: usize = 12;
/// 2²⁴: child probabilities are multiples of 1/ONE.
const ONE: u32 = 1 << 24;
/// The trail of a light that is not in the tree (pmf 0 there).
pub const NOT_IN_TREE: u64 = u64::MAX;

/// What a node knows about its lights (PBRT-v4's `LightBounds`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LightBounds {
    pub lo: Vec3,
    pub hi: Vec3,
    /// Axis of the cone of emission normals.
    pub w: Vec3,
    /// Total power (the same estimate as `--light-sampler power`).
    pub phi: f32,
    /// Cosine of the cone's half-angle θo.
    pub cos_theta_o: f32,
    /// Cosine of the spread θe of emission around any normal of the cone (π/2 for a surface).
    pub cos_theta_e: f32,
    pub two_sided: bool,
}

fn safe_sqrt(x: f32) -> f32 {
    x.max(0.0).sqrt()
}

/// cos(max(0, a − b)) from the cosines and sines of a and b.
fn cos_sub_clamped(sin_a: f32, cos_a: f32, sin_b: f32, cos_b: f32) -> f32 {
    if cos_a > cos_b {
        1.0
    } else {
        cos_a * cos_b + sin_a * sin_b
    }
}

/// sin(max(0, a − b)).
fn sin_sub_clamped(sin_a: f32, cos_a: f32, sin_b: f32, cos_b: f32) -> f32 {
    if cos_a > cos_b {
        0.0
    } else {
        sin_a * cos_b - cos_a * sin_b
    }
}

impl LightBounds {
    /// The bounds of one light, `None` for infinite lights (and lights without power).
    pub fn of(light: &Light, phi: f64) -> Option<LightBounds> {
        if !(phi > 0.0 && phi.is_finite()) {
            return None;
        }
        let phi = phi as f32;
        Some(match *light {
            Light::Triangle { v0, v1, v2, normal, .. } => LightBounds {
                lo: v0.min(v1).min(v2),
                hi: v0.max(v1).max(v2),
                w: normal,
                phi,
                cos_theta_o: 1.0,
                cos_theta_e: 0.0, // cos(π/2): a one-sided emitter lights its front hemisphere
                two_sided: false,
            },
            Light::Point { position, .. } => LightBounds {
                lo: position,
                hi: position,
                w: Vec3::Z,
                phi,
                cos_theta_o: -1.0,
                cos_theta_e: 0.0,
                two_sided: false,
            },
            Light::Spot { position, direction, cos_inner, cos_outer, .. } => {
                // Full power inside the inner cone, falling off to zero at the outer one.
                let theta_e = cos_outer.clamp(-1.0, 1.0).acos() - cos_inner.clamp(-1.0, 1.0).acos();
                LightBounds {
                    lo: position,
                    hi: position,
                    w: direction,
                    phi,
                    cos_theta_o: cos_inner,
                    cos_theta_e: theta_e.max(0.0).cos(),
                    two_sided: false,
                }
            }
            Light::Directional { .. } | Light::Environment => return None,
        })
    }

    /// The bounds of two nodes together.
    pub fn union(&self, b: &LightBounds) -> LightBounds {
        let (w, cos_theta_o) = cone_union((self.w, self.cos_theta_o), (b.w, b.cos_theta_o));
        LightBounds {
            lo: self.lo.min(b.lo),
            hi: self.hi.max(b.hi),
            w,
            phi: self.phi + b.phi,
            cos_theta_o,
            cos_theta_e: self.cos_theta_e.min(b.cos_theta_e),
            two_sided: self.two_sided || b.two_sided,
        }
    }

    /// An estimate, up to a constant, of what the node's lights can send to a surface at `p`
    /// with normal `n` (`n = 0`: a point in a medium); 0 only where none of them can light
    /// it. Twin of `light_tree_importance` (PBRT-v4's `LightBounds::Importance`, with a point
    /// at the node's centre given the whole cone rather than a NaN direction, and the
    /// distance term of `distance_squared`).
    pub fn importance(&self, p: Vec3, n: Vec3) -> f32 {
        let pc = 0.5 * (self.lo + self.hi);
        let to_p = p - pc;
        let dist = to_p.length();
        let radius2 = 0.25 * (self.hi - self.lo).length_squared();
        let d2 = distance_squared(dist, (p - p.clamp(self.lo, self.hi)).length(), radius2);
        // Direction from the node to p, and the angle it makes with the cone's axis.
        let (wi, mut cos_theta_w) = if dist > 0.0 { (to_p / dist, self.w.dot(to_p / dist)) } else { (Vec3::ZERO, 1.0) };
        if self.two_sided {
            cos_theta_w = cos_theta_w.abs();
        }
        let sin_theta_w = safe_sqrt(1.0 - cos_theta_w * cos_theta_w);
        // The directions in which the node's bounding sphere is seen from p.
        let cos_theta_b =
            if dist * dist < radius2 || dist == 0.0 { -1.0 } else { safe_sqrt(1.0 - radius2 / (dist * dist)) };
        let sin_theta_b = safe_sqrt(1.0 - cos_theta_b * cos_theta_b);
        // The smallest angle between the emission cone and a direction towards p.
        let sin_theta_o = safe_sqrt(1.0 - self.cos_theta_o * self.cos_theta_o);
        let cos_theta_x = cos_sub_clamped(sin_theta_w, cos_theta_w, sin_theta_o, self.cos_theta_o);
        let sin_theta_x = sin_sub_clamped(sin_theta_w, cos_theta_w, sin_theta_o, self.cos_theta_o);
        let cos_theta_p = cos_sub_clamped(sin_theta_x, cos_theta_x, sin_theta_b, cos_theta_b);
        if cos_theta_p <= self.cos_theta_e {
            return 0.0;
        }
        let mut importance = self.phi * cos_theta_p / d2;
        if n != Vec3::ZERO {
            // The surface's side: the angle between n and the direction to the node (−wi), less
            // the sphere's half-angle, clamped at 0; past 90° the bound is ≤ 0 and so is the
            // importance. PBRT-v4 takes |cos θ_i| (AbsDot), which also admits the lights below
            // the surface's plane, for its BSDFs that transmit. Here n is the geometric normal on
            // the side the path arrived, and nothing counts light from below it: NEE rejects a
            // light point below the plane (`estimate_direct`), a non-delta BSDF sample leaves
            // above it (a delta transmission needs no pmf: it is not MIS-weighted), and ReSTIR's
            // target is 0 there. So the one-sided bound is still conservative wherever a light
            // can contribute, and stops spending NEE samples on lights behind the surface: on
            // the floor and walls of the 10k rooms' middle room, the NEE variance factor
            // Σ share² / pmf of the unshadowed contributions (1 is the ideal) fell from a mean
            // of 7.41 to 3.15 (`examples/tree_variance.rs`; docs/next-event-estimation.md, "Light selection").
            let cos_theta_i = if dist > 0.0 { -wi.dot(n) } else { 1.0 };
            let sin_theta_i = safe_sqrt(1.0 - cos_theta_i * cos_theta_i);
            importance *= cos_sub_clamped(sin_theta_i, cos_theta_i, sin_theta_b, cos_theta_b);
        }
        importance.max(0.0)
    }

    /// PBRT-v4's cost of a node for the split search: power × the solid-angle measure of its
    /// directions × its surface area, stretched by how thin it is along `axis`.
    fn cost(&self, extent: Vec3, axis: usize) -> f64 {
        use std::f64::consts::PI;
        let cos_o = self.cos_theta_o as f64;
        let theta_o = cos_o.clamp(-1.0, 1.0).acos();
        let theta_e = (self.cos_theta_e as f64).clamp(-1.0, 1.0).acos();
        let theta_w = (theta_o + theta_e).min(PI);
        let sin_o = (1.0 - cos_o * cos_o).max(0.0).sqrt();
        let m_omega = 2.0 * PI * (1.0 - cos_o)
            + PI / 2.0 * (2.0 * theta_w * sin_o - (theta_o - 2.0 * theta_w).cos() - 2.0 * theta_o * sin_o + cos_o);
        let d = (self.hi - self.lo).as_dvec3();
        let area = 2.0 * (d.x * d.y + d.y * d.z + d.z * d.x);
        let kr = if extent[axis] > 0.0 { extent.max_element() as f64 / extent[axis] as f64 } else { 1.0 };
        self.phi as f64 * m_omega * kr * area.max(1e-30)
    }
}

/// The squared distance the importance divides the node's power by, from the distances of p
/// to the node's centre (`to_centre`) and to its box (`to_box`, 0 inside), and the squared
/// radius r² of the box's bounding sphere: the geometric mean of the two squared distances,
/// floored at `LIGHT_TREE_DISTANCE_FLOOR` × r² = (r/10)². Twin of the same lines in
/// `light_tree_importance`.
///
/// The node's lights lie between its box's nearest point and its far side, so the light p
/// receives from them lies between φ/(d_centre + r)² and φ/d_box². PBRT-v4 divides by
/// d_centre² floored at |diagonal|/2, which fails twice. (1) The centre's distance
/// underestimates a node that is wide and near: a wall point 2 cm below a ceiling of lamps is
/// metres from the centre of the room's cluster but centimetres from its nearest lamps, so a
/// smaller cluster farther away wins the walk, and BSDF rays then find the near, bright lamps
/// with MIS weights near 1 — the rare bright paths of the 10k rooms. (2) The floor compares a
/// squared distance with a length, so the walk's choices change with the scene's unit (a 4 m
/// room's cluster is floored at 1.7 m in metres, at 5 cm in millimetres). Here every term is
/// a squared length (the same choices at every scale: tested), and the geometric mean lies
/// between the nearest and the central distance; inside the box d_box = 0 and the floor keeps
/// the importance finite. Measured against PBRT-v4's term and other candidates in
/// docs/next-event-estimation.md, "Light selection": the NEE variance factor at the rooms' wall points under the lamps fell
/// from 11.8 to 2.90 (1 is the ideal), the tree's relMSE on the rooms by a third.
pub fn distance_squared(to_centre: f32, to_box: f32, radius2: f32) -> f32 {
    (to_box * to_centre).max(LIGHT_TREE_DISTANCE_FLOOR * radius2)
}

/// The smallest cone holding two cones (axis, cos half-angle): PBRT-v4's `Union`.
fn cone_union(a: (Vec3, f32), b: (Vec3, f32)) -> (Vec3, f32) {
    use std::f32::consts::PI;
    let theta_a = a.1.clamp(-1.0, 1.0).acos();
    let theta_b = b.1.clamp(-1.0, 1.0).acos();
    let theta_d = a.0.angle_between(b.0);
    if (theta_d + theta_b).min(PI) <= theta_a {
        return a;
    }
    if (theta_d + theta_a).min(PI) <= theta_b {
        return b;
    }
    let theta_o = 0.5 * (theta_a + theta_d + theta_b);
    if theta_o >= PI {
        return (Vec3::Z, -1.0);
    }
    let axis = a.0.cross(b.0);
    if axis.length_squared() == 0.0 {
        return (Vec3::Z, -1.0);
    }
    let w = Quat::from_axis_angle(axis.normalize(), theta_o - theta_a) * a.0;
    (w.normalize(), theta_o.cos())
}

/// The probability (a multiple of 2⁻²⁴) with which the walk takes the first of two children
/// with importances `i0`, `i1`: (ticks of 2²⁴ for child 0, total). Both zero: (0, 0), no
/// light. Twin of `light_tree_split`.
pub fn split_ticks(i0: f32, i1: f32) -> (u32, u32) {
    if !(i0 > 0.0) && !(i1 > 0.0) {
        return (0, 0);
    }
    if !(i1 > 0.0) {
        return (ONE, ONE);
    }
    if !(i0 > 0.0) {
        return (0, ONE);
    }
    // Both positive: each keeps at least one tick. Infinite importances (a point light at
    // the shading point) share evenly.
    let p0 = if i0.is_infinite() || i1.is_infinite() {
        if i0.is_infinite() && i1.is_infinite() {
            0.5
        } else if i0.is_infinite() {
            1.0
        } else {
            0.0
        }
    } else {
        i0 / (i0 + i1)
    };
    let t = (p0 * ONE as f32).round().clamp(1.0, (ONE - 1) as f32) as u32;
    (t, ONE)
}

/// How the lights' powers (f64) enter the tree's f32 nodes: φ·`factor`, raised to at least
/// `floor`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PowerScale {
    pub factor: f64,
    pub floor: f64,
}

/// Powers are computed in f64 and can exceed f32 (a point light of intensity 1e38 has power
/// 4π·1e38; an interior node sums its lights' powers): once a node's φ is infinite, its
/// importance is ∞ or ∞·0 = NaN, and a sibling's lights lose their share (under `tree`, a unit
/// light beside one of 1e38 lost 22 % of its light). Only ratios of importances matter, so the
/// powers are scaled, exactly, by the power of two that takes the brightest light's φ / ℓ² to
/// about 1 (ℓ the diagonal of the lights' box, so the importance φ·cos/d² of a light seen from
/// across the scene is about 1 too): every scene that fit f32 before gets bit-identical node
/// values up to that power of two, and so bit-identical pmfs; one that did not now fits. A light
/// dimmer than 2⁻⁶⁴ of the brightest is raised to that (its pmf stays positive, where f32 would
/// have rounded its φ, or its importance, to 0 and NEE would never have chosen it; being sampled
/// a little more than its power says costs nothing in bias). docs/next-event-estimation.md, "Precision".
pub fn power_scale(lights: &[Light], powers: &[f64]) -> PowerScale {
    let brightest = powers.iter().copied().filter(|p| p.is_finite() && *p > 0.0).fold(0.0f64, f64::max);
    if !(brightest > 0.0) {
        return PowerScale { factor: 1.0, floor: 0.0 };
    }
    let (mut lo, mut hi) = (glam::DVec3::INFINITY, glam::DVec3::NEG_INFINITY);
    for (light, &phi) in lights.iter().zip(powers) {
        if let Some(b) = LightBounds::of(light, if phi > 0.0 { 1.0 } else { 0.0 }) {
            lo = lo.min(b.lo.as_dvec3());
            hi = hi.max(b.hi.as_dvec3());
        }
    }
    let extent2 = if lo.x <= hi.x { (hi - lo).length_squared() } else { 0.0 };
    let per_area = if extent2 > 0.0 && extent2.is_finite() { brightest / extent2 } else { brightest };
    let factor = 2f64.powi(-(per_area.log2().round() as i32));
    PowerScale { factor, floor: brightest * factor * 2f64.powi(-64) }
}

/// The tree, flattened depth-first (a node's first child follows it), and each light's
/// bit trail (bit k = which child at depth k).
#[derive(Debug, Clone, PartialEq)]
pub struct LightTree {
    pub nodes: Vec<GpuLightTreeNode>,
    /// Per light of the light list: the trail to its leaf, or [`NOT_IN_TREE`].
    pub trails: Vec<u64>,
    /// Lights outside the tree (environment, directional), in light-list order.
    pub infinite: Vec<u32>,
}

struct Builder<'a> {
    bounds: &'a [LightBounds],
    nodes: Vec<GpuLightTreeNode>,
    trails: Vec<u64>,
}

fn node_of(b: &LightBounds, flags: u32, child_or_light: u32) -> GpuLightTreeNode {
    GpuLightTreeNode {
        bounds_min: b.lo.to_array(),
        phi: b.phi,
        bounds_max: b.hi.to_array(),
        cos_theta_o: b.cos_theta_o,
        w: b.w.to_array(),
        cos_theta_e: b.cos_theta_e,
        child_or_light,
        flags: flags | if b.two_sided { LIGHT_TREE_TWO_SIDED } else { 0 },
        // The numbers `LightBounds::importance` computes from the bounds, the same way.
        sin_theta_o: safe_sqrt(1.0 - b.cos_theta_o * b.cos_theta_o),
        radius2: 0.25 * (b.hi - b.lo).length_squared(),
    }
}

fn bounds_of_node(n: &GpuLightTreeNode) -> LightBounds {
    LightBounds {
        lo: Vec3::from_array(n.bounds_min),
        hi: Vec3::from_array(n.bounds_max),
        w: Vec3::from_array(n.w),
        phi: n.phi,
        cos_theta_o: n.cos_theta_o,
        cos_theta_e: n.cos_theta_e,
        two_sided: n.flags & LIGHT_TREE_TWO_SIDED != 0,
    }
}

impl Builder<'_> {
    /// Builds the subtree over `lights` (indices into the light list); returns its bounds.
    fn build(&mut self, lights: &mut [u32], depth: u32, trail: u64) -> LightBounds {
        if lights.len() == 1 {
            let b = self.bounds[lights[0] as usize];
            self.nodes.push(node_of(&b, LIGHT_TREE_LEAF, lights[0]));
            self.trails[lights[0] as usize] = trail;
            return b;
        }
        let all =
            lights.iter().skip(1).fold(self.bounds[lights[0] as usize], |a, &l| a.union(&self.bounds[l as usize]));
        let centroid = |l: u32| {
            let b = &self.bounds[l as usize];
            0.5 * (b.lo + b.hi)
        };
        let (mut clo, mut chi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
        for &l in lights.iter() {
            clo = clo.min(centroid(l));
            chi = chi.max(centroid(l));
        }
        let extent = all.hi - all.lo;
        let mut mid = lights.len() / 2;
        let mut split_found = false;
        if depth < SAH_DEPTH_LIMIT {
            // The bucketed split of lowest cost over the three axes.
            let mut best: Option<(f64, usize, usize)> = None;
            for axis in 0..3 {
                if chi[axis] <= clo[axis] {
                    continue;
                }
                let bucket = |l: u32| {
                    let t = (centroid(l)[axis] - clo[axis]) / (chi[axis] - clo[axis]);
                    ((t * BUCKETS as f32) as usize).min(BUCKETS - 1)
                };
                let mut buckets: [Option<LightBounds>; BUCKETS] = [None; BUCKETS];
                for &l in lights.iter() {
                    let b = &mut buckets[bucket(l)];
                    *b = Some(b.map_or(self.bounds[l as usize], |x| x.union(&self.bounds[l as usize])));
                }
                for split in 1..BUCKETS {
                    let side = |r: std::ops::Range<usize>| {
                        buckets[r]
                            .iter()
                            .flatten()
                            .fold(None, |a: Option<LightBounds>, b| Some(a.map_or(*b, |a| a.union(b))))
                    };
                    let (Some(left), Some(right)) = (side(0..split), side(split..BUCKETS)) else { continue };
                    let cost = left.cost(extent, axis) + right.cost(extent, axis);
                    if best.is_none_or(|(c, _, _)| cost < c) {
                        best = Some((cost, axis, split));
                    }
                }
            }
            if let Some((_, axis, split)) = best {
                let bucket = |l: u32| {
                    let t = (centroid(l)[axis] - clo[axis]) / (chi[axis] - clo[axis]);
                    ((t * BUCKETS as f32) as usize).min(BUCKETS - 1)
                };
                lights.sort_by_key(|&l| bucket(l) >= split);
                mid = lights.iter().position(|&l| bucket(l) >= split).unwrap_or(lights.len() / 2);
                split_found = mid > 0 && mid < lights.len();
            }
        }
        if !split_found {
            // Median along the widest centroid axis: a balanced split, whatever the lights.
            let axis = (chi - clo).max_position();
            lights.sort_by(|&a, &b| centroid(a)[axis].total_cmp(&centroid(b)[axis]));
            mid = lights.len() / 2;
        }
        let at = self.nodes.len();
        self.nodes.push(node_of(&all, 0, 0));
        let (left, right) = lights.split_at_mut(mid);
        self.build(left, depth + 1, trail);
        self.nodes[at].child_or_light = self.nodes.len() as u32;
        self.build(right, depth + 1, trail | 1u64 << depth);
        all
    }
}

impl LightTree {
    /// Builds the tree over the bounded lights of `lights` with their `powers` (f64, any
    /// finite size: `power_scale` takes them into f32's range first).
    pub fn build(lights: &[Light], powers: &[f64]) -> LightTree {
        Self::build_scaled(lights, powers, power_scale(lights, powers))
    }

    /// `build` with the powers scaled by `scale` (tests plant an unscaled one).
    pub fn build_scaled(lights: &[Light], powers: &[f64], scale: PowerScale) -> LightTree {
        let mut infinite = Vec::new();
        let mut bounded = Vec::new();
        let mut bounds = Vec::with_capacity(lights.len());
        for (i, (light, &phi)) in lights.iter().zip(powers).enumerate() {
            let phi = if phi > 0.0 && phi.is_finite() { (phi * scale.factor).max(scale.floor) } else { phi };
            match LightBounds::of(light, phi) {
                Some(b) => {
                    bounded.push(i as u32);
                    bounds.push(b);
                }
                None => {
                    if matches!(light, Light::Directional { .. } | Light::Environment) {
                        infinite.push(i as u32);
                    }
                    bounds.push(LightBounds {
                        lo: Vec3::ZERO,
                        hi: Vec3::ZERO,
                        w: Vec3::Z,
                        phi: 0.0,
                        cos_theta_o: 1.0,
                        cos_theta_e: 1.0,
                        two_sided: false,
                    });
                }
            }
        }
        // The shaders find the infinite lights as the tail of the light list.
        debug_assert!(infinite.iter().enumerate().all(|(k, &i)| i as usize == lights.len() - infinite.len() + k));
        let mut builder = Builder { bounds: &bounds, nodes: Vec::new(), trails: vec![NOT_IN_TREE; lights.len()] };
        if !bounded.is_empty() {
            builder.build(&mut bounded, 0, 0);
        }
        LightTree { nodes: builder.nodes, trails: builder.trails, infinite }
    }

    /// The probability of choosing the tree rather than an infinite light, and of each
    /// infinite light (PBRT-v4: all K + 1 alike), in 2⁻²⁴ ticks: (tree ticks, per infinite).
    fn tree_ticks(&self) -> (u32, u32) {
        let k = self.infinite.len() as u32;
        match (self.nodes.is_empty(), k) {
            (true, 0) => (0, 0),
            (true, _) => (0, ONE / k),
            (false, 0) => (ONE, 0),
            // ⌊2²⁴/(K+1)⌋ each for the infinite lights, the rest for the tree.
            (false, _) => (ONE - k * (ONE / (k + 1)), ONE / (k + 1)),
        }
    }

    /// The pmf of infinite light k (of the list's tail): the last also takes the ticks the
    /// ⌊·⌋ left over.
    fn infinite_pmf(&self, k: usize) -> f32 {
        let (tree, per_infinite) = self.tree_ticks();
        let ticks = if k + 1 == self.infinite.len() { ONE - tree - k as u32 * per_infinite } else { per_infinite };
        ticks as f32 / ONE as f32
    }

    /// The walk from the root that both `sample` and `pmf` take: at depth d, `go_second(d, t0)`
    /// says which child to enter (t0 = the first child's ticks). (leaf's light, pmf), or `None`
    /// at a dead end. One loop, so the two products are the same arithmetic by construction.
    fn walk(&self, p: Vec3, n: Vec3, mut go_second: impl FnMut(u32, u32) -> bool) -> Option<(usize, f32)> {
        let (tree, _) = self.tree_ticks();
        let mut pmf = tree as f32 / ONE as f32;
        let mut at = 0usize;
        for depth in 0.. {
            let node = &self.nodes[at];
            if node.flags & LIGHT_TREE_LEAF != 0 {
                // A tree of one light: it must still be able to light p.
                if at == 0 && !(bounds_of_node(node).importance(p, n) > 0.0) {
                    return None;
                }
                return Some((node.child_or_light as usize, pmf));
            }
            let (c0, c1) = (at + 1, node.child_or_light as usize);
            let (t0, total) = split_ticks(
                bounds_of_node(&self.nodes[c0]).importance(p, n),
                bounds_of_node(&self.nodes[c1]).importance(p, n),
            );
            if total == 0 {
                return None;
            }
            if go_second(depth, t0) {
                pmf *= (ONE - t0) as f32 / ONE as f32;
                at = c1;
            } else {
                pmf *= t0 as f32 / ONE as f32;
                at = c0;
            }
        }
        unreachable!("a walk ends at a leaf or a dead end")
    }

    /// Chooses a light at shading point `p` with normal `n`: `x` is the bounce's
    /// light-selection word (tree or infinite light), `next` gives one fresh 32-bit word per
    /// tree level. (index, pmf), or `None` where no light can contribute.
    pub fn sample(&self, p: Vec3, n: Vec3, x: u32, mut next: impl FnMut() -> u32) -> Option<(usize, f32)> {
        let (tree, per_infinite) = self.tree_ticks();
        let u = x >> 8;
        if u >= tree {
            let k = ((u - tree) / per_infinite.max(1)).min(self.infinite.len().saturating_sub(1) as u32) as usize;
            return self.infinite.get(k).map(|&i| (i as usize, self.infinite_pmf(k)));
        }
        self.walk(p, n, |_, t0| next() >> 8 >= t0)
    }

    /// The probability that `sample` at (p, n) chooses light `index`: the same walk, along
    /// the light's trail. Twin of `light_tree_pmf`.
    pub fn pmf(&self, p: Vec3, n: Vec3, index: usize) -> f32 {
        if let Some(k) = self.infinite.iter().position(|&i| i as usize == index) {
            return self.infinite_pmf(k);
        }
        let Some(&trail) = self.trails.get(index) else { return 0.0 };
        if trail == NOT_IN_TREE {
            return 0.0;
        }
        self.walk(p, n, |depth, _| trail >> depth & 1 == 1).map_or(0.0, |(_, pmf)| pmf)
    }

    /// The probability that `sample` at (p, n) chooses no light: the walk reached a node
    /// whose two children both bound zero importance (the node's own, looser, bounds did
    /// not), so none of its lights can reach p. Σ pmf over the lights is 1 minus this.
    pub fn dead_end_probability(&self, p: Vec3, n: Vec3) -> f64 {
        let (tree, _) = self.tree_ticks();
        if self.nodes.is_empty() || tree == 0 {
            return 0.0;
        }
        let mut dead = 0.0f64;
        let mut stack = vec![(0usize, tree as f64 / ONE as f64)];
        while let Some((at, prob)) = stack.pop() {
            let node = &self.nodes[at];
            if node.flags & LIGHT_TREE_LEAF != 0 {
                if at == 0 && !(bounds_of_node(node).importance(p, n) > 0.0) {
                    dead += prob;
                }
                continue;
            }
            let (c0, c1) = (at + 1, node.child_or_light as usize);
            let (t0, total) = split_ticks(
                bounds_of_node(&self.nodes[c0]).importance(p, n),
                bounds_of_node(&self.nodes[c1]).importance(p, n),
            );
            if total == 0 {
                dead += prob;
                continue;
            }
            stack.push((c0, prob * t0 as f64 / ONE as f64));
            stack.push((c1, prob * (ONE - t0) as f64 / ONE as f64));
        }
        dead
    }

    /// The deepest leaf (levels below the root).
    pub fn depth(&self) -> u32 {
        fn walk(nodes: &[GpuLightTreeNode], at: usize) -> u32 {
            if nodes[at].flags & LIGHT_TREE_LEAF != 0 {
                0
            } else {
                1 + walk(nodes, at + 1).max(walk(nodes, nodes[at].child_or_light as usize))
            }
        }
        if self.nodes.is_empty() {
            0
        } else {
            walk(&self.nodes, 0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::chi2_from_bins;
    use crate::sampling::rng::Rng;

    /// `n` random triangle lights in a 10-unit box, powers over six decades, plus a point
    /// light, a spot light, a directional light and the environment.
    fn many_lights(n: usize, seed: u32) -> (Vec<Light>, Vec<f64>) {
        let mut rng = Rng::new(seed, 1, 2);
        let mut r = move || rng.next_f32();
        let mut lights = Vec::new();
        let mut powers = Vec::new();
        for _ in 0..n {
            let c = Vec3::new(r(), r(), r()) * 10.0 - 5.0;
            let v1 = c + Vec3::new(r(), r(), r()) * 0.4 - 0.2;
            let v2 = c + Vec3::new(r(), r(), r()) * 0.4 - 0.2;
            let normal = (v1 - c).cross(v2 - c).normalize();
            let area = 0.5 * (v1 - c).cross(v2 - c).length();
            let radiance = 10f32.powf(6.0 * r() - 3.0);
            powers.push((area * radiance * std::f32::consts::PI) as f64);
            lights.push(Light::Triangle {
                v0: c,
                v1,
                v2,
                normal,
                area,
                emission: Vec3::splat(radiance),
                instance: 0,
                primitive: 0,
                vertex_error: 0.0,
            });
        }
        lights.push(Light::Point { position: Vec3::new(1.0, 2.0, 3.0), intensity: Vec3::ONE });
        powers.push(4.0 * std::f64::consts::PI);
        lights.push(Light::Spot {
            position: Vec3::new(-2.0, 4.0, 0.0),
            direction: -Vec3::Y,
            intensity: Vec3::splat(30.0),
            cos_inner: 0.9,
            cos_outer: 0.8,
        });
        powers.push(50.0);
        lights.push(Light::Directional { direction: -Vec3::Y, irradiance: Vec3::ONE });
        powers.push(300.0);
        lights.push(Light::Environment);
        powers.push(100.0);
        (lights, powers)
    }

    fn random_point(rng: &mut Rng) -> (Vec3, Vec3) {
        let p = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 14.0 - 7.0;
        let n = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5).normalize();
        (p, n)
    }

    #[test]
    fn pmf_sums_to_one_and_sampling_returns_it() {
        let (lights, powers) = many_lights(300, 1);
        let tree = LightTree::build(&lights, &powers);
        assert_eq!(tree.infinite, [302, 303], "infinite lights are the tail of the list");
        let mut rng = Rng::new(7, 8, 9);
        let mut dead_total = 0.0;
        for _ in 0..200 {
            let (p, n) = random_point(&mut rng);
            // Σ pmf + P(no light) = 1; a dead end happens only where no light of the subtree
            // can reach p (`every_light_that_can_reach_a_point_can_be_chosen`).
            let total: f64 = (0..lights.len()).map(|i| tree.pmf(p, n, i) as f64).sum();
            let dead = tree.dead_end_probability(p, n);
            assert!((total + dead - 1.0).abs() < 1e-5, "Σ pmf = {total}, dead ends {dead} at {p}");
            // Waste is judged without the surface: a normal facing away from every light of a
            // subtree is a dead end by design (the one-sided bound: nothing there can light p).
            dead_total += tree.dead_end_probability(p, Vec3::ZERO);
            for _ in 0..50 {
                let x = rng.next_u32();
                let mut draws = Rng::new(rng.next_u32(), 0, 0);
                if let Some((i, pmf)) = tree.sample(p, n, x, || draws.next_u32()) {
                    assert_eq!(pmf.to_bits(), tree.pmf(p, n, i).to_bits(), "sample's pmf is pmf() bit for bit");
                    assert!(pmf > 0.0);
                }
            }
        }
        assert!(dead_total / 200.0 < 0.05, "the walk wastes {:.1} % of its samples", dead_total / 2.0);
    }

    #[test]
    fn sampled_frequencies_match_the_pmf() {
        let (lights, powers) = many_lights(40, 3);
        let tree = LightTree::build(&lights, &powers);
        let mut rng = Rng::new(1, 2, 3);
        for _ in 0..4 {
            let (p, n) = random_point(&mut rng);
            let samples = 400_000;
            let mut counts = vec![0.0; lights.len()];
            for _ in 0..samples {
                let x = rng.next_u32();
                if let Some((i, _)) = tree.sample(p, n, x, || rng.next_u32()) {
                    counts[i] += 1.0;
                }
            }
            let expected: Vec<f64> = (0..lights.len()).map(|i| samples as f64 * tree.pmf(p, n, i) as f64).collect();
            chi2_from_bins(&counts, &expected, 0).assert_passes("light tree at a shading point");
        }
    }

    /// The importance bounds are conservative: a light that can shine on a point (the point
    /// is in front of one of its vertices, and with a surface normal, a vertex is above the
    /// surface's plane) has a positive pmf there, so `nee` misses nothing.
    #[test]
    fn every_light_that_can_reach_a_point_can_be_chosen() {
        let (lights, powers) = many_lights(500, 5);
        let tree = LightTree::build(&lights, &powers);
        let mut rng = Rng::new(4, 5, 6);
        for _ in 0..100 {
            let (p, n) = random_point(&mut rng);
            for (i, l) in lights.iter().enumerate() {
                if let Light::Triangle { v0, v1, v2, normal, .. } = l {
                    let in_front = [v0, v1, v2].iter().any(|v| normal.dot(p - **v) > 1e-4);
                    assert!(!in_front || tree.pmf(p, Vec3::ZERO, i) > 0.0, "light {i} can reach {p} but has pmf 0");
                    let behind = [v0, v1, v2].iter().all(|v| normal.dot(p - **v) < -1e-3);
                    let _ = behind; // (behind a light the tree may or may not still give it a share)

                    // With a surface normal: a light in front whose triangle rises above the
                    // surface's plane can light it, so the one-sided bound must keep it.
                    let above = [v0, v1, v2].iter().any(|v| n.dot(**v - p) > 1e-4);
                    assert!(
                        !(in_front && above) || tree.pmf(p, n, i) > 0.0,
                        "light {i} can reach {p} (normal {n}) but has pmf 0"
                    );
                }
            }
            // A point light reaches everything that faces it.
            let Light::Point { position, .. } = lights[500] else { panic!("light 500 is the point light") };
            assert!(tree.pmf(p, (position - p).normalize(), 500) > 0.0);
            assert!(tree.pmf(p, Vec3::ZERO, 500) > 0.0);
        }
    }

    #[test]
    fn deep_trees_stay_within_the_trail_and_a_lone_light_is_exact() {
        let (lights, powers) = many_lights(100_000, 9);
        let tree = LightTree::build(&lights, &powers);
        assert!(tree.depth() < 64, "depth {}", tree.depth());
        assert_eq!(tree.nodes.len(), 2 * (lights.len() - 2) - 1, "a full binary tree over the bounded lights");
        // One triangle light alone: pmf 1 in front, 0 behind (its cone says so).
        let one = &lights[..1];
        let tree = LightTree::build(one, &powers[..1]);
        let Light::Triangle { v0, normal, .. } = one[0] else { unreachable!() };
        assert_eq!(tree.pmf(v0 + normal * 3.0, Vec3::ZERO, 0), 1.0);
        assert_eq!(tree.pmf(v0 - normal * 3.0, Vec3::ZERO, 0), 0.0);
        assert!(tree.sample(v0 - normal * 3.0, Vec3::ZERO, 0, || 0).is_none());
    }

    /// Light `l` scaled about the origin by `s`: positions by s, areas by s², radiance kept.
    fn scaled(l: &Light, s: f32) -> Light {
        match *l {
            Light::Triangle { v0, v1, v2, normal, area, emission, instance, primitive, vertex_error } => {
                Light::Triangle {
                    v0: v0 * s,
                    v1: v1 * s,
                    v2: v2 * s,
                    normal,
                    area: area * s * s,
                    emission,
                    instance,
                    primitive,
                    vertex_error,
                }
            }
            _ => l.clone(),
        }
    }

    /// A scene drawn in other units is the same scene: with every length scaled by a power of
    /// two (so that the arithmetic scales exactly) and the lights' powers by its square (their
    /// radiance kept), the tree is built the same way and every pmf is the same bit for bit.
    /// PBRT-v4's floor on the squared distance, |diagonal|/2, is a length: it fails this.
    #[test]
    fn the_tree_makes_the_same_choices_at_every_scale() {
        let (all, _) = many_lights(300, 11);
        let lights: Vec<Light> = all.into_iter().filter(|l| matches!(l, Light::Triangle { .. })).collect();
        let power = |l: &Light| match l {
            Light::Triangle { area, emission, .. } => (area * emission.x * std::f32::consts::PI) as f64,
            _ => unreachable!(),
        };
        let powers: Vec<f64> = lights.iter().map(power).collect();
        let tree = LightTree::build(&lights, &powers);
        for s in [1024.0f32, 1.0 / 1024.0] {
            let big: Vec<Light> = lights.iter().map(|l| scaled(l, s)).collect();
            let big_powers: Vec<f64> = big.iter().map(power).collect();
            let big_tree = LightTree::build(&big, &big_powers);
            let mut rng = Rng::new(3, 1, 4);
            for _ in 0..100 {
                let (p, n) = random_point(&mut rng);
                for i in 0..lights.len() {
                    let (a, b) = (tree.pmf(p, n, i), big_tree.pmf(p * s, n, i));
                    assert_eq!(a.to_bits(), b.to_bits(), "light {i} at {p}: pmf {a}, scaled by {s}: {b}");
                }
            }
        }
    }

    /// Powers beyond f32 (4π·1e38 and their sums are infinite there) give the tree the same
    /// pmfs, bit for bit, as the same lights at powers 2¹²⁰ times smaller: the tree sees the
    /// powers only through `power_scale`'s exact power of two. Without it (φ as f32 straight),
    /// a node's φ is infinite and the light beside it loses its share.
    #[test]
    fn powers_beyond_f32_are_scaled_exactly() {
        let (lights, powers) = many_lights(60, 5);
        let small: Vec<f64> = powers.iter().map(|p| p * 2f64.powi(-120)).collect();
        let huge: Vec<f64> = powers.iter().map(|p| p * 2f64.powi(120)).collect();
        assert!(huge.iter().any(|&p| p as f32 == f32::INFINITY), "the huge powers overflow f32");
        let (a, b) = (LightTree::build(&lights, &small), LightTree::build(&lights, &huge));
        let mut rng = Rng::new(5, 6, 7);
        for _ in 0..50 {
            let (p, n) = random_point(&mut rng);
            for i in 0..lights.len() {
                assert_eq!(a.pmf(p, n, i).to_bits(), b.pmf(p, n, i).to_bits(), "light {i} at {p}");
            }
        }
        // Every node's φ is finite and positive in f32.
        assert!(b.nodes.iter().all(|n| n.phi.is_finite() && n.phi > 0.0));
        // A unit point light beside one of intensity 3e38, both lighting p: the unit light's
        // pmf is its share of the importance (here, of the power: both at the same distance).
        let pair = [
            Light::Point { position: Vec3::new(1.0, 1.0, 0.0), intensity: Vec3::ONE },
            Light::Point { position: Vec3::new(-1.0, 1.0, 0.0), intensity: Vec3::splat(3e38) },
        ];
        let four_pi = 4.0 * std::f64::consts::PI;
        let tree = LightTree::build(&pair, &[four_pi, four_pi * 3e38]);
        let pmf = tree.pmf(Vec3::ZERO, Vec3::Y, 0);
        assert_eq!(pmf, 1.0 / ONE as f32, "the unit light keeps the one tick its share rounds up to");
        assert!((tree.pmf(Vec3::ZERO, Vec3::Y, 1) - (1.0 - pmf)).abs() < 1e-7);
    }

    /// A light 1e-60 as bright as another keeps a positive pmf (scaled with the brightest, its
    /// φ would round to 0 in f32): raised to 2⁻⁶⁴ of the brightest. Where the bright one cannot
    /// light the point (below its surface), the dim one has it all.
    #[test]
    fn a_light_far_dimmer_than_f32_can_hold_keeps_a_pmf() {
        let pair = [
            Light::Point { position: Vec3::new(0.0, 1.0, 0.0), intensity: Vec3::splat(1e-30) },
            Light::Point { position: Vec3::new(0.0, 1.0, 0.5), intensity: Vec3::splat(1e30) },
        ];
        let powers = [4.0 * std::f64::consts::PI * 1e-30, 4.0 * std::f64::consts::PI * 1e30];
        let scale = power_scale(&pair, &powers);
        assert_eq!(scale.factor.log2().fract(), 0.0, "a power of two");
        let tree = LightTree::build(&pair, &powers);
        let pmf = tree.pmf(Vec3::ZERO, Vec3::Y, 0);
        assert!(pmf > 0.0, "the dim light can be chosen");
        let tree_one_sided = LightTree::build(
            &[pair[0].clone(), Light::Point { position: Vec3::new(0.0, -1.0, 0.0), intensity: Vec3::splat(1e30) }],
            &powers,
        );
        assert_eq!(tree_one_sided.pmf(Vec3::ZERO, Vec3::Y, 0), 1.0);
    }

    /// Σ share² / pmf over the lights that light (p, n), the NEE variance factor of the
    /// unshadowed light (1: pmf ∝ share).
    fn variance_factor(tree: &LightTree, lights: &[Light], p: Vec3, n: Vec3) -> f64 {
        let shares: Vec<f64> = lights
            .iter()
            .map(|l| {
                let Light::Triangle { v0, v1, v2, normal, area, emission, .. } = l else { return 0.0 };
                let d = (*v0 + *v1 + *v2) / 3.0 - p;
                let w = d.normalize();
                ((-w).dot(*normal).max(0.0) * w.dot(n).max(0.0) * emission.x * area / d.length_squared()) as f64
            })
            .collect();
        let sum: f64 = shares.iter().sum();
        shares
            .iter()
            .enumerate()
            .filter(|(_, s)| **s > 0.0)
            .map(|(i, s)| (s / sum).powi(2) / tree.pmf(p, n, i) as f64)
            .sum()
    }

    /// A room's ceiling of equal lamps (a 24 × 24 grid over 4 × 4 m, 1 cm below the ceiling,
    /// facing down) and points on its walls within 20 cm of the ceiling: the nearest lamps
    /// carry most of such a point's light, and the tree must find them. The mean factor is
    /// 1.17 here (worst 1.65); PBRT-v4's distance term gives 4.71 (worst 14.7): the room's
    /// clusters are metres from their centres and centimetres from their nearest lamps.
    /// Deterministic (fixed points, exact pmfs), so the bound has no noise to allow for.
    #[test]
    fn points_next_to_a_ceiling_of_lamps_find_their_nearest_lamps() {
        let mut lights = Vec::new();
        for i in 0..24 {
            for j in 0..24 {
                let c = Vec3::new(-2.0 + (i as f32 + 0.5) / 6.0, 2.99, -2.0 + (j as f32 + 0.5) / 6.0);
                let (v0, v1, v2) =
                    (c + Vec3::new(-0.03, 0.0, -0.03), c + Vec3::new(0.03, 0.0, -0.03), c + Vec3::new(0.0, 0.0, 0.03));
                let area = 0.5 * (v1 - v0).cross(v2 - v0).length();
                lights.push(Light::Triangle {
                    v0,
                    v1,
                    v2,
                    normal: -Vec3::Y,
                    area,
                    emission: Vec3::ONE,
                    instance: 0,
                    primitive: 0,
                    vertex_error: 0.0,
                });
            }
        }
        let powers = vec![1.0; lights.len()];
        let tree = LightTree::build(&lights, &powers);
        let mut rng = Rng::new(5, 6, 7);
        let (mut sum, mut worst, count) = (0.0f64, 0.0f64, 200usize);
        for k in 0..count {
            let (u, y) = (4.0 * rng.next_f32() - 2.0, 2.97 - 0.2 * rng.next_f32());
            let (p, n) = match k % 4 {
                0 => (Vec3::new(-2.0, y, u), Vec3::X),
                1 => (Vec3::new(2.0, y, u), -Vec3::X),
                2 => (Vec3::new(u, y, -2.0), Vec3::Z),
                _ => (Vec3::new(u, y, 2.0), -Vec3::Z),
            };
            let f = variance_factor(&tree, &lights, p, n);
            sum += f;
            worst = worst.max(f);
        }
        let mean = sum / count as f64;
        eprintln!("variance factor next to the ceiling: mean {mean:.2}, worst {worst:.2}");
        assert!(mean < 2.0, "mean variance factor {mean:.2}");
    }

    #[test]
    fn split_ticks_keep_every_positive_child() {
        assert_eq!(split_ticks(0.0, 0.0), (0, 0));
        assert_eq!(split_ticks(1.0, 0.0), (ONE, ONE));
        assert_eq!(split_ticks(0.0, 1.0), (0, ONE));
        assert_eq!(split_ticks(1.0, 1e-30), (ONE - 1, ONE));
        assert_eq!(split_ticks(1e-30, 1.0), (1, ONE));
        assert_eq!(split_ticks(f32::INFINITY, f32::INFINITY), (ONE / 2, ONE));
        assert_eq!(split_ticks(f32::INFINITY, 1.0), (ONE - 1, ONE));
        assert_eq!(split_ticks(1.0, 3.0), (ONE / 4, ONE));
    }
}
