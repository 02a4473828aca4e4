//! Lights for next event estimation: the light list built from a scene at load (emissive
//! triangles in world space, punctual lights, the environment), their powers, light
//! selection and environment-map importance sampling. CPU twins of `shaders/lib/lights.glsl`.
#![forbid(unsafe_code)]

mod contact;
mod environment;
pub mod limits;
mod selection;
mod tree;

pub use contact::SurfaceContact;
pub use environment::{uv_to_direction, EnvironmentDistribution};
pub use selection::{LightSamplerKind, LightSelection, ShadingContext};
pub use tree::{power_scale, split_ticks, LightBounds, LightTree, PowerScale, NOT_IN_TREE};

use crate::gpu_types::{GpuLight, LIGHT_DIRECTIONAL, LIGHT_ENVIRONMENT, LIGHT_POINT, LIGHT_SPOT, LIGHT_TRIANGLE};
pub use crate::scene::numeric::{gamma_bound, transform_error_bound};
use crate::scene::{Environment, Scene, TriangleFilter};
use glam::{Mat3, Vec3};
use std::f64::consts::PI;

/// Rec. 709 luminance.
pub fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// Rec. 709 luminance in f64: the lights' powers are computed in f64 throughout, so no finite
/// input overflows on the way (the tree then scales them into f32's range; `tree.rs`).
pub fn luminance_f64(c: Vec3) -> f64 {
    let c = c.as_dvec3();
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// A light NEE can sample.
#[derive(Debug, Clone, PartialEq)]
pub enum Light {
    /// An emissive triangle in world space; `normal` is the unit front (emitting) normal.
    Triangle {
        v0: Vec3,
        v1: Vec3,
        v2: Vec3,
        normal: Vec3,
        area: f32,
        emission: Vec3,
        instance: u32,
        primitive: u32,
        /// Bound on how far the vertices (rounded to f32 here) can be from the triangle the
        /// ray tracer intersects (the same vertices through the instance transform, rounded
        /// there): shadow rays end that much in front of the light (docs/next-event-estimation.md, "Shadow rays").
        vertex_error: f32,
    },
    Point {
        position: Vec3,
        intensity: Vec3,
    },
    Spot {
        position: Vec3,
        direction: Vec3,
        intensity: Vec3,
        cos_inner: f32,
        cos_outer: f32,
    },
    /// `direction` is the way the light travels.
    Directional {
        direction: Vec3,
        irradiance: Vec3,
    },
    Environment,
}

impl Light {
    pub fn kind_name(&self) -> &'static str {
        match self {
            Light::Triangle { .. } => "triangle",
            Light::Point { .. } => "point",
            Light::Spot { .. } => "spot",
            Light::Directional { .. } => "directional",
            Light::Environment => "environment",
        }
    }

    pub fn to_gpu(&self) -> GpuLight {
        let z = [0.0; 3];
        match *self {
            Light::Triangle { v0, v1, v2, normal, area, emission, instance, primitive, vertex_error } => GpuLight {
                p0: v0.to_array(),
                kind: LIGHT_TRIANGLE,
                p1: v1.to_array(),
                area,
                p2: v2.to_array(),
                cos_inner: 0.0,
                emission: emission.to_array(),
                cos_outer: 0.0,
                normal: normal.to_array(),
                instance,
                primitive,
                vertex_error,
            },
            Light::Point { position, intensity } => GpuLight {
                p0: position.to_array(),
                kind: LIGHT_POINT,
                emission: intensity.to_array(),
                ..Default::default()
            },
            Light::Spot { position, direction, intensity, cos_inner, cos_outer } => GpuLight {
                p0: position.to_array(),
                kind: LIGHT_SPOT,
                emission: intensity.to_array(),
                normal: direction.to_array(),
                cos_inner,
                cos_outer,
                p1: z,
                p2: z,
                area: 0.0,
                instance: 0,
                primitive: 0,
                vertex_error: 0.0,
            },
            Light::Directional { direction, irradiance } => GpuLight {
                kind: LIGHT_DIRECTIONAL,
                emission: irradiance.to_array(),
                normal: direction.to_array(),
                ..Default::default()
            },
            Light::Environment => GpuLight { kind: LIGHT_ENVIRONMENT, ..Default::default() },
        }
    }
}

