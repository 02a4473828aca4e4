use super::aov::AovLayer;
use super::gpu_scene::GpuScene;
use super::probe::{Probe, ProbeRequest};
use super::settings::TraceBackend;
use super::settings::{RenderSettings, ShaderFeatures};
use super::variants::{BuiltPipeline, Kernel, PipelineBuild, VariantKey, QUERY_ENTRY, RAYGEN, TWIN_RAYGEN};
use crate::gpu_types::{
    binding, GpuCounters, GpuFrameParams, GpuLightStats, GpuPassConstants, GpuProbeLightStats, GpuProbeSample,
    GpuProbeVertex, BINDINGS, NO_LIGHT, PROBE_MAX_SAMPLES, PROBE_MAX_VERTICES,
};
use crate::lights::LightList;
use crate::output::Image;
use crate::scene::{Camera, Environment, Scene};
use crate::shaders::{ShaderError, ShaderSources};
use crate::vk::{
    Buffer, BufferUsage, DescriptorLayout, DescriptorSet, Device, MemoryLocation, TimestampQueries, VkError,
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
    /// Device time of the passes (timestamp queries; zero where the queue has none).
    pub gpu_time: Duration,
    /// Samples taken over all pixels (a band pass takes fewer than width × height).
    pub pixel_samples: u64,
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

/// `GpuPassConstants::restir_phase` (the shaders' `RESTIR_PHASE_*`): the integrator alone
/// (the probe, reading the last pass's reservoirs), or one of the two launches of a sample.
const RESTIR_PHASE_SHADE: u32 = 0;
const RESTIR_PHASE_INITIAL: u32 = 1;
const RESTIR_PHASE_SPATIAL: u32 = 2;

/// The part of a renderer that another renderer of the same scene can share (compare mode):
/// the scene on the device and the layout every variant is built against.
struct SharedScene {
    gpu: GpuScene,
    layout: Arc<DescriptorLayout>,
    features: ShaderFeatures,
    environment: EnvironmentParams,
    light_count: u32,
    environment_light: u32,
    light_first_infinite: u32,
    /// The scene's render origin (world f64): added back to the `position` AOV.
    origin: glam::DVec3,
}

/// A trace-only kernel of the bench (see `shaders/lib/trace_bench.glsl`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TraceKernel {
    /// One camera ray per sample.
    Primary,
    /// A camera ray, then cosine-distributed bounces up to `max_bounces`.
    Incoherent,
    /// A camera ray, then 4 shadow rays (terminate on first hit) to sampled light points.
    Shadow,
    /// The `mis` integrator's ray mix without shading: per vertex one shadow ray and one bounce.
    MisMix,
}

impl TraceKernel {
    pub const ALL: [TraceKernel; 4] =
        [TraceKernel::Primary, TraceKernel::Incoherent, TraceKernel::Shadow, TraceKernel::MisMix];

    fn define(self) -> &'static str {
        match self {
            TraceKernel::Primary => "TRACE_PRIMARY",
            TraceKernel::Incoherent => "TRACE_INCOHERENT",
            TraceKernel::Shadow => "TRACE_SHADOW",
            TraceKernel::MisMix => "TRACE_MIS_MIX",
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            TraceKernel::Primary => "primary",
            TraceKernel::Incoherent => "incoherent",
            TraceKernel::Shadow => "shadow",
            TraceKernel::MisMix => "mis-mix",
        }
    }
}

/// What a trace-only launch did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceMeasurement {
    pub rays: u64,
    pub wall: Duration,
    pub gpu: Option<Duration>,
}

impl TraceMeasurement {
    /// Rays per second, by device time where there is one.
    pub fn rays_per_second(&self) -> f64 {
        self.rays as f64 / self.gpu.unwrap_or(self.wall).as_secs_f64().max(1e-12)
    }
}

/// What one launch did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassReport {
    /// Rows of the image the launch covered (the whole height, or a band).
    pub rows: u32,
    /// Samples each covered pixel took.
    pub samples_per_pixel: u32,
    /// Completed samples per pixel added to `RenderTotals::spp` (a band adds 1 when it
    /// finishes a sweep of the image).
    pub spp_completed: u32,
    pub pixel_samples: u64,
    pub rays: u64,
    pub nonfinite_samples: u64,
    /// Submission to completion, on the host.
    pub wall: Duration,
    /// Device time of the launch from timestamp queries (`None` where the queue has none).
    pub gpu: Option<Duration>,
}

