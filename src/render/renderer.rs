use super::aov::AovLayer;
use super::gpu_scene::GpuScene;
use super::settings::{OffsetMode, TriangleSampling};
use super::settings::{RenderSettings, ShaderFeatures};
use crate::gpu_types::{binding, GpuCounters, GpuFrameParams, GpuPassConstants, BINDINGS, NO_LIGHT};
use crate::lights::LightList;
use crate::output::Image;
use crate::scene::{Camera, Environment, Scene};
use crate::shaders::{ShaderError, ShaderSources, Stage};
use crate::vk::{
    Buffer, BufferUsage, DescriptorLayout, DescriptorSet, Device, MemoryLocation, RayTracingPipeline,
    RayTracingShaders, VkError,
};
use std::collections::HashMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(transparent)]
    Vulkan(#[from] VkError),
    #[error(transparent)]
    Shader(#[from] ShaderError),
    #[error("invalid render settings: {0}")]
    Settings(String),
}

/// Totals since the last reset.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RenderTotals {
    /// Samples per pixel accumulated.
    pub spp: u32,
    /// Samples dropped because their radiance was NaN or ±Inf.
    pub nonfinite_samples: u64,
    pub rays_traced: u64,
    /// Time in sample passes (submission to completion).
    pub render_time: Duration,
}

/// Light points whose |cos θ_light| is below this are rejected by NEE and get zero light pdf on
/// the MIS side (consistently, so MIS stays unbiased): their solid-angle pdf r²/(A |cos θ|)
/// would overflow, and they carry at most a 1e-6 fraction of the light's energy.
pub const MIN_LIGHT_COS: f32 = 1e-6;

/// What the frame parameters need of the environment (its texels live on the device).
#[derive(Debug, Clone, Copy)]
struct EnvironmentParams {
    color: glam::Vec3,
    scale: f32,
    width: u32,
    height: u32,
}

impl EnvironmentParams {
    fn of(env: &Environment) -> Self {
        match env {
            Environment::Color(c) => EnvironmentParams { color: *c, scale: 1.0, width: 1, height: 1 },
            Environment::Map { map, scale } => {
                EnvironmentParams { color: glam::Vec3::ZERO, scale: *scale, width: map.width, height: map.height }
            }
        }
    }
}

/// What a pipeline variant is compiled from: the raygen shader and the defines.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct VariantKey {
    raygen: &'static str,
    defines: Vec<(String, String)>,
}

/// The raygen shader of renders.
const RAYGEN: &str = "raygen.rgen.glsl";
/// The raygen shader of the shader-twin test entry point.
const TWIN_RAYGEN: &str = "twin_tests.rgen.glsl";

/// A scene on the device plus accumulation state; see the module docs.
pub struct Renderer {
    device: Arc<Device>,
    scene: GpuScene,
    features: ShaderFeatures,
    camera: Camera,
    environment: EnvironmentParams,
    light_count: u32,
    environment_light: u32,
    settings: RenderSettings,
    sources: ShaderSources,
    layout: Arc<DescriptorLayout>,
    descriptors: DescriptorSet,
    pipelines: HashMap<VariantKey, RayTracingPipeline>,
    frame_params: Buffer,
    accumulation: Buffer,
    aov_accumulation: Buffer,
    light_stats: Buffer,
    counters: Buffer,
    totals: RenderTotals,
}