/// The glTF (KHR_lights_punctual) spot falloff: t = clamp((cos − cos_outer) / (cos_inner −
/// cos_outer), 0, 1), attenuation t². Twin of `spot_attenuation` in the shaders.
pub fn spot_attenuation(cos_angle: f32, cos_inner: f32, cos_outer: f32) -> f32 {
    let scale = 1.0 / (cos_inner - cos_outer).max(1e-3);
    let t = ((cos_angle - cos_outer) * scale).clamp(0.0, 1.0);
    t * t
}

/// What NEE samples: the lights, their powers, the per-instance triangle → light map and the
/// environment's sampling distribution.
#[derive(Debug, Clone)]
pub struct LightList {
    pub lights: Vec<Light>,
    /// Power (W, luminance-weighted) of each light, for `--light-sampler power`:
    /// triangle area·lum(Le)·π; point 4π·lum(I); spot 2π(1 − (cos_inner + cos_outer)/2)·lum(I)
    /// (the cone at the falloff's midpoint); directional πr²·lum(E) and environment
    /// πr²·Σ lum(L)ΔΩ over the scene's bounding sphere of radius r (pbrt-v4's estimates).
    pub powers: Vec<f64>,
    /// For each scene instance, the light index of each triangle (`u32::MAX` = not a light);
    /// empty for instances without emissive triangles.
    pub triangle_light_ids: Vec<Vec<u32>>,
    pub environment_index: Option<usize>,
    pub environment: Option<EnvironmentDistribution>,
    /// Emissive triangles left out because their world-space area is degenerate.
    pub dropped_zero_area: usize,
    /// Point and spot lights that lay in a surface (within its rounding) and were moved off it
    /// (`contact.rs`): (index in `lights`, what happened).
    pub surface_contacts: Vec<(usize, SurfaceContact)>,
    /// How the light tree takes `powers` into f32 (`tree::power_scale`).
    pub tree_power_scale: PowerScale,
}

