mod buffers;
mod frame;
mod kernels;
mod probe_launch;
mod readback;
mod reorder;
mod variant_cache;

use frame::EnvironmentParams;
pub use kernels::{TraceKernel, TraceMeasurement};
pub use reorder::{CoherenceKey, ReorderMeasurement};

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
use crate::image::Image;
use crate::lights::LightList;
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

use crate::gpu_types::{RESTIR_PHASE_INITIAL, RESTIR_PHASE_SHADE, RESTIR_PHASE_SPATIAL};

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

    fn bind_all(&mut self) -> Result<(), VkError> {
        let d = &mut self.descriptors;
        let scene = &self.shared.gpu;
        d.write_acceleration_structure(binding::TLAS, &scene.tlas)?;
        d.write_buffer(binding::FRAME_PARAMS, &self.frame_params)?;
        d.write_buffer(binding::COUNTERS, &self.counters)?;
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
        s.trace_backend_on(&device.info).map_err(RenderError::Settings)?;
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

    fn apply_settings(&mut self) -> Result<(), RenderError> {
        self.ensure_pipeline(&self.variant_key(&self.settings))?;
        let params = self.frame_params();
        self.frame_params.write(&[params])?;
        self.clear_accumulation()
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

    /// Takes one pass of up to `samples_per_launch()` samples per pixel (fewer at the end) over
    /// the whole image (finishing a sweep of bands first, if one is in progress). Returns the
    /// samples per pixel completed (0 once complete).
    pub fn render_pass(&mut self) -> Result<u32, RenderError> {
        let report = self.render_rows(self.settings.height, self.settings.samples_per_launch())?;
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

    /// Device memory of the scene: (BLAS, TLAS, geometry buffers, light tables) in bytes.
    pub fn scene_memory(&self) -> super::gpu_scene::SceneMemory {
        self.shared.gpu.memory()
    }

    /// The global index of the next sample pixel (x, y) will take.
    pub fn next_sample_index(&self, _x: u32, y: u32) -> u32 {
        self.settings.first_sample + self.totals.spp + u32::from(self.row_cursor > 0 && y < self.row_cursor)
    }
}