impl Renderer {
    pub fn new(
        device: &Arc<Device>,
        scene: &Scene,
        settings: RenderSettings,
        sources: ShaderSources,
    ) -> Result<Renderer, RenderError> {
        settings.validate().map_err(RenderError::Settings)?;
        Self::check_device_support(device, &settings)?;
        let light_list = LightList::build(scene);
        let gpu_scene = GpuScene::upload(device, scene, &light_list)?;
        let bindings: Vec<_> = BINDINGS.iter().map(|&(_, b, k)| (b, k)).collect();
        let layout = DescriptorLayout::new(device, &bindings, std::mem::size_of::<GpuPassConstants>() as u32)?;
        let descriptors = DescriptorSet::new(&layout)?;
        let frame_params = Buffer::new(
            device,
            std::mem::size_of::<GpuFrameParams>() as u64,
            BufferUsage::STORAGE_BUFFER,
            MemoryLocation::CpuToGpu,
            "frame params",
        )?;
        let counters = Buffer::new(
            device,
            std::mem::size_of::<GpuCounters>() as u64,
            BufferUsage::STORAGE_BUFFER,
            MemoryLocation::CpuToGpu,
            "counters",
        )?;
        let accumulation = Self::make_accumulation(device, &settings)?;
        let aov_accumulation = Self::make_aov_accumulation(device, &settings)?;
        let light_stats = Buffer::new(
            device,
            (std::mem::size_of::<crate::gpu_types::GpuLightStats>() * light_list.lights.len().max(1)) as u64,
            BufferUsage::STORAGE_BUFFER | BufferUsage::TRANSFER_DST | BufferUsage::TRANSFER_SRC,
            MemoryLocation::GpuOnly,
            "light stats",
        )?;
        let mut renderer = Renderer {
            device: device.clone(),
            scene: gpu_scene,
            features: ShaderFeatures::of(scene),
            camera: scene.camera_or_default(),
            environment: EnvironmentParams::of(&scene.environment),
            light_count: light_list.lights.len() as u32,
            environment_light: light_list.environment_index.map_or(NO_LIGHT, |i| i as u32),
            settings,
            sources,
            layout,
            descriptors,
            pipelines: HashMap::new(),
            frame_params,
            accumulation,
            aov_accumulation,
            light_stats,
            counters,
            totals: RenderTotals::default(),
        };
        renderer.bind_all()?;
        renderer.apply_settings()?;
        Ok(renderer)
    }

    /// One vec4 per pixel and shader-side AOV (at least one, as Vulkan needs a buffer).
    fn make_aov_accumulation(device: &Arc<Device>, s: &RenderSettings) -> Result<Buffer, VkError> {
        let slots = super::aov::slots(&s.aovs).len().max(1) as u64;
        let size = s.width as u64 * s.height as u64 * 16 * slots;
        Buffer::new(
            device,
            size,
            BufferUsage::STORAGE_BUFFER | BufferUsage::TRANSFER_DST | BufferUsage::TRANSFER_SRC,
            MemoryLocation::GpuOnly,
            "AOV accumulation",
        )
    }

    fn make_accumulation(device: &Arc<Device>, s: &RenderSettings) -> Result<Buffer, VkError> {
        // Two vec4 per pixel (Welford): (running mean of L, n) and (M2 of L, non-finite count).
        let size = s.width as u64 * s.height as u64 * 32;
        Buffer::new(
            device,
            size,
            BufferUsage::STORAGE_BUFFER | BufferUsage::TRANSFER_DST | BufferUsage::TRANSFER_SRC,
            MemoryLocation::GpuOnly,
            "accumulation",
        )
    }

    fn bind_all(&mut self) -> Result<(), VkError> {
        let d = &mut self.descriptors;
        d.write_acceleration_structure(binding::TLAS, &self.scene.tlas)?;
        d.write_buffer(binding::FRAME_PARAMS, &self.frame_params)?;
        d.write_buffer(binding::ACCUMULATION, &self.accumulation)?;
        d.write_buffer(binding::INSTANCES, &self.scene.instances)?;
        d.write_buffer(binding::MATERIALS, &self.scene.materials)?;
        d.write_buffer(binding::ENVIRONMENT, &self.scene.environment)?;
        d.write_buffer(binding::COUNTERS, &self.counters)?;
        d.write_buffer(binding::LIGHTS, &self.scene.lights)?;
        d.write_buffer(binding::LIGHT_CDF, &self.scene.light_cdf)?;
        d.write_buffer(binding::ENVIRONMENT_CDF, &self.scene.environment_cdf)?;
        d.write_buffer(binding::AOV_ACCUMULATION, &self.aov_accumulation)?;
        d.write_buffer(binding::LIGHT_STATS, &self.light_stats)?;
        Ok(())
    }