impl LightList {
    pub fn build(scene: &Scene) -> LightList {
        let (lo, hi) = scene.bounds();
        let radius = 0.5 * (hi - lo).length().max(1e-6) as f64;
        let mut lights = Vec::new();
        let mut powers = Vec::new();
        let mut triangle_light_ids = Vec::new();
        let mut dropped_zero_area = 0;
        let mut power_memo = std::collections::HashMap::new();
        for (instance_index, inst) in scene.instances.iter().enumerate() {
            let mesh = &scene.meshes[inst.mesh];
            let emissive = |t: usize| scene.materials[mesh.material_ids[t] as usize].emission;
            if !(0..mesh.indices.len()).any(|t| emissive(t).max_element() > 0.0) {
                triangle_light_ids.push(Vec::new());
                continue;
            }
            // Normals transform by the inverse transpose, exactly as the closest-hit shader
            // does, so the emitting side agrees with what BSDF rays see.
            let normal_matrix = Mat3::from_mat4(inst.transform).inverse().transpose();
            let mut ids = vec![u32::MAX; mesh.indices.len()];
            for (t, tri) in mesh.indices.iter().enumerate() {
                let emission = emissive(t);
                if emission.max_element() <= 0.0 {
                    continue;
                }
                let [a, b, c] = tri.map(|i| mesh.positions[i as usize]);
                // In f64, then rounded once: within half an ulp of the exact transform.
                let m = inst.transform.as_dmat4();
                let [v0, v1, v2] = [a, b, c].map(|p| m.transform_point3(p.as_dvec3()).as_vec3());
                let vertex_error =
                    [a, b, c].iter().map(|&p| transform_error_bound(&inst.transform, p)).fold(0.0, f32::max);
                if TriangleFilter::is_degenerate(v0, v1, v2) {
                    dropped_zero_area += 1;
                    continue;
                }
                let normal = (normal_matrix * (b - a).cross(c - a)).normalize();
                let area = 0.5 * (v1 - v0).cross(v2 - v0).length();
                ids[t] = lights.len() as u32;
                // An emissive texture (and an alpha mask's holes) scale the emission point by
                // point: power integrates them over the triangle's footprint, evaluated at
                // LOD 0 as the shaders do.
                let uv = mesh.uvs.as_ref().map(|uvs| tri.map(|i| uvs[i as usize]));
                let mean = emission_scale_mean(scene, mesh.material_ids[t], uv, &mut power_memo);
                powers.push(area as f64 * luminance_f64(emission * mean) * PI);
                lights.push(Light::Triangle {
                    v0,
                    v1,
                    v2,
                    normal,
                    area,
                    emission,
                    instance: instance_index as u32,
                    primitive: t as u32,
                    vertex_error,
                });
            }
            triangle_light_ids.push(ids);
        }
        // Punctual lights, each moved off any surface it lies in (contact.rs).
        let mut positions: Vec<Vec3> =
            scene.point_lights.iter().map(|p| p.position).chain(scene.spot_lights.iter().map(|s| s.position)).collect();
        let moved = contact::move_off_surfaces(scene, &mut positions);
        let mut surface_contacts = Vec::new();
        let (point_positions, spot_positions) = positions.split_at(scene.point_lights.len());
        for (k, (p, &position)) in scene.point_lights.iter().zip(point_positions).enumerate() {
            if p.intensity.max_element() > 0.0 {
                powers.push(4.0 * PI * luminance_f64(p.intensity));
                if let Some(c) = moved[k] {
                    surface_contacts.push((lights.len(), c));
                }
                lights.push(Light::Point { position, intensity: p.intensity });
            }
        }
        for (k, (s, &position)) in scene.spot_lights.iter().zip(spot_positions).enumerate() {
            if s.intensity.max_element() > 0.0 {
                let (cos_inner, cos_outer) = (s.inner_cone_angle.cos(), s.outer_cone_angle.cos());
                powers.push(2.0 * PI * (1.0 - 0.5 * (cos_inner + cos_outer) as f64) * luminance_f64(s.intensity));
                if let Some(c) = moved[scene.point_lights.len() + k] {
                    surface_contacts.push((lights.len(), c));
                }
                lights.push(Light::Spot {
                    position,
                    direction: s.direction,
                    intensity: s.intensity,
                    cos_inner,
                    cos_outer,
                });
            }
        }
        for d in &scene.directional_lights {
            if d.irradiance.max_element() > 0.0 {
                powers.push(PI * radius * radius * luminance_f64(d.irradiance));
                lights.push(Light::Directional { direction: d.direction, irradiance: d.irradiance });
            }
        }
        let (environment, env_power) = match &scene.environment {
            Environment::Color(c) if c.max_element() > 0.0 => {
                (Some(EnvironmentDistribution::constant(*c)), 4.0 * PI * luminance_f64(*c))
            }
            Environment::Map { map, scale } if *scale > 0.0 => {
                let dist = EnvironmentDistribution::from_map(map, *scale);
                let power = dist.integral_luminance();
                (dist.has_energy().then_some(dist), power)
            }
            _ => (None, 0.0),
        };
        let environment_index = environment.as_ref().map(|_| {
            powers.push(PI * radius * radius * env_power);
            lights.push(Light::Environment);
            lights.len() - 1
        });
        let tree_power_scale = power_scale(&lights, &powers);
        LightList {
            lights,
            powers,
            triangle_light_ids,
            environment_index,
            environment,
            dropped_zero_area,
            surface_contacts,
            tree_power_scale,
        }
    }

    /// The light selection for every `--light-sampler` (alias table and light tree).
    pub fn selection(&self) -> LightSelection {
        LightSelection::with_tree_scaled(&self.lights, &self.powers, self.tree_power_scale)
    }