/// A scene on the device plus accumulation state; see the module docs.
pub struct Renderer {
    device: Arc<Device>,
    shared: Arc<SharedScene>,
    camera: Camera,
    settings: RenderSettings,
    sources: ShaderSources,
    sources_generation: u64,
    descriptors: DescriptorSet,
    pipelines: HashMap<VariantKey, Arc<Kernel>>,
    frame_params: Buffer,
    accumulation: Buffer,
    /// `error_estimate`: half 0's mean and count per pixel (16 bytes otherwise).
    half_accumulation: Buffer,
    aov_accumulation: Buffer,
    /// ReSTIR's reservoirs (three planes of `GpuReservoir` per pixel) while it runs; 16
    /// bytes otherwise.
    reservoirs: Buffer,
    /// ReSTIR's camera-ray hits (one `GpuPathPayload` per pixel: the initial phase traces the
    /// ray, the integrator reads it) while it runs; 16 bytes otherwise.
    primary_hits: Buffer,
    light_stats: Buffer,
    counters: Buffer,
    probe_samples: Buffer,
    probe_vertices: Buffer,
    probe_light_stats: Buffer,
    timestamps: Option<TimestampQueries>,
    totals: RenderTotals,
    /// First row of the next band of a sweep in progress (0: no sweep in progress).
    row_cursor: u32,
    /// The camera ReSTIR's history plane was written from, when the camera has moved since
    /// (`set_camera`); `None` when the history belongs to the current camera or is dropped.
    restir_history_camera: Option<Camera>,
    /// Where sample 0 sits in its ReSTIR chain (carried on across camera moves).
    restir_chain_offset: u32,
}

/// What a merge of sample ranges needs beside the layers (`Renderer::merge_data`).
pub struct MergeData {
    /// Per counted AOV (`PerEvent`, `ClassFractions`), its count per pixel.
    pub counts: Vec<(super::aov::Aov, Vec<f32>)>,
    /// With `error_estimate`: half 0's mean (RGB) and count (A) per pixel.
    pub half: Option<Vec<[f32; 4]>>,
}

impl Renderer {
    pub fn new(
        device: &Arc<Device>,
        scene: &Scene,
        settings: RenderSettings,
        sources: ShaderSources,
    ) -> Result<Renderer, RenderError> {
        Self::with_light_list(device, scene, &LightList::build(scene), settings, sources)
    }

    /// `new` with the light list given (tests plant errors in one: a light left in the surface
    /// it lies in, the tree's powers unscaled).
    pub fn with_light_list(
        device: &Arc<Device>,
        scene: &Scene,
        light_list: &LightList,
        settings: RenderSettings,
        sources: ShaderSources,
    ) -> Result<Renderer, RenderError> {
        settings.validate().map_err(RenderError::Settings)?;
        Self::check_device_support(device, &settings)?;
        let gpu = GpuScene::upload(device, scene, light_list)?;
        let bindings: Vec<_> = BINDINGS.iter().map(|&(_, b, k)| (b, k)).collect();
        let layout = DescriptorLayout::with_textures(
            device,
            &bindings,
            std::mem::size_of::<GpuPassConstants>() as u32,
            gpu.textures.len(),
        )?;
        let shared = Arc::new(SharedScene {
            gpu,
            layout,
            features: ShaderFeatures::of(scene),
            environment: EnvironmentParams::of(&scene.environment),
            light_count: light_list.lights.len() as u32,
            environment_light: light_list.environment_index.map_or(NO_LIGHT, |i| i as u32),
            light_first_infinite: light_list.first_infinite() as u32,
            origin: scene.origin,
        });
        Self::with_shared(device, shared, scene.camera_or_default(), settings, sources, HashMap::new())
    }

    /// A second renderer of the same scene (shared on the device: nothing is uploaded or
    /// built again) with its own settings and accumulation, starting from this one's camera,
    /// shader sources and compiled variants.
    pub fn sharing(&self, settings: RenderSettings) -> Result<Renderer, RenderError> {
        settings.validate().map_err(RenderError::Settings)?;
        Self::check_device_support(&self.device, &settings)?;
        let mut r = Self::with_shared(
            &self.device,
            self.shared.clone(),
            self.camera.clone(),
            settings,
            self.sources.clone(),
            self.pipelines.clone(),
        )?;
        r.sources_generation = self.sources_generation;
        Ok(r)
    }