    const NO_FLOAT_ATOMICS: &'static str =
        "per-light statistics need VK_EXT_shader_atomic_float (shaderBufferFloat32AtomicAdd), which this device lacks";

    /// Settings that need optional device features.
    fn check_device_support(device: &Device, s: &RenderSettings) -> Result<(), RenderError> {
        if s.light_stats && !device.info.float_atomic_add {
            return Err(RenderError::Settings(Self::NO_FLOAT_ATOMICS.into()));
        }
        Ok(())
    }

    /// Per-light NEE statistics since the last reset (zeros unless `settings.light_stats`).
    pub fn light_stats(&self) -> Result<Vec<crate::gpu_types::GpuLightStats>, RenderError> {
        let mut v: Vec<crate::gpu_types::GpuLightStats> = self.light_stats.read()?;
        v.truncate(self.light_count as usize);
        Ok(v)
    }

    pub fn device(&self) -> &Arc<Device> {
        &self.device
    }

    pub fn settings(&self) -> &RenderSettings {
        &self.settings
    }

    pub fn features(&self) -> ShaderFeatures {
        self.features
    }

    pub fn totals(&self) -> RenderTotals {
        self.totals
    }

    /// Whether `settings.spp` samples are accumulated.
    pub fn is_complete(&self) -> bool {
        self.totals.spp >= self.settings.spp
    }

    /// Changes settings between passes. Any change resets accumulation; a new resolution
    /// reallocates it; a new shader variant is compiled on first use and cached.
    pub fn set_settings(&mut self, settings: RenderSettings) -> Result<(), RenderError> {
        if settings == self.settings {
            return Ok(());
        }
        settings.validate().map_err(RenderError::Settings)?;
        Self::check_device_support(&self.device, &settings)?;
        // Compile the variant first: if that fails, the renderer stays as it was.
        let old = std::mem::replace(&mut self.settings, settings);
        if let Err(e) = self.ensure_pipeline(&self.variant_key()) {
            self.settings = old;
            return Err(e);
        }
        let resized = (self.settings.width, self.settings.height) != (old.width, old.height);
        let aov_resized = resized || super::aov::slots(&self.settings.aovs).len() != super::aov::slots(&old.aovs).len();
        if resized {
            self.accumulation = Self::make_accumulation(&self.device, &self.settings)?;
            self.descriptors.write_buffer(binding::ACCUMULATION, &self.accumulation)?;
        }
        if aov_resized {
            self.aov_accumulation = Self::make_aov_accumulation(&self.device, &self.settings)?;
            self.descriptors.write_buffer(binding::AOV_ACCUMULATION, &self.aov_accumulation)?;
        }
        self.apply_settings()
    }

    /// The shader defines of the current settings.
    fn variant_key(&self) -> VariantKey {
        let mut defines: Vec<(String, String)> =
            self.features.enabled_defines().into_iter().map(|d| (d.to_string(), "1".to_string())).collect();
        defines.push((self.settings.integrator.define().to_string(), "1".to_string()));
        defines.extend(super::aov::defines(&self.settings.aovs));
        if self.settings.light_stats {
            defines.push(("LIGHT_STATS".into(), "1".into()));
        }
        VariantKey { raygen: RAYGEN, defines }
    }

    fn ensure_pipeline(&mut self, key: &VariantKey) -> Result<(), RenderError> {
        if !self.pipelines.contains_key(key) {
            let pipeline = self.build_pipeline(key)?;
            self.pipelines.insert(key.clone(), pipeline);
        }
        Ok(())
    }

    fn apply_settings(&mut self) -> Result<(), RenderError> {
        self.ensure_pipeline(&self.variant_key())?;
        let params = self.frame_params();
        self.frame_params.write(&[params])?;
        self.reset()?;
        Ok(())
    }