    /// Index of the first infinite light (directional, environment): the list holds every
    /// bounded light before them (the light tree relies on it).
    pub fn first_infinite(&self) -> usize {
        self.lights
            .iter()
            .position(|l| matches!(l, Light::Directional { .. } | Light::Environment))
            .unwrap_or(self.lights.len())
    }

    /// How many lights of each kind (for `neelab info`).
    pub fn count_by_kind(&self) -> Vec<(&'static str, usize)> {
        let mut out: Vec<(&'static str, usize)> = Vec::new();
        for l in &self.lights {
            match out.iter_mut().find(|(k, _)| *k == l.kind_name()) {
                Some(e) => e.1 += 1,
                None => out.push((l.kind_name(), 1)),
            }
        }
        out
    }
}

/// The mean, over a triangle with texture coordinates `uv`, of what scales its emission point
/// by point: the emissive texture at LOD 0 (as the shaders read it) and an alpha mask's holes.
///
/// The cost is bounded by the texels the triangle covers, not a fixed grid per triangle (the
/// old one took up to 65 536 lookups per triangle, and 2 000 triangles tiling a 256² texture
/// did not load in 20 s): the emissive texture is integrated on the finest mip level on which
/// the footprint's longest side spans at most `POWER_TEXELS_PER_EDGE` texels (level 0 for
/// small footprints, where the mean is the level-0 integral; coarser for larger ones, where
/// the box-filtered mip holds the same mean over whole texels; the 1 × 1 level, the texture's
/// mean, for a texture repeated many times over the triangle), with two points per texel of
/// that level, at most `MAX_POWER_GRID`² points. A mask (a threshold: no mip holds its mean)
/// is read at level 0 on the same grid; where that grid is coarser than two points per texel
/// and it found only holes, the mean is floored at 1e-3 of the unmasked one so that NEE still
/// samples the solid parts it may have missed. The mean is only the light's selection weight
/// (`power`, `tree`): an approximation costs variance, never bias, and a pmf of 0 is kept for
/// a triangle that truly emits nothing (a black texel region of a checkerboard). `memo` holds
/// the means per (material, uv triangle): a panel of thousands of triangles mapping the same
/// uvs computes one.
fn emission_scale_mean(
    scene: &Scene,
    material_id: u32,
    uv: Option<[glam::Vec2; 3]>,
    memo: &mut std::collections::HashMap<(u32, [u32; 6]), Vec3>,
) -> Vec3 {
    use crate::materials::AlphaMode;
    let material = &scene.materials[material_id as usize];
    let texture = |r: &crate::materials::TextureRef| (&scene.textures[r.texture as usize], r.transform);
    let emissive = material.emissive_texture.as_ref().map(texture);
    let mask = match material.alpha_mode {
        AlphaMode::Mask { cutoff } => Some((material.base_color_texture.as_ref().map(texture), cutoff)),
        AlphaMode::Opaque => None,
    };
    if emissive.is_none() && mask.is_none() {
        return Vec3::ONE;
    }
    // Solid (not a hole) at uv p, and the emission factor there on mip level `level`.
    let solid_at = |p: glam::Vec2| {
        mask.is_none_or(|(t, cutoff)| {
            material.base_alpha * t.map_or(1.0, |(t, tr)| t.eval_level0(tr.apply(p)).w) >= cutoff
        })
    };
    let emission_on =
        |level: usize, p: glam::Vec2| emissive.map_or(Vec3::ONE, |(t, tr)| t.eval_level(level, tr.apply(p)).truncate());
    let Some(uv) = uv else {
        // No texture coordinates: every point reads uv (0, 0).
        let p = glam::Vec2::ZERO;
        return if solid_at(p) { emission_on(0, p) } else { Vec3::ZERO };
    };
    let key = (material_id, [uv[0].x, uv[0].y, uv[1].x, uv[1].y, uv[2].x, uv[2].y].map(f32::to_bits));
    if let Some(&m) = memo.get(&key) {
        return m;
    }
    // The footprint's longest side in level-0 texels of a texture.
    let footprint = |t: &crate::scene::texture::Texture, tr: &crate::scene::texture::UvTransform| {
        let size = glam::Vec2::new(t.width() as f32, t.height() as f32);
        let [a, b, c] = uv.map(|p| tr.apply(p) * size);
        [(b - a), (c - b), (a - c)].iter().map(|e| e.length()).fold(0.0f32, f32::max)
    };
    // The emissive texture's level, and the footprint in that level's texels.
    let (level, emissive_texels) = emissive.map_or((0, 0.0), |(t, tr)| {
        let mut level = 0;
        let mut texels = footprint(t, &tr);
        while texels > POWER_TEXELS_PER_EDGE && level + 1 < t.levels.len() {
            level += 1;
            texels *= 0.5;
        }
        (level, texels)
    });
    let mask_texels = mask.and_then(|(a, _)| a).map_or(0.0, |(t, tr)| footprint(t, &tr));
    let wanted = (2.0 * emissive_texels.max(mask_texels)).ceil();
    let k = (wanted as usize).clamp(4, MAX_POWER_GRID);
    let emission_at = |p: glam::Vec2| emission_on(level, p);
    // A 1 × 1 level is one value everywhere (a texture repeated over the triangle many times,
    // read at its mean): without a mask, that is the mean, exactly, with no grid at all.
    if mask.is_none() && emissive.is_some_and(|(t, _)| t.levels[level].width == 1 && t.levels[level].height == 1) {
        let mean = emission_at(uv[0]);
        memo.insert(key, mean);
        return mean;
    }
    let mut mean = mean_over_triangle(uv, k, |p| if solid_at(p) { emission_at(p) } else { Vec3::ZERO });
    if mean == Vec3::ZERO && mask.is_some() && wanted > k as f32 {
        // The grid is coarser than the mask's texels and found only holes: keep a small
        // weight, so NEE can still choose the solid parts between its points.
        mean = 1e-3 * mean_over_triangle(uv, k, emission_at);
    }
    memo.insert(key, mean);
    mean
}

/// Power integration: the emissive texture is read on the finest mip level on which the
/// triangle's footprint spans at most this many texels along its longest side.
pub const POWER_TEXELS_PER_EDGE: f32 = 16.0;
/// Power integration: at most this many points per side of the barycentric grid (k² points).
pub const MAX_POWER_GRID: usize = 32;

/// The mean of `f` (a function of texture coordinates) over a triangle with texture
/// coordinates `uv`: the average of its values at the centroids of the k² congruent
/// sub-triangles of a regular barycentric grid.
pub fn mean_over_triangle(uv: [glam::Vec2; 3], k: usize, f: impl Fn(glam::Vec2) -> Vec3) -> Vec3 {
    let [a, b, c] = uv;
    let at = |u: f64, v: f64| {
        let p = a + (b - a) * u as f32 + (c - a) * v as f32;
        f(p).as_dvec3()
    };
    let mut sum = glam::DVec3::ZERO;
    let kf = k as f64;
    for i in 0..k {
        for j in 0..k - i {
            let (i, j) = (i as f64, j as f64);
            sum += at((i + 1.0 / 3.0) / kf, (j + 1.0 / 3.0) / kf);
            if i + j + 1.0 < kf {
                sum += at((i + 2.0 / 3.0) / kf, (j + 2.0 / 3.0) / kf);
            }
        }
    }
    (sum / (kf * kf)).as_vec3()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spot_falloff_matches_gltf() {
        let (ci, co) = (0.9f32, 0.8f32);
        assert_eq!(spot_attenuation(0.95, ci, co), 1.0);
        assert_eq!(spot_attenuation(0.7, ci, co), 0.0);
        assert!((spot_attenuation(0.85, ci, co) - 0.25).abs() < 1e-5);
    }
}
