//! The frame parameters the shaders read (`GpuFrameParams`), packed from the settings, the
//! camera and the scene.
use super::*;
use crate::gpu_types::write_shader_values;
use crate::setting::SettingsTable;
use bytemuck::Zeroable;

/// What the frame parameters need of the environment (its texels live on the device).
#[derive(Debug, Clone, Copy)]
pub(super) struct EnvironmentParams {
    pub(super) color: glam::Vec3,
    pub(super) scale: f32,
    pub(super) width: u32,
    pub(super) height: u32,
}

impl EnvironmentParams {
    pub(super) fn of(env: &Environment) -> Self {
        match env {
            Environment::Color(c) => EnvironmentParams { color: *c, scale: 1.0, width: 1, height: 1 },
            Environment::Map { map, scale } => {
                EnvironmentParams { color: glam::Vec3::ZERO, scale: *scale, width: map.width, height: map.height }
            }
        }
    }
}

impl Renderer {
    pub(super) fn frame_params(&self) -> GpuFrameParams {
        let s = &self.settings;
        let (forward, right, up) = self.camera.basis().unwrap_or((-glam::Vec3::Z, glam::Vec3::X, glam::Vec3::Y));
        let history_camera = self.restir_history_camera.as_ref().unwrap_or(&self.camera);
        let (history_forward, history_right, history_up) = history_camera.basis().unwrap_or((forward, right, up));
        let EnvironmentParams { color: env_color, scale: env_scale, width: env_width, height: env_height } =
            self.shared.environment;
        // What is not a setting; the settings the shaders read are packed from their table
        // rows (`shader FIELD`) below.
        let mut params = GpuFrameParams {
            accumulation: self.accumulation.address(),
            aov_accumulation: self.aov_accumulation.address(),
            instances: self.shared.gpu.instances.address(),
            materials: self.shared.gpu.materials.address(),
            environment_texels: self.shared.gpu.environment.address(),
            lights: self.shared.gpu.lights.address(),
            light_alias: self.shared.gpu.light_alias.address(),
            light_tree_nodes: self.shared.gpu.light_tree_nodes.address(),
            light_tree_trails: self.shared.gpu.light_tree_trails.address(),
            environment_cdf: self.shared.gpu.environment_cdf.address(),
            bvh_nodes: self.shared.gpu.bvh_nodes.address(),
            bvh_triangles: self.shared.gpu.bvh_triangles.address(),
            instance_transforms: self.shared.gpu.instance_transforms.address(),
            camera_origin: self.camera.from.to_array(),
            tan_half_vfov: (0.5 * self.camera.vfov.to_radians()).tan(),
            camera_right: right.to_array(),
            aspect: s.width as f32 / s.height as f32,
            camera_up: up.to_array(),
            camera_forward: forward.to_array(),
            env_color: env_color.to_array(),
            env_scale,
            env_width,
            env_height,
            light_count: self.shared.light_count,
            light_sampler: s.nee_light_sampler().gpu_value(),
            environment_light: self.shared.environment_light,
            min_light_cos: MIN_LIGHT_COS,
            light_first_infinite: self.shared.light_first_infinite,
            restir_radius: s.restir.radius_pixels(s.width, s.height),
            reservoirs: self.reservoirs.address(),
            primary_hits: self.primary_hits.address(),
            history_camera_origin: history_camera.from.to_array(),
            history_tan_half_vfov: (0.5 * history_camera.vfov.to_radians()).tan(),
            history_camera_right: history_right.to_array(),
            restir_history_moved: self.restir_history_camera.is_some() as u32,
            history_camera_up: history_up.to_array(),
            // A range's first sample starts a chain (docs/cluster.md: ReSTIR's chains are per
            // range; `--shard` aligns ranges to whole chains, so they are the whole render's).
            restir_chain_offset: {
                let chain = s.restir.chain.max(1);
                (self.restir_chain_offset + (chain - s.first_sample % chain) % chain) % chain
            },
            history_camera_forward: history_forward.to_array(),
            half_accumulation: self.half_accumulation.address(),
            ..GpuFrameParams::zeroed()
        };
        let mut values = Vec::new();
        s.shader_values(&mut values);
        write_shader_values(&mut params, &values)
            .expect("every `shader FIELD` row names a field of its type (render::settings tests)");
        params
    }
}