    fn build_pipeline(&self, key: &VariantKey) -> Result<RayTracingPipeline, RenderError> {
        let defines = &key.defines;
        let raygen = self.sources.compile(key.raygen, Stage::RayGen, defines)?;
        let miss_path = self.sources.compile("miss_path.rmiss.glsl", Stage::Miss, defines)?;
        let miss_shadow = self.sources.compile("miss_shadow.rmiss.glsl", Stage::Miss, defines)?;
        let closest_hit = self.sources.compile("closest_hit.rchit.glsl", Stage::ClosestHit, defines)?;
        let misses: [&[u32]; 2] = [&miss_path, &miss_shadow];
        Ok(RayTracingPipeline::new(
            &self.layout,
            &RayTracingShaders { raygen: &raygen, misses: &misses, closest_hit: &closest_hit },
        )?)
    }

    /// Recompiles every cached shader variant from the sources (after editing them).
    /// On a compile error nothing changes: the old sources and pipelines stay in use.
    pub fn reload_shaders(&mut self, sources: ShaderSources) -> Result<(), RenderError> {
        let old = std::mem::replace(&mut self.sources, sources);
        let key = self.variant_key();
        let pipeline = match self.build_pipeline(&key) {
            Ok(p) => p,
            Err(e) => {
                self.sources = old;
                return Err(e);
            }
        };
        self.pipelines.clear();
        self.pipelines.insert(key, pipeline);
        self.reset()
    }

    fn frame_params(&self) -> GpuFrameParams {
        let s = &self.settings;
        let (forward, right, up) = self.camera.basis().unwrap_or((-glam::Vec3::Z, glam::Vec3::X, glam::Vec3::Y));
        let EnvironmentParams { color: env_color, scale: env_scale, width: env_width, height: env_height } =
            self.environment;
        GpuFrameParams {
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
            light_count: self.light_count,
            light_sampler: s.light_sampler.gpu_value(),
            triangle_sampling: match s.triangle_sampling {
                TriangleSampling::Area => 0,
                TriangleSampling::SolidAngle => 1,
            },
            mis_heuristic: s.mis_heuristic.gpu_value(),
            offset_mode: match s.offset_mode {
                OffsetMode::Fixed => 0,
                OffsetMode::Robust => 1,
            },
            environment_light: self.environment_light,
            min_light_cos: MIN_LIGHT_COS,
            debug_light_pdf_scale: s.debug_light_pdf_scale,
        }
    }

    /// Test entry point: runs `routine` of `shaders/twin_tests.rgen.glsl` (e.g. "COSINE",
    /// see that file) over `count` launches with parameter `parameter`, and returns the 8
    /// floats each launch wrote, for comparison with the CPU twins. Resets accumulation.
    pub fn run_shader_twin(&mut self, routine: &str, parameter: u32, count: u32) -> Result<Vec<[f32; 8]>, RenderError> {
        let mut defines = self.variant_key().defines;
        defines.push((format!("TWIN_{routine}"), "1".into()));
        let key = VariantKey { raygen: TWIN_RAYGEN, defines };
        self.ensure_pipeline(&key)?;
        // Launch i is (i mod width, i / width) of a 2D launch within the resolution limit.
        let mut s = self.settings.clone();
        s.width = count.clamp(1, 4096);
        s.height = count.div_ceil(s.width);
        let (w, h) = (s.width, s.height);
        self.set_settings(s)?;
        let push = GpuPassConstants { first_sample: parameter, sample_count: 1 };
        let pipeline = &self.pipelines[&key];
        let descriptors = &self.descriptors;
        self.device.submit_and_wait(|rec| rec.trace_rays(pipeline, descriptors, bytemuck::bytes_of(&push), w, h))?;
        let mut out: Vec<[f32; 8]> = self.accumulation.read()?;
        out.truncate(count as usize);
        self.reset()?;
        Ok(out)
    }

    /// Clears accumulation and totals.
    pub fn reset(&mut self) -> Result<(), RenderError> {
        let (accumulation, aovs, light_stats) = (&self.accumulation, &self.aov_accumulation, &self.light_stats);
        self.device.submit_and_wait(|rec| {
            rec.fill_buffer(accumulation, 0);
            rec.fill_buffer(aovs, 0);
            rec.fill_buffer(light_stats, 0);
        })?;
        self.totals = RenderTotals::default();
        Ok(())
    }

