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
        /// there): shadow rays end that much in front of the light (README, "Shadow rays").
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
                let material = &scene.materials[mesh.material_ids[t] as usize];
                let mean =
                    emission_scale_mean(scene, material, mesh.uvs.as_ref().map(|uvs| tri.map(|i| uvs[i as usize])));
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

/// The mean over a triangle (texture coordinates `uv`, `None`: the shaders' uv (0, 0)
/// everywhere) of what multiplies `material`'s emission: its emissive texture, and 0 in the
/// holes of an alpha mask — both at LOD 0 through their UV transforms, as the shaders read them.
fn emission_scale_mean(scene: &Scene, material: &crate::materials::Material, uv: Option<[glam::Vec2; 3]>) -> Vec3 {
    use crate::materials::AlphaMode;
    let texture = |r: &crate::materials::TextureRef| (&scene.textures[r.texture as usize], r.transform);
    let emissive = material.emissive_texture.as_ref().map(texture);
    let mask = match material.alpha_mode {
        AlphaMode::Mask { cutoff } => Some((material.base_color_texture.as_ref().map(texture), cutoff)),
        AlphaMode::Opaque => None,
    };
    if emissive.is_none() && mask.is_none() {
        return Vec3::ONE;
    }
    let value = |p: glam::Vec2| {
        if let Some((alpha_texture, cutoff)) = &mask {
            let a = material.base_alpha * alpha_texture.map_or(1.0, |(t, tr)| t.eval_level0(tr.apply(p)).w);
            if a < *cutoff {
                return Vec3::ZERO;
            }
        }
        emissive.map_or(Vec3::ONE, |(t, tr)| t.eval_level0(tr.apply(p)).truncate())
    };
    match uv {
        None => value(glam::Vec2::ZERO),
        Some(uv) => {
            let texels = |t: &crate::scene::texture::Texture, tr: &crate::scene::texture::UvTransform| {
                let size = glam::Vec2::new(t.width() as f32, t.height() as f32);
                let [a, b, c] = uv.map(|p| tr.apply(p) * size);
                [(b - a), (c - b), (a - c)].iter().map(|e| e.length()).fold(0.0f32, f32::max)
            };
            let extent = emissive
                .map_or(0.0, |(t, tr)| texels(t, &tr))
                .max(mask.and_then(|(a, _)| a).map_or(0.0, |(t, tr)| texels(t, &tr)));
            mean_over_triangle(uv, extent, value)
        }
    }
}

/// The mean of `f` (a function of texture coordinates) over a triangle with texture
/// coordinates `uv`: the average of its values at the centroids of the k² congruent
/// sub-triangles of a regular barycentric grid, k chosen for at least two points per texel
/// along the footprint's longest side, `longest_texels` (4 ≤ k ≤ 256).
pub fn mean_over_triangle(uv: [glam::Vec2; 3], longest_texels: f32, f: impl Fn(glam::Vec2) -> Vec3) -> Vec3 {
    let [a, b, c] = uv;
    let k = ((2.0 * longest_texels).ceil() as usize).clamp(4, 256);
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