    fn with_shared(
        device: &Arc<Device>,
        shared: Arc<SharedScene>,
        camera: Camera,
        settings: RenderSettings,
        sources: ShaderSources,
        pipelines: HashMap<VariantKey, Arc<Kernel>>,
    ) -> Result<Renderer, RenderError> {
        let host_buffer = |size: usize, name: &str| {
            Buffer::new(device, size as u64, BufferUsage::STORAGE_BUFFER, MemoryLocation::CpuToGpu, name)
        };
        let device_buffer = |size: usize, name: &str| {
            Buffer::new(
                device,
                size as u64,
                BufferUsage::STORAGE_BUFFER | BufferUsage::TRANSFER_DST | BufferUsage::TRANSFER_SRC,
                MemoryLocation::GpuOnly,
                name,
            )
        };
        let lights = shared.light_count.max(1) as usize;
        let descriptors = DescriptorSet::new(&shared.layout)?;
        let mut renderer = Renderer {
            device: device.clone(),
            camera,
            frame_params: host_buffer(std::mem::size_of::<GpuFrameParams>(), "frame params")?,
            counters: host_buffer(std::mem::size_of::<GpuCounters>(), "counters")?,
            accumulation: Self::make_accumulation(device, &settings)?,
            half_accumulation: Self::make_half_accumulation(device, &settings)?,
            aov_accumulation: Self::make_aov_accumulation(device, &settings)?,
            reservoirs: Self::make_reservoirs(device, &settings)?,
            primary_hits: Self::make_primary_hits(device, &settings)?,
            light_stats: device_buffer(std::mem::size_of::<GpuLightStats>() * lights, "light stats")?,
            probe_samples: device_buffer(
                std::mem::size_of::<GpuProbeSample>() * PROBE_MAX_SAMPLES as usize,
                "probe samples",
            )?,
            probe_vertices: device_buffer(
                std::mem::size_of::<GpuProbeVertex>() * (PROBE_MAX_SAMPLES * PROBE_MAX_VERTICES) as usize,
                "probe vertices",
            )?,
            probe_light_stats: device_buffer(std::mem::size_of::<GpuProbeLightStats>() * lights, "probe light stats")?,
            timestamps: TimestampQueries::new(device, 2)?,
            shared,
            settings,
            sources,
            sources_generation: 0,
            descriptors,
            pipelines,
            totals: RenderTotals::default(),
            row_cursor: 0,
            restir_history_camera: None,
            restir_chain_offset: 0,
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

    /// Three planes of reservoirs per pixel under ReSTIR (initial and temporal, spatial, the
    /// history the next sample reuses), nothing otherwise.
    fn make_reservoirs(device: &Arc<Device>, s: &RenderSettings) -> Result<Buffer, VkError> {
        let size = if s.uses_restir() {
            3 * s.width as u64 * s.height as u64 * std::mem::size_of::<crate::gpu_types::GpuReservoir>() as u64
        } else {
            16
        };
        Buffer::new(
            device,
            size,
            BufferUsage::STORAGE_BUFFER | BufferUsage::TRANSFER_SRC,
            MemoryLocation::GpuOnly,
            "reservoirs",
        )
    }

    /// One camera-ray hit per pixel under ReSTIR, nothing otherwise.
    fn make_primary_hits(device: &Arc<Device>, s: &RenderSettings) -> Result<Buffer, VkError> {
        let size = if s.uses_restir() {
            s.width as u64 * s.height as u64 * std::mem::size_of::<crate::gpu_types::GpuPathPayload>() as u64
        } else {
            16
        };
        Buffer::new(device, size, BufferUsage::STORAGE_BUFFER, MemoryLocation::GpuOnly, "ReSTIR primary hits")
    }

    /// `error_estimate`: one vec4 per pixel (half 0's running mean of L, its n).
    fn make_half_accumulation(device: &Arc<Device>, s: &RenderSettings) -> Result<Buffer, VkError> {
        let size = if s.error_estimate { s.width as u64 * s.height as u64 * 16 } else { 16 };
        Buffer::new(
            device,
            size,
            BufferUsage::STORAGE_BUFFER | BufferUsage::TRANSFER_DST | BufferUsage::TRANSFER_SRC,
            MemoryLocation::GpuOnly,
            "half accumulation",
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
        let scene = &self.shared.gpu;
        d.write_acceleration_structure(binding::TLAS, &scene.tlas)?;
        d.write_buffer(binding::FRAME_PARAMS, &self.frame_params)?;
        d.write_buffer(binding::INSTANCES, &scene.instances)?;
        d.write_buffer(binding::MATERIALS, &scene.materials)?;
        d.write_buffer(binding::ENVIRONMENT, &scene.environment)?;
        d.write_buffer(binding::COUNTERS, &self.counters)?;
        d.write_buffer(binding::LIGHTS, &scene.lights)?;
        d.write_buffer(binding::LIGHT_ALIAS, &scene.light_alias)?;
        d.write_buffer(binding::LIGHT_TREE_NODES, &scene.light_tree_nodes)?;
        d.write_buffer(binding::LIGHT_TREE_TRAILS, &scene.light_tree_trails)?;
        d.write_buffer(binding::ENVIRONMENT_CDF, &scene.environment_cdf)?;
        d.write_buffer(binding::LIGHT_STATS, &self.light_stats)?;
        d.write_buffer(binding::PROBE_SAMPLES, &self.probe_samples)?;
        d.write_buffer(binding::PROBE_VERTICES, &self.probe_vertices)?;
        d.write_buffer(binding::PROBE_LIGHT_STATS, &self.probe_light_stats)?;
        d.write_textures(binding::TEXTURES, &scene.textures.bindings())?;
        Ok(())
    }

    const NO_FLOAT_ATOMICS: &'static str =
        "per-light statistics need VK_EXT_shader_atomic_float (shaderBufferFloat32AtomicAdd), which this device lacks";

    /// Settings that need optional device features.
    fn check_device_support(device: &Device, s: &RenderSettings) -> Result<(), RenderError> {
        if s.light_stats && !device.info.float_atomic_add {
            return Err(RenderError::Settings(Self::NO_FLOAT_ATOMICS.into()));
        }
        s.backend.resolve(&device.info).map_err(RenderError::Settings)?;
        Ok(())
    }

    /// Per-light NEE statistics since the last reset (zeros unless `settings.light_stats`).
    pub fn light_stats(&self) -> Result<Vec<GpuLightStats>, RenderError> {
        let mut v: Vec<GpuLightStats> = self.light_stats.read()?;
        v.truncate(self.shared.light_count as usize);
        Ok(v)
    }

    pub fn device(&self) -> &Arc<Device> {
        &self.device
    }

    pub fn settings(&self) -> &RenderSettings {
        &self.settings
    }

    pub fn features(&self) -> ShaderFeatures {
        self.shared.features
    }

    pub fn totals(&self) -> RenderTotals {
        self.totals
    }

    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    pub fn sources(&self) -> &ShaderSources {
        &self.sources
    }

    /// Whether `settings.spp` samples are accumulated.
    pub fn is_complete(&self) -> bool {
        self.totals.spp >= self.settings.spp
    }

    /// Renders from `camera` from now on; resets accumulation.
    pub fn set_camera(&mut self, camera: Camera) -> Result<(), RenderError> {
        if camera == self.camera {
            return Ok(());
        }
        if camera.basis().is_none() || !(camera.vfov > 0.0 && camera.vfov < 180.0) || !camera.from.is_finite() {
            return Err(RenderError::Settings(format!("camera {camera:?} cannot form a view")));
        }
        // ReSTIR's history survives the move: the next sample finds it at the reprojected
        // pixel, and its chain carries on. Without a sample at the old camera the history
        // plane still holds what it held (from an older camera, or nothing: then the chain
        // offset is 0 and sample 0 starts a chain).
        if self.totals.spp > 0 {
            self.restir_history_camera = Some(self.camera.clone());
            self.restir_chain_offset = (self.restir_chain_offset + self.totals.spp) % self.settings.restir.chain.max(1);
        }
        self.camera = camera;
        self.apply_settings()
    }

    /// Changes settings between passes. Any change resets accumulation; a new resolution
    /// reallocates it; a new shader variant is compiled on first use and cached (see
    /// [`Renderer::pipeline_build`] to compile it elsewhere first).
    pub fn set_settings(&mut self, settings: RenderSettings) -> Result<(), RenderError> {
        if settings == self.settings {
            return Ok(());
        }
        settings.validate().map_err(RenderError::Settings)?;
        Self::check_device_support(&self.device, &settings)?;
        // Compile the variant first: if that fails, the renderer stays as it was.
        self.ensure_pipeline(&self.variant_key(&settings))?;
        let old = std::mem::replace(&mut self.settings, settings);
        // Any other change starts ReSTIR's chains afresh (sample 0 drops the history).
        self.restir_history_camera = None;
        self.restir_chain_offset = 0;
        let resized = (self.settings.width, self.settings.height) != (old.width, old.height);
        let aov_resized = resized || super::aov::slots(&self.settings.aovs).len() != super::aov::slots(&old.aovs).len();
        if resized {
            self.accumulation = Self::make_accumulation(&self.device, &self.settings)?;
        }
        if resized || self.settings.error_estimate != old.error_estimate {
            self.half_accumulation = Self::make_half_accumulation(&self.device, &self.settings)?;
        }
        if aov_resized {
            self.aov_accumulation = Self::make_aov_accumulation(&self.device, &self.settings)?;
        }
        if resized || self.settings.uses_restir() != old.uses_restir() {
            self.reservoirs = Self::make_reservoirs(&self.device, &self.settings)?;
            self.primary_hits = Self::make_primary_hits(&self.device, &self.settings)?;
        }
        self.apply_settings()
    }

    /// The trace path `settings` take on this device (checked by `check_device_support`
    /// before any settings are taken).
    pub fn trace_backend(&self, settings: &RenderSettings) -> TraceBackend {
        settings.backend.resolve(&self.device.info).unwrap_or(TraceBackend::Pipeline)
    }

    /// The shader defines of `settings` on this scene.
    fn variant_key(&self, settings: &RenderSettings) -> VariantKey {
        let features = if settings.all_features { ShaderFeatures::everything() } else { self.shared.features };
        let mut defines: Vec<(String, String)> =
            features.enabled_defines().into_iter().map(|d| (d.to_string(), "1".to_string())).collect();
        defines.push((settings.integrator.define().to_string(), "1".to_string()));
        defines.extend(super::aov::defines(&settings.aovs));
        if settings.light_stats {
            defines.push(("LIGHT_STATS".into(), "1".into()));
        }
        if settings.uses_restir() {
            defines.push(("RESTIR".into(), "1".into()));
        }
        let backend = self.trace_backend(settings);
        let entry = if backend == TraceBackend::Query { QUERY_ENTRY } else { RAYGEN };
        VariantKey { entry, backend, defines }
    }

    /// The probe variant of the current settings: the integrator and scene features, no AOVs
    /// or light statistics (a probe writes only the probe buffers).
    fn probe_key(&self) -> VariantKey {
        let plain = RenderSettings { aovs: Vec::new(), light_stats: false, ..self.settings.clone() };
        let mut key = self.variant_key(&plain);
        key.defines.push(("PROBE".into(), "1".into()));
        key
    }

    fn build_for(&self, key: VariantKey) -> PipelineBuild {
        PipelineBuild {
            key,
            sources: self.sources.clone(),
            generation: self.sources_generation,
            reload: false,
            layout: self.shared.layout.clone(),
        }
    }

    /// The build `settings` need before [`Renderer::set_settings`] can apply them without
    /// compiling, or `None` if their variant is ready.
    pub fn pipeline_build(&self, settings: &RenderSettings) -> Option<PipelineBuild> {
        let key = self.variant_key(settings);
        (!self.pipelines.contains_key(&key)).then(|| self.build_for(key))
    }

    /// The build [`Renderer::probe`] needs, or `None` if it is ready.
    pub fn probe_pipeline_build(&self) -> Option<PipelineBuild> {
        let key = self.probe_key();
        (!self.pipelines.contains_key(&key)).then(|| self.build_for(key))
    }

    /// A build of the current variant from new shader sources (a reload).
    pub fn reload_build(&self, sources: ShaderSources) -> PipelineBuild {
        PipelineBuild {
            key: self.variant_key(&self.settings),
            sources,
            generation: self.sources_generation,
            reload: true,
            layout: self.shared.layout.clone(),
        }
    }

    /// Adds a pipeline built elsewhere. A reload replaces the sources and every cached variant
    /// (and resets accumulation); a plain variant is cached. Returns false (and changes
    /// nothing) for a build made from sources that a reload has replaced since.
    pub fn install_pipeline(&mut self, built: BuiltPipeline) -> Result<bool, RenderError> {
        if built.generation != self.sources_generation {
            return Ok(false);
        }
        if built.reload {
            self.sources = built.sources;
            self.sources_generation += 1;
            self.pipelines.clear();
            self.pipelines.insert(built.key, built.pipeline);
            self.reset()?;
        } else {
            self.pipelines.entry(built.key).or_insert(built.pipeline);
        }
        Ok(true)
    }

    fn ensure_pipeline(&mut self, key: &VariantKey) -> Result<(), RenderError> {
        if !self.pipelines.contains_key(key) {
            let built = self.build_for(key.clone()).run()?;
            self.install_pipeline(built)?;
        }
        Ok(())
    }

    fn apply_settings(&mut self) -> Result<(), RenderError> {
        self.ensure_pipeline(&self.variant_key(&self.settings))?;
        let params = self.frame_params();
        self.frame_params.write(&[params])?;
        self.clear_accumulation()
    }

    /// Recompiles the current variant from `sources` and drops every other cached variant
    /// (after editing the shaders). On a compile error nothing changes: the old sources and
    /// pipelines stay in use.
    pub fn reload_shaders(&mut self, sources: ShaderSources) -> Result<(), RenderError> {
        let built = self.reload_build(sources).run()?;
        self.install_pipeline(built)?;
        Ok(())
    }

    fn frame_params(&self) -> GpuFrameParams {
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

    /// Test entry point: runs `routine` of `shaders/twin_tests.rgen.glsl` (e.g. "COSINE",
    /// see that file) over `count` launches with parameter `parameter`, and returns the 8
    /// floats each launch wrote, for comparison with the CPU twins. Resets accumulation.
    pub fn run_shader_twin(&mut self, routine: &str, parameter: u32, count: u32) -> Result<Vec<[f32; 8]>, RenderError> {
        let mut defines = self.variant_key(&self.settings).defines;
        defines.push((format!("TWIN_{routine}"), "1".into()));
        let key = VariantKey { entry: TWIN_RAYGEN, backend: TraceBackend::Pipeline, defines };
        self.ensure_pipeline(&key)?;
        // Launch i is (i mod width, i / width) of a 2D launch within the resolution limit.
        let mut s = self.settings.clone();
        s.width = count.clamp(1, 4096);
        s.height = count.div_ceil(s.width);
        let (w, h) = (s.width, s.height);
        self.set_settings(s)?;
        let push = GpuPassConstants { first_sample: parameter, sample_count: 1, ..Default::default() };
        let pipeline = &self.pipelines[&key];
        let descriptors = &self.descriptors;
        self.device.submit_and_wait(|rec| pipeline.record_launch(rec, descriptors, &push, w, h))?;
        let mut out: Vec<[f32; 8]> = self.accumulation.read()?;
        out.truncate(count as usize);
        self.reset()?;
        Ok(out)
    }

    /// Clears accumulation and totals, and starts ReSTIR's chains over (sample 0 drops the
    /// history).
    pub fn reset(&mut self) -> Result<(), RenderError> {
        let moved = self.restir_history_camera.take().is_some();
        if moved || std::mem::take(&mut self.restir_chain_offset) != 0 {
            let params = self.frame_params();
            self.frame_params.write(&[params])?;
        }
        self.clear_accumulation()
    }

    /// Clears accumulation and totals.
    fn clear_accumulation(&mut self) -> Result<(), RenderError> {
        let (accumulation, aovs, light_stats) = (&self.accumulation, &self.aov_accumulation, &self.light_stats);
        let half = &self.half_accumulation;
        self.device.submit_and_wait(|rec| {
            rec.fill_buffer(accumulation, 0);
            rec.fill_buffer(half, 0);
            rec.fill_buffer(aovs, 0);
            rec.fill_buffer(light_stats, 0);
        })?;
        self.totals = RenderTotals::default();
        self.row_cursor = 0;
        Ok(())
    }

    /// Takes one pass of up to `samples_per_pass` samples per pixel (fewer at the end) over
    /// the whole image (finishing a sweep of bands first, if one is in progress). Returns the
    /// samples per pixel completed (0 once complete).
    pub fn render_pass(&mut self) -> Result<u32, RenderError> {
        let report = self.render_rows(self.settings.height, self.settings.samples_per_pass)?;
        Ok(report.map_or(0, |r| r.spp_completed))
    }

    /// One launch of at most `max_rows` rows. With `max_rows` ≥ the height and no sweep in
    /// progress it covers the image with up to `samples` samples per pixel; otherwise it takes
    /// one sample in the next band of rows of a sweep, so that a pass can be shorter than one
    /// sample of the whole image (the inspector's frame budget on slow devices). `None` once
    /// `settings.spp` is reached.
    pub fn render_rows(&mut self, max_rows: u32, samples: u32) -> Result<Option<PassReport>, RenderError> {
        let remaining = self.settings.spp.saturating_sub(self.totals.spp);
        if remaining == 0 {
            return Ok(None);
        }
        let (w, h) = (self.settings.width, self.settings.height);
        // ReSTIR reuses neighbours' reservoirs of the same sample: whole images only.
        let restir = self.settings.uses_restir();
        let (first_row, rows, count) = if (self.row_cursor == 0 && max_rows >= h) || restir {
            (0, h, remaining.min(samples.max(1)))
        } else {
            (self.row_cursor, max_rows.clamp(1, h - self.row_cursor), 1)
        };
        self.counters.write(&[GpuCounters::default()])?;
        let push = GpuPassConstants {
            first_sample: self.settings.first_sample + self.totals.spp,
            sample_count: count,
            pixel_offset: [0, first_row],
            ..Default::default()
        };
        let pipeline = &self.pipelines[&self.variant_key(&self.settings)];
        let descriptors = &self.descriptors;
        let (wall, gpu) = Self::timed(&self.device, self.timestamps.as_ref(), |rec| {
            if restir {
                // Per sample, two launches: the camera ray, initial candidates and temporal reuse
                // (the pixel's own history only), then spatial reuse — which reads neighbours'
                // reservoirs, hence the barrier — with the integrator shading the result.
                for s in 0..count {
                    for phase in [RESTIR_PHASE_INITIAL, RESTIR_PHASE_SPATIAL] {
                        let p = GpuPassConstants {
                            first_sample: push.first_sample + s,
                            sample_count: 1,
                            restir_phase: phase,
                            ..push
                        };
                        pipeline.record_launch(rec, descriptors, &p, w, rows);
                        rec.barrier_all();
                    }
                }
            } else {
                pipeline.record_launch(rec, descriptors, &push, w, rows)
            }
        })?;
        let counters: GpuCounters = self.counters.read::<GpuCounters>()?[0];
        let rays = (counters.rays_traced_high as u64) << 32 | counters.rays_traced_low as u64;
        let spp_completed = if rows == h && first_row == 0 {
            count
        } else {
            self.row_cursor = first_row + rows;
            if self.row_cursor == h {
                self.row_cursor = 0;
                1
            } else {
                0
            }
        };
        self.totals.spp += spp_completed;
        self.totals.render_time += wall;
        self.totals.gpu_time += gpu.unwrap_or_default();
        self.totals.nonfinite_samples += counters.nonfinite_samples as u64;
        self.totals.rays_traced += rays;
        let pixel_samples = w as u64 * rows as u64 * count as u64;
        self.totals.pixel_samples += pixel_samples;
        Ok(Some(PassReport {
            rows,
            samples_per_pixel: count,
            spp_completed,
            pixel_samples,
            rays,
            nonfinite_samples: counters.nonfinite_samples as u64,
            wall,
            gpu,
        }))
    }

    /// Submits `record` between two timestamps and waits: (wall time, device time if the queue
    /// has timestamps).
    fn timed(
        device: &Device,
        timestamps: Option<&TimestampQueries>,
        record: impl FnOnce(&mut crate::vk::Recorder),
    ) -> Result<(Duration, Option<Duration>), RenderError> {
        let start = Instant::now();
        device.submit_and_wait(|rec| {
            if let Some(q) = timestamps {
                rec.reset_queries(q);
                rec.write_timestamp(q, 0);
            }
            record(rec);
            if let Some(q) = timestamps {
                rec.write_timestamp(q, 1);
            }
        })?;
        let wall = start.elapsed();
        let gpu = match timestamps {
            Some(q) => q.seconds_between(0, 1)?.map(Duration::from_secs_f64),
            None => None,
        };
        Ok((wall, gpu))
    }

    /// One launch of a trace-only kernel (`shaders/lib/trace_bench.glsl`) over the image,
    /// `samples` per pixel, through the ray-tracing pipeline or ray queries: what the device's
    /// traversal costs without shading (the bench's ceiling). Accumulation is left alone.
    pub fn trace_benchmark(
        &mut self,
        kernel: TraceKernel,
        backend: TraceBackend,
        samples: u32,
    ) -> Result<TraceMeasurement, RenderError> {
        let mut defines = self.variant_key(&RenderSettings { aovs: Vec::new(), ..self.settings.clone() }).defines;
        defines.retain(|(k, _)| k.starts_with("FEATURE_"));
        defines.push((kernel.define().to_string(), "1".to_string()));
        let (w, h) = (self.settings.width, self.settings.height);
        let push = GpuPassConstants { first_sample: 0, sample_count: samples.max(1), ..Default::default() };
        if backend == TraceBackend::Query && !self.device.info.ray_query {
            return Err(RenderError::Settings("this device has no VK_KHR_ray_query".into()));
        }
        let entry = if backend == TraceBackend::Query { "trace_bench.comp.glsl" } else { "trace_bench.rgen.glsl" };
        let key = VariantKey { entry, backend, defines };
        self.ensure_pipeline(&key)?;
        self.counters.write(&[GpuCounters::default()])?;
        let (pipeline, descriptors) = (&self.pipelines[&key], &self.descriptors);
        let (wall, gpu) = Self::timed(&self.device, self.timestamps.as_ref(), |rec| {
            pipeline.record_launch(rec, descriptors, &push, w, h)
        })?;
        let counters: GpuCounters = self.counters.read::<GpuCounters>()?[0];
        let rays = (counters.rays_traced_high as u64) << 32 | counters.rays_traced_low as u64;
        Ok(TraceMeasurement { rays, wall, gpu })
    }

    /// Device memory of the scene: (BLAS, TLAS, geometry buffers, light tables) in bytes.
    pub fn scene_memory(&self) -> super::gpu_scene::SceneMemory {
        self.shared.gpu.memory()
    }

    /// The global index of the next sample pixel (x, y) will take.
    pub fn next_sample_index(&self, _x: u32, y: u32) -> u32 {
        self.settings.first_sample + self.totals.spp + u32::from(self.row_cursor > 0 && y < self.row_cursor)
    }

    /// Traces `request.stat_samples` samples of one pixel — the ones it will take next —
    /// recording the first `request.detail_samples` vertex by vertex (see `render::probe`).
    /// Accumulation is left alone. Compiles the PROBE variant on first use (see
    /// [`Renderer::probe_pipeline_build`] to do that elsewhere).
    pub fn probe(&mut self, request: &ProbeRequest) -> Result<Probe, RenderError> {
        let (w, h) = (self.settings.width, self.settings.height);
        if request.x >= w || request.y >= h {
            return Err(RenderError::Settings(format!(
                "probe pixel ({}, {}) is outside the {w}×{h} image",
                request.x, request.y
            )));
        }
        if request.stat_samples == 0 {
            return Err(RenderError::Settings("a probe needs at least one sample".into()));
        }
        let key = self.probe_key();
        self.ensure_pipeline(&key)?;
        let first_sample = self.next_sample_index(request.x, request.y);
        let push = GpuPassConstants {
            first_sample,
            sample_count: request.stat_samples,
            pixel_offset: [request.x, request.y],
            probe_detail_samples: request.detail_samples.min(PROBE_MAX_SAMPLES),
            launch_size: [1, 1],
            restir_phase: RESTIR_PHASE_SHADE,
        };
        let pipeline = &self.pipelines[&key];
        let (descriptors, samples, vertices, stats) =
            (&self.descriptors, &self.probe_samples, &self.probe_vertices, &self.probe_light_stats);
        self.device.submit_and_wait(|rec| {
            rec.fill_buffer(samples, 0);
            rec.fill_buffer(vertices, 0);
            rec.fill_buffer(stats, 0);
            pipeline.record_launch(rec, descriptors, &push, 1, 1);
        })?;
        let samples: Vec<GpuProbeSample> = self.probe_samples.read()?;
        let vertices: Vec<GpuProbeVertex> = self.probe_vertices.read()?;
        let mut stats: Vec<GpuProbeLightStats> = self.probe_light_stats.read()?;
        stats.truncate(self.shared.light_count as usize);
        Ok(Probe::decode(request, first_sample, &samples, &vertices, &stats))
    }

    /// Device addresses of the accumulation and AOV buffers and the AOV slots, for drawing
    /// them on the device (the inspector displays them without copying them to the host).
    /// The addresses change when the resolution or the AOV set does.
    pub fn accumulation_addresses(&self) -> (u64, u64, Vec<(super::aov::Aov, u32)>) {
        (self.accumulation.address(), self.aov_accumulation.address(), super::aov::slots(&self.settings.aovs))
    }

    /// A `position` AOV value back in world coordinates (render coordinates + the origin);
    /// pixels the camera ray missed (written as 0) stay 0.
    fn world_position(&self, v: [f32; 4]) -> [f32; 4] {
        if self.shared.origin == glam::DVec3::ZERO || v[..3] == [0.0; 3] {
            return v;
        }
        let w = glam::DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64) + self.shared.origin;
        [w.x as f32, w.y as f32, w.z as f32, v[3]]
    }

    /// Every AOV of the settings at one pixel, normalised as in [`Renderer::aov_layers`].
    pub fn pixel_aovs(&self, x: u32, y: u32) -> Result<Vec<(super::aov::Aov, [f32; 4])>, RenderError> {
        use super::aov::{normalize, slots, Aov};
        let (w, h) = (self.settings.width, self.settings.height);
        if x >= w || y >= h {
            return Ok(Vec::new());
        }
        let pixel = (y * w + x) as usize;
        let main: Vec<[f32; 4]> = self.accumulation.read_range(2 * pixel, 2)?;
        let n = main[0][3];
        let slot_list = slots(&self.settings.aovs);
        let count = slot_list.len();
        let per_slot: Vec<[f32; 4]> =
            if count == 0 { Vec::new() } else { self.aov_accumulation.read_range(pixel * count, count)? };
        let mut aovs = self.settings.aovs.clone();
        aovs.sort();
        aovs.dedup();
        Ok(aovs
            .into_iter()
            .map(|aov| {
                let value = match aov {
                    Aov::Beauty => [main[0][0], main[0][1], main[0][2], 0.0],
                    Aov::Variance if n > 1.0 => {
                        [main[1][0] / (n - 1.0), main[1][1] / (n - 1.0), main[1][2] / (n - 1.0), 0.0]
                    }
                    Aov::Variance => [0.0; 4],
                    Aov::Spp => [n, n, n, 0.0],
                    Aov::NanInf => [main[1][3]; 4],
                    _ => {
                        let slot = slot_list.iter().find(|(a, _)| *a == aov).expect("every shader AOV has a slot").1;
                        let v = normalize(aov, &[per_slot[slot as usize]], &[n])[0];
                        if aov == Aov::Position {
                            self.world_position(v)
                        } else {
                            v
                        }
                    }
                };
                (aov, value)
            })
            .collect())
    }

    /// ReSTIR's reservoirs after the last sample (three planes of width × height: initial
    /// and temporal, spatial — the one shaded —, history); empty unless ReSTIR runs.
    pub fn reservoirs(&self) -> Result<Vec<crate::gpu_types::GpuReservoir>, RenderError> {
        if !self.settings.uses_restir() {
            return Ok(Vec::new());
        }
        Ok(self.reservoirs.read()?)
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

    /// The mean image and each pixel's variance of that mean (sample variance / its own
    /// sample count, which differs by one between pixels during a band sweep).
    pub fn mean_and_error(&self) -> Result<(Image, Image), RenderError> {
        let main: Vec<[f32; 4]> = self.accumulation.read()?;
        let (mut mean, mut err) = (Vec::with_capacity(main.len() / 2), Vec::with_capacity(main.len() / 2));
        for px in main.chunks_exact(2) {
            let n = px[0][3];
            mean.push([px[0][0], px[0][1], px[0][2]]);
            err.push(if n > 1.0 { [0, 1, 2].map(|c| px[1][c] / (n - 1.0) / n) } else { [0.0; 3] });
        }
        let (w, h) = (self.settings.width, self.settings.height);
        Ok((Image { width: w, height: h, pixels: mean }, Image { width: w, height: h, pixels: err }))
    }

    /// The render's own estimate of its relMSE (the bench's measure: mean over pixels and
    /// channels of (x − ref)² / (ref² + 0.01)), without a reference: from the two independent
    /// halves of `error_estimate`, whose means m0, m1 (n0, n1 samples) differ by what the
    /// noise of each makes them differ; Var(mean) ≈ (m0 − m1)² n0 n1 / n², divided by the
    /// mean's square + 0.01. Holds for Sobol and ReSTIR (their halves are independent as whole
    /// sequences and chains, though their samples are not), and assumes no bias. `None` without
    /// `error_estimate`, or while no pixel has samples in both halves (pixels without are
    /// left out).
    pub fn error_estimate(&self) -> Result<Option<super::stop::ErrorEstimate>, RenderError> {
        if !self.settings.error_estimate {
            return Ok(None);
        }
        let main: Vec<[f32; 4]> = self.accumulation.read()?;
        let half: Vec<[f32; 4]> = self.half_accumulation.read()?;
        Ok(super::stop::ErrorEstimate::from_halves(main.chunks_exact(2).map(|p| p[0]).zip(half)))
    }

    /// What a merge of sample ranges needs beside the AOV layers (docs/cluster.md): per AOV
    /// that is a mean over its own events (`PerEvent`) or a fraction of its own total
    /// (`ClassFractions`), that count per pixel; and with `error_estimate`, half 0's mean
    /// and count per pixel.
    pub fn merge_data(&self) -> Result<MergeData, RenderError> {
        use super::aov::{slots, Normalization};
        let slot_list = slots(&self.settings.aovs);
        let per_slot: Vec<[f32; 4]> = if slot_list.is_empty() { Vec::new() } else { self.aov_accumulation.read()? };
        let pixels = (self.settings.width * self.settings.height) as usize;
        let count = slot_list.len();
        let mut counts = Vec::new();
        for &(aov, slot) in &slot_list {
            let of = |p: usize| per_slot[p * count + slot as usize];
            let n: Vec<f32> = match aov.normalization() {
                Normalization::PerEvent => (0..pixels).map(|p| of(p)[3]).collect(),
                Normalization::ClassFractions => (0..pixels).map(|p| of(p).iter().sum()).collect(),
                _ => continue,
            };
            counts.push((aov, n));
        }
        let half = if self.settings.error_estimate { Some(self.half_accumulation.read()?) } else { None };
        Ok(MergeData { counts, half })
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
                    let mut values = normalize(aov, &sums, &n);
                    if aov == Aov::Position {
                        values.iter_mut().for_each(|v| *v = self.world_position(*v));
                    }
                    values
                }
            };
            layers.push(AovLayer { aov, width: w, height: h, pixels });
        }
        Ok(layers)
    }
}