    /// Takes one pass of up to `samples_per_pass` samples per pixel (fewer at the end).
    /// Returns the samples taken (0 once complete).
    pub fn render_pass(&mut self) -> Result<u32, RenderError> {
        let remaining = self.settings.spp.saturating_sub(self.totals.spp);
        let count = remaining.min(self.settings.samples_per_pass);
        if count == 0 {
            return Ok(0);
        }
        self.counters.write(&[GpuCounters::default()])?;
        let push = GpuPassConstants { first_sample: self.totals.spp, sample_count: count };
        let pipeline = &self.pipelines[&self.variant_key()];
        let (w, h) = (self.settings.width, self.settings.height);
        let descriptors = &self.descriptors;
        let start = Instant::now();
        self.device.submit_and_wait(|rec| rec.trace_rays(pipeline, descriptors, bytemuck::bytes_of(&push), w, h))?;
        self.totals.render_time += start.elapsed();
        let counters: GpuCounters = self.counters.read::<GpuCounters>()?[0];
        self.totals.spp += count;
        self.totals.nonfinite_samples += counters.nonfinite_samples as u64;
        self.totals.rays_traced += (counters.rays_traced_high as u64) << 32 | counters.rays_traced_low as u64;
        Ok(count)
    }

    /// The current estimate: the mean of the finite samples of each pixel.
    pub fn image(&self) -> Result<Image, RenderError> {
        Ok(self.image_with_variance()?.0)
    }

    /// The mean image and the per-pixel sample variance of the radiance (unbiased, n − 1;
    /// 0 where fewer than 2 samples). The variance of a pixel's mean is variance / spp.
    pub fn image_with_variance(&self) -> Result<(Image, Image), RenderError> {
        let main: Vec<[f32; 4]> = self.accumulation.read()?;
        let (mut mean, mut var) = (Vec::with_capacity(main.len() / 2), Vec::with_capacity(main.len() / 2));
        for px in main.chunks_exact(2) {
            let (m, m2) = (px[0], px[1]);
            let n = m[3];
            mean.push([m[0], m[1], m[2]]);
            var.push(if n > 1.0 { [m2[0] / (n - 1.0), m2[1] / (n - 1.0), m2[2] / (n - 1.0)] } else { [0.0; 3] });
        }
        let (w, h) = (self.settings.width, self.settings.height);
        Ok((Image { width: w, height: h, pixels: mean }, Image { width: w, height: h, pixels: var }))
    }

    /// Every AOV of the settings, normalised (see `aov::Normalization`), in `Aov` order.
    pub fn aov_layers(&self) -> Result<Vec<AovLayer>, RenderError> {
        use super::aov::{normalize, slots, Aov};
        let (w, h) = (self.settings.width, self.settings.height);
        let main: Vec<[f32; 4]> = self.accumulation.read()?;
        let n: Vec<f32> = main.chunks_exact(2).map(|p| p[0][3]).collect();
        let (mean, variance) = self.image_with_variance()?;
        let slot_list = slots(&self.settings.aovs);
        let per_slot: Vec<[f32; 4]> = if slot_list.is_empty() { Vec::new() } else { self.aov_accumulation.read()? };
        let count = slot_list.len();
        let mut layers = Vec::new();
        let mut aovs = self.settings.aovs.clone();
        aovs.sort();
        aovs.dedup();
        for aov in aovs {
            let rgb = |img: &Image| img.pixels.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect::<Vec<_>>();
            let pixels = match aov {
                Aov::Beauty => rgb(&mean),
                Aov::Variance => rgb(&variance),
                Aov::Spp => n.iter().map(|&c| [c, c, c, 0.0]).collect(),
                Aov::NanInf => main.chunks_exact(2).map(|p| [p[1][3], p[1][3], p[1][3], 0.0]).collect(),
                _ => {
                    let slot =
                        slot_list.iter().find(|(a, _)| *a == aov).expect("every shader AOV has a slot").1 as usize;
                    let sums: Vec<[f32; 4]> = (0..(w * h) as usize).map(|p| per_slot[p * count + slot]).collect();
                    normalize(aov, &sums, &n)
                }
            };
            layers.push(AovLayer { aov, width: w, height: h, pixels });
        }
        Ok(layers)
    }
}
