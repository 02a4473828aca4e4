//! The frame parameters the shaders read (`GpuFrameParams`), packed from the settings, the
//! camera and the scene.
use super::*;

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
        GpuFrameParams {
            accumulation: self.accumulation.address(),
            aov_accumulation: self.aov_accumulation.address(),
            camera_origin: self.camera.from.to_array(),
            tan_half_vfov: (0.5 * self.camera.vfov.to_radians()).tan(),
            camera_right: right.to_array(),
            aspect: s.width as f32 / s.height as f32,
            camera_up: up.to_array(),
            max_bounces: s.max_bounces,
            camera_forward: forward.to_array(),
            seed: s.seed,
            width: s.width,
            height: s.height,
            rr_start_bounce: s.rr_start_bounce,
            ray_offset: s.ray_offset,
            env_color: env_color.to_array(),
            env_scale,
            env_width,
            env_height,
            tmax_epsilon: s.tmax_epsilon,
            light_count: self.shared.light_count,
            light_sampler: s.nee_light_sampler().gpu_value(),
            triangle_sampling: s.triangle_sampling.gpu_value(),
            mis_heuristic: s.mis_heuristic.gpu_value(),
            offset_mode: s.offset_mode.gpu_value(),
            environment_light: self.shared.environment_light,
            min_light_cos: MIN_LIGHT_COS,
            debug_light_pdf_scale: s.debug_light_pdf_scale,
            shadow_end: s.shadow_end.gpu_value(),
            sampler_kind: s.sampler.gpu_value(),
            light_first_infinite: self.shared.light_first_infinite,
            restir_mode: s.restir.mode.gpu_value(),
            restir_candidates: s.restir.candidates,
            restir_source: s.restir.source.gpu_value(),
            restir_weights: s.restir.weights.gpu_value(),
            restir_neighbours: s.restir.neighbours,
            restir_radius: s.restir.radius_pixels(s.width, s.height),
            restir_history: s.restir.history,
            restir_chain: s.restir.chain,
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
            restir_visibility: s.restir.visibility.gpu_value(),
            error_estimate: s.error_estimate as u32,
            light_samples: s.light_samples,
            half_accumulation: self.half_accumulation.address(),
            light_samples_depth: s.light_samples_depth,
            _reserved: 0,
        }
    }
}
