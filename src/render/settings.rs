use crate::lights::LightSamplerKind;
use crate::sampling::mis::MisHeuristic;
use crate::sampling::sobol::SamplerKind;
use crate::scene::{RenderConfig, Scene};
pub use crate::setting::switches::{
    OffsetMode, RestirMode, RestirVisibility, RestirWeights, ShadowEnd, TriangleSampling,
};
use crate::setting::SettingsTable;
use crate::{setting_enum, settings_struct};

setting_enum! {
    /// Which estimator the shaders run (`--integrator`). Each is its own shader variant
    /// ([`Integrator::define`]).
    pub enum Integrator {
        /// Pure path tracing: emission counts only when a path hits an emitter or escapes.
        Bsdf = "bsdf",
        /// NEE at every non-delta vertex; emission found by BSDF rays is never counted after the
        /// camera vertex (the classic "count emission only at the camera vertex" fix of double
        /// counting): biased, misses mirror reflections of lights.
        Nee = "nee",
        /// NEE plus all emission found by BSDF rays, unweighted: the double-counting mistake,
        /// kept on purpose for debugging. WRONG by design (≈ twice the direct light).
        NeeBsdf = "nee+bsdf",
        /// One NEE and one BSDF sample per vertex combined by MIS (`--mis-heuristic`).
        Mis = "mis",
    }
}

impl Integrator {
    /// The shader variant's `#define` (the integrator is compiled in, not read from a uniform).
    pub fn define(self) -> &'static str {
        match self {
            Integrator::Bsdf => "INTEGRATOR_BSDF",
            Integrator::Nee => "INTEGRATOR_NEE",
            Integrator::NeeBsdf => "INTEGRATOR_NEE_BSDF",
            Integrator::Mis => "INTEGRATOR_MIS",
        }
    }
}

/// A light sampler NEE can run by itself (ReSTIR's candidates and later vertices need one).
fn is_plain_light_sampler(kind: &LightSamplerKind) -> bool {
    *kind != LightSamplerKind::Restir
}

settings_struct! {
    /// ReSTIR DI at primary hits (`--light-sampler restir`; Bitterli et al. 2020).
    #[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
    pub struct RestirSettings {
        pub mode: RestirMode = RestirMode::Unbiased
            => key "restir_mode", shader restir_mode, help "light_sampler restir: unbiased (weights that account for visibility) or biased (1/M)";
        /// The unbiased mode's MIS weights (the biased mode's are 1/M).
        pub weights: RestirWeights = RestirWeights::Z
            => key "restir_weights", shader restir_weights, help "light_sampler restir, unbiased mode: the MIS weights of the combined reservoirs, z (1/Z) or balance (their targets as densities, Bitterli eq. 22)";
        /// Where visibility enters: reservoirs and their combination, or only the final shading.
        pub visibility: RestirVisibility = RestirVisibility::Reuse
            => key "restir_visibility", shader restir_visibility, help "light_sampler restir: where visibility enters, reuse (every reservoir keeps only samples its surface sees; the unbiased weights trace a shadow ray per combined reservoir) or shading (unshadowed targets, one shadow ray for the shaded sample)";
        /// Initial candidates per pixel and sample, drawn from `source`.
        pub candidates: u32 = 16
            => key "restir_candidates", shader restir_candidates, help "light_sampler restir: initial candidates per pixel and sample",
               check |v| (1..=1024).contains(v), "must be in 1..=1024";
        /// The light sampler the initial candidates come from (uniform, power or tree; the
        /// issue's design and the default: power).
        pub source: LightSamplerKind = LightSamplerKind::Power
            => key "restir_source", shader restir_source, help "light_sampler restir: the light sampler the initial candidates come from (uniform, power or tree)",
               check is_plain_light_sampler, "must be uniform, power or tree";
        /// Spatial neighbours combined per pixel (0: no spatial reuse).
        pub neighbours: u32 = 3
            => key "restir_neighbours", shader restir_neighbours, help "light_sampler restir: spatial neighbours (0 = no spatial reuse, at most 8)",
               check |v| *v <= RESTIR_MAX_NEIGHBOURS, "must be at most 8";
        /// Radius (pixels) the neighbours are drawn in; `None`: auto, [`RestirSettings::AUTO_RADIUS`]
        /// of the image's smaller side (`radius_pixels`).
        pub radius: Option<f32> = None
            => key "restir_radius", help "light_sampler restir: spatial radius in pixels, or auto: 4 % of the image's smaller side, at least 1.5 px",
               check |v| v.is_none_or(|r| r.is_finite() && r >= 1.0), "must be finite and >= 1 pixel (or auto)";
        /// Temporal reuse: the previous sample's reservoir at the pixel, its M clamped to this
        /// many times the new reservoir's (0: no temporal reuse).
        pub history: u32 = 20
            => key "restir_history", shader restir_history, help "light_sampler restir: temporal history clamp, × M (0 = no temporal reuse)";
        /// Samples per independent chain: the history is dropped every this many samples, so
        /// chains are independent of each other (docs/next-event-estimation.md, "ReSTIR DI",
        /// says what this does to the statistics).
        pub chain: u32 = 8
            => key "restir_chain", shader restir_chain, help "light_sampler restir: samples per independent chain (history dropped at each start)",
               check |v| *v >= 1, "must be at least 1 sample";
        /// The light sampler of the vertices after the first (uniform, power or tree).
        pub secondary: LightSamplerKind = LightSamplerKind::Tree
            => key "restir_secondary", help "light_sampler restir: the light sampler of the later vertices (uniform, power or tree)",
               check is_plain_light_sampler, "must be uniform, power or tree";
    }
}

impl RestirSettings {
    /// The auto radius as a share of the image's smaller side. Measured on the 10k rooms'
    /// direct light (docs/benchmarks/notebook-2026-12.md, "Many lights"): the best radius grows with the resolution, 1.5–3 px
    /// at 64², 3–6 px at 128², and a radius past it costs more than one below it (at 64², 20 px
    /// doubles relMSE per sample against 3 px); 4 % lands in both ranges and gives 43 px at
    /// 1080p, near Bitterli et al.'s 30 px there.
    pub const AUTO_RADIUS: f32 = 0.04;
    /// The smallest auto radius: 1.5 px still reaches the 8 pixels around.
    pub const MIN_AUTO_RADIUS: f32 = 1.5;

    /// The spatial radius in pixels for a `width`×`height` image.
    pub fn radius_pixels(&self, width: u32, height: u32) -> f32 {
        self.radius.unwrap_or_else(|| (Self::AUTO_RADIUS * width.min(height) as f32).max(Self::MIN_AUTO_RADIUS))
    }
}

setting_enum! {
    /// Which trace path the integrator's rays take (`--backend`). All run the same integrator
    /// source (shaders/lib/integrator.glsl) and give the same images (tests/backend.rs: bit for
    /// bit between `pipeline` and `query` on a CPU device, to rounding with `software`).
    pub enum Backend {
        /// The faster one measured on this kind of device (`cargo xtask bench`, "The platform's
        /// ceiling", and docs/benchmarks.md, "A software traversal"): `software` on a CPU
        /// device such as lavapipe where ray queries and f64 are supported (0.93–1.78× the speed
        /// of `query` on six suite scenes, 1.22× on geometric mean), `pipeline` on GPUs (not yet
        /// measured there: the pipeline is the path GPU drivers optimise first, and their
        /// traversal is hardware). The default.
        Auto = "auto",
        /// The ray-tracing pipeline: traceRayEXT with closest-hit and miss shaders.
        Pipeline = "pipeline",
        /// Ray queries (VK_KHR_ray_query) in a compute shader.
        Query = "query",
        /// neelab's own BVH (`scene::bvh`) walked by the compute shader itself
        /// (shaders/lib/trace_software.glsl): no driver traversal. Built for CPU devices,
        /// where the driver's traversal is shader code too (docs/benchmarks.md, "A software
        /// traversal"); compiled as the `query` kernel is, so it needs VK_KHR_ray_query too, and
        /// shaderFloat64 (the hits its f32 test cannot decide are decided in f64).
        Software = "software",
    }
}

setting_enum! {
    /// The trace path a renderer uses: [`Backend`] resolved on a device.
    pub enum TraceBackend {
        Pipeline = "pipeline",
        Query = "query",
        Software = "software",
    }
}

impl Backend {
    /// The trace path on `device`, or why it cannot run there.
    pub fn resolve(self, device: &crate::vk::DeviceInfo) -> Result<TraceBackend, String> {
        match self {
            Backend::Pipeline => Ok(TraceBackend::Pipeline),
            Backend::Query if device.ray_query => Ok(TraceBackend::Query),
            Backend::Query => Err(format!(
                "--backend query needs VK_KHR_ray_query, which {} does not support (use --backend pipeline)",
                device.name
            )),
            Backend::Software if device.ray_query && device.float64 => Ok(TraceBackend::Software),
            Backend::Software => Err(format!(
                "--backend software needs VK_KHR_ray_query and shaderFloat64, which {} does not both support \
                 (use --backend pipeline)",
                device.name
            )),
            Backend::Auto if device.ray_query && device.float64 && device.is_cpu => Ok(TraceBackend::Software),
            Backend::Auto if device.ray_query && device.is_cpu => Ok(TraceBackend::Query),
            Backend::Auto => Ok(TraceBackend::Pipeline),
        }
    }
}

/// The shader features a scene needs; what is false is compiled out (`#define FEATURE_*`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, serde::Serialize)]
pub struct ShaderFeatures {
    pub mirror: bool,
    /// Smooth dielectric lobes: glass, transmissive metal/rough, volume absorption.
    pub dielectric: bool,
    pub metal_rough: bool,
    pub vertex_normals: bool,
    pub environment_map: bool,
    /// A non-black environment (constant or map): a light NEE samples.
    pub environment: bool,
    pub emissive_triangles: bool,
    pub point_lights: bool,
    pub spot_lights: bool,
    pub directional_lights: bool,
    /// Any texture on a material in use (uvs, texture lookups, ray cones).
    pub textures: bool,
    /// A normal map on a mesh with tangents.
    pub normal_maps: bool,
    /// An emissive texture on an emissive material (NEE evaluates it at its light points).
    pub emissive_textures: bool,
    /// An alpha-masked material (glTF MASK/BLEND): the any-hit shader and the ray-query
    /// candidate test.
    pub alpha_mask: bool,
    /// A single-sided mesh instance (glTF doubleSided false): rays cull back faces.
    pub single_sided: bool,
}

impl ShaderFeatures {
    /// Every feature (the `--all-features` debugging switch).
    pub fn everything() -> ShaderFeatures {
        ShaderFeatures {
            mirror: true,
            dielectric: true,
            metal_rough: true,
            vertex_normals: true,
            environment_map: true,
            environment: true,
            emissive_triangles: true,
            point_lights: true,
            spot_lights: true,
            directional_lights: true,
            textures: true,
            normal_maps: true,
            emissive_textures: true,
            alpha_mask: true,
            single_sided: true,
        }
    }

    /// The features `scene` needs (the rest is compiled out).
    pub fn of(scene: &Scene) -> ShaderFeatures {
        use crate::materials::MaterialKind;
        use crate::scene::Environment;
        let used_where = |test: &dyn Fn(&crate::materials::Material) -> bool| {
            scene
                .instances
                .iter()
                .any(|i| scene.meshes[i.mesh].material_ids.iter().any(|&m| test(&scene.materials[m as usize])))
        };
        let used = |kind: MaterialKind| used_where(&|m| m.kind == kind);
        ShaderFeatures {
            mirror: used(MaterialKind::Mirror),
            dielectric: used_where(&|m| {
                m.kind == MaterialKind::Dielectric
                    || (m.kind == MaterialKind::MetalRough && m.transmission > 0.0)
                    || m.absorption.max_element() > 0.0
            }),
            metal_rough: used(MaterialKind::MetalRough),
            vertex_normals: scene.instances.iter().any(|i| scene.meshes[i.mesh].normals.is_some()),
            environment_map: matches!(scene.environment, Environment::Map { .. }),
            environment: match &scene.environment {
                Environment::Color(c) => c.max_element() > 0.0,
                Environment::Map { scale, .. } => *scale > 0.0,
            },
            emissive_triangles: scene.emissive_triangle_count() > 0,
            point_lights: !scene.point_lights.is_empty(),
            spot_lights: !scene.spot_lights.is_empty(),
            directional_lights: !scene.directional_lights.is_empty(),
            textures: used_where(&|m| {
                m.base_color_texture.is_some()
                    || m.metal_rough_texture.is_some()
                    || m.normal_texture.is_some()
                    || m.emissive_texture.is_some()
            }),
            normal_maps: scene.instances.iter().any(|i| {
                let mesh = &scene.meshes[i.mesh];
                mesh.tangents.is_some()
                    && mesh.material_ids.iter().any(|&m| scene.materials[m as usize].normal_texture.is_some())
            }),
            emissive_textures: used_where(&|m| m.is_emissive() && m.emissive_texture.is_some()),
            alpha_mask: used_where(&|m| m.alpha_mode != crate::materials::AlphaMode::Opaque),
            single_sided: scene.instances.iter().any(|i| scene.meshes[i.mesh].is_single_sided(&scene.materials)),
        }
    }

    /// (define, enabled) for every feature.
    pub fn all(&self) -> [(&'static str, bool); 15] {
        [
            ("FEATURE_MIRROR", self.mirror),
            ("FEATURE_DIELECTRIC", self.dielectric),
            ("FEATURE_METAL_ROUGH", self.metal_rough),
            ("FEATURE_VERTEX_NORMALS", self.vertex_normals),
            ("FEATURE_ENV_MAP", self.environment_map),
            ("FEATURE_ENVIRONMENT", self.environment),
            ("FEATURE_EMISSIVE_TRIANGLES", self.emissive_triangles),
            ("FEATURE_POINT_LIGHTS", self.point_lights),
            ("FEATURE_SPOT_LIGHTS", self.spot_lights),
            ("FEATURE_DIRECTIONAL_LIGHTS", self.directional_lights),
            ("FEATURE_TEXTURES", self.textures),
            // Normal maps and emissive textures are read through the texture code.
            ("FEATURE_NORMAL_MAPS", self.textures && self.normal_maps),
            ("FEATURE_EMISSIVE_TEXTURES", self.textures && self.emissive_textures),
            ("FEATURE_ALPHA_MASK", self.alpha_mask),
            ("FEATURE_SINGLE_SIDED", self.single_sided),
        ]
    }

    pub fn enabled_defines(&self) -> Vec<&'static str> {
        self.all().iter().filter(|f| f.1).map(|f| f.0).collect()
    }
}

settings_struct! {
    /// Everything that decides the image besides the scene: the table of settings keys
    /// (docs/settings.md is made from it).
    #[derive(Debug, Clone, PartialEq, serde::Serialize)]
    pub struct RenderSettings {
        pub width: u32 = RenderSettings::DEFAULT_WIDTH
            => key "width", shader width, help "image width in pixels (overrides [render] width)",
               check |v| (1..=16384).contains(v), "must be within 1..=16384";
        pub height: u32 = RenderSettings::DEFAULT_HEIGHT
            => key "height", shader height, help "image height in pixels (overrides [render] height)",
               check |v| (1..=16384).contains(v), "must be within 1..=16384";
        /// Samples per pixel in total.
        pub spp: u32 = RenderSettings::DEFAULT_SPP
            => key "spp", help "samples per pixel (overrides [render] spp; the inspector's target)",
               check |v| *v >= 1, "must be at least 1";
        /// At most this many scattering events per path.
        pub max_bounces: u32 = RenderSettings::DEFAULT_MAX_BOUNCES
            => key "max_bounces", shader max_bounces, help "at most this many scattering events per path (0 = emitters seen directly only; overrides [render] max_bounces)";
        pub seed: u32 = RenderSettings::DEFAULT_SEED
            => key "seed", shader seed, help "random seed (overrides [render] seed); same seed, same device: same bits";
        pub integrator: Integrator = Integrator::Mis
            => key "integrator", help "bsdf | nee | nee+bsdf (double counting, wrong on purpose) | mis";
        pub light_sampler: LightSamplerKind = LightSamplerKind::Power
            => key "light_sampler", help "how NEE chooses a light";
        pub triangle_sampling: TriangleSampling = TriangleSampling::Area
            => key "triangle_sampling", shader triangle_sampling, help "how NEE picks a point on a triangle light";
        pub mis_heuristic: MisHeuristic = MisHeuristic::Power
            => key "mis_heuristic", shader mis_heuristic, help "MIS heuristic of the mis integrator";
        /// NEE splitting: light samples per vertex, with one BSDF sample, combined as Veach's
        /// multi-sample model (docs/next-event-estimation.md, "NEE splitting").
        pub light_samples: u32 = 1
            => key "light_samples", shader light_samples, help "NEE samples per vertex (N light samples and one BSDF sample; MIS counts the light strategy N times)",
               check |v| (1..=MAX_LIGHT_SAMPLES).contains(v), "must be in 1..=64";
        /// `light_samples` at the first this many vertices only, one NEE sample after them.
        pub light_samples_depth: u32 = 0
            => key "light_samples_depth", shader light_samples_depth, help "light_samples at the first D vertices only (1: the first hit), one NEE sample after them; 0: at every vertex";
        pub offset_mode: OffsetMode = OffsetMode::ErrorBound
            => key "offset_mode", shader offset_mode, help "error-bound: pbrt-v4's floating-point error bound of the hit point; fixed: origin + n × ray_offset; robust: Wächter & Binder's ulp offset";
        /// Ray origin offset along the geometric normal in world units (`OffsetMode::Fixed`),
        /// for every ray that leaves a surface (shadow and BSDF rays). Absolute, as the
        /// textbook epsilon is: an offset is a length, and its bias is one too — BSDF rays
        /// leaving from 1e-3 above a floor see a light 1 m overhead 0.2% larger (tests/nee.rs
        /// measured exactly that with an extent-relative offset). Scenes at other scales set
        /// it, or use `OffsetMode::Robust`. Read under its first name `shadow_offset` too.
        pub ray_offset: f32 = 1e-4
            => key "ray_offset" alias "shadow_offset", shader ray_offset, help "offset_mode fixed: every ray's origin offset along the geometric normal, in world units",
               check |v| v.is_finite() && *v >= 0.0, "must be finite and >= 0";
        /// Where shadow rays end (`ShadowEnd`).
        pub shadow_end: ShadowEnd = ShadowEnd::Exact
            => key "shadow_end", shader shadow_end, help "exact: point/spot lights at their distance, triangle light points pushed off the light by their error bound; relative: distance × (1 − tmax_epsilon)";
        /// `ShadowEnd::Relative`: shadow rays end at distance × (1 − tmax_epsilon).
        pub tmax_epsilon: f32 = 1e-3
            => key "tmax_epsilon", shader tmax_epsilon, help "shadow_end relative: shadow rays end at distance × (1 − E)",
               check |v| (0.0..1.0).contains(v), "must be in [0, 1)";
        /// Samples per pixel taken by one pass (one launch); `None`: auto
        /// ([`RenderSettings::samples_per_launch`]). The image is the same bits either way.
        pub samples_per_pass: Option<u32> = None
            => key "samples_per_pass", help "samples per pixel per pass (one ray-tracing launch), or auto: enough that a launch holds at least 65536 paths (at most 64 samples; each launch has a fixed cost)",
               check |v| v.is_none_or(|n| n >= 1), "must be at least 1 (or auto)";
        /// Russian roulette applies after this many scattering events.
        pub rr_start_bounce: u32 = 3
            => key "rr_start", shader rr_start_bounce, help "Russian roulette after this many scattering events";
        /// Debug switch (1 = correct): scales the light pdf the BSDF-hit side of MIS uses, planting
        /// the classic inconsistent-pdf bug so tests can prove the MIS audit and the statistical
        /// checks catch it.
        pub debug_light_pdf_scale: f32 = 1.0
            => key "debug_light_pdf_scale", shader debug_light_pdf_scale, help "debug: scale the light pdf the BSDF-hit side of MIS uses (1 = correct; anything else is a planted bug that --aov mis_audit shows)",
               check |v| v.is_finite() && *v > 0.0, "must be finite and > 0";
        /// The trace path (`Backend`).
        pub backend: Backend = Backend::Auto
            => key "backend", help "trace path: pipeline (traceRayEXT, closest-hit and miss shaders), query (ray queries in a compute shader, the same integrator source) or software (neelab's own BVH walked by that compute shader); auto picks the faster measured on the device's kind: software on lavapipe, pipeline on GPUs";
        /// Reorder the path rays' shading by their hits (`--invocation-reorder`): NVIDIA's shader
        /// execution reordering (VK_NV_ray_tracing_invocation_reorder, GLSL
        /// GL_NV_shader_invocation_reorder: `hitObjectTraceRayNV`, `reorderThreadNV`, then the
        /// hit or miss shader), the hardware form of the ray reordering measured in
        /// docs/benchmarks.md ("Ray reordering"). Only the pipeline backend, only where the device
        /// offers it; shadow rays are not reordered (they run no hit shader). It moves work between
        /// threads and changes no arithmetic of the integrator, so the image is the same estimate
        /// (tests/backend.rs: within standard errors of the plain pipeline's, where a device
        /// offers it). Off by default: it is built and compiled, but no device that offers it
        /// was available, so neither that test nor its speed has run.
        pub invocation_reorder: bool = false
            => key "invocation_reorder", help "pipeline backend: reorder path rays by their hits before shading (NVIDIA shader execution reordering, VK_NV_ray_tracing_invocation_reorder); needs a device that offers it; not yet measured";
        /// The path's random numbers (`--sampler`; docs/next-event-estimation.md "Samplers").
        pub sampler: SamplerKind = SamplerKind::Sobol
            => key "sampler", shader sampler_kind, help "the path's random numbers: independent (PCG32) or sobol (Owen-scrambled, index-shuffled Sobol, padded per dimension)";
        /// Split the samples into two independent halves (independent seeds; under ReSTIR, whole
        /// chains alternate) and accumulate one half's mean besides the whole's, so the render
        /// can estimate its own error without a reference (`Renderer::error_estimate`;
        /// docs/next-event-estimation.md, "Samplers"). Off by default: the halves change the
        /// sample sequence (a Sobol render becomes two independent Sobol sequences of half the
        /// length), so images are not bit-identical to a render without it.
        pub error_estimate: bool = false
            => key "error_estimate", shader error_estimate, help "two independent halves of the samples, so the render estimates its own error (relMSE, no reference needed); changes the sample sequence";
        /// Debugging switch (`--all-features`): compile every scene feature in, not only those the
        /// scene needs — the bench measures what specialisation saves with it.
        pub all_features: bool = false
            => key "all_features", help "debugging: compile every scene feature into the shaders, not only those the scene needs";
        /// `--light-sampler restir`'s parameters.
        pub restir: RestirSettings = RestirSettings::default() => nested keys;
        /// Per-light NEE statistics (selections, unoccluded shadow rays, contributions); needs
        /// float atomics (VK_EXT_shader_atomic_float), compiled in only when on.
        pub light_stats: bool = false;
        /// The global index of the first sample this render takes (`neelab render --samples A..B`,
        /// `--shard K/N`): it takes samples `first_sample .. first_sample + spp` of every pixel's
        /// sequence — the same samples a render of all of them takes there, so ranges rendered
        /// apart merge into it (`neelab merge`; docs/cluster.md). Not a settings key: the ranges of
        /// one render share every setting but this.
        pub first_sample: u32 = 0;
        /// AOVs to fill besides beauty (sorted, no duplicates); each costs only when present.
        #[serde(serialize_with = "serialize_aovs")]
        pub aovs: Vec<super::aov::Aov> = Vec::new();
    }
}

fn serialize_aovs<S: serde::Serializer>(aovs: &[super::aov::Aov], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(aovs.iter().map(|a| a.name()))
}

/// The most NEE samples per vertex (`light_samples`).
pub const MAX_LIGHT_SAMPLES: u32 = 64;

/// The most spatial neighbours ReSTIR combines (the shader's fixed-size input array).
pub use crate::gpu_types::RESTIR_MAX_NEIGHBOURS;

impl RenderSettings {
    /// The trace path these settings take on `device` (`backend` resolved), or why they cannot
    /// run there: `invocation_reorder` also needs the pipeline backend and a device that offers
    /// VK_NV_ray_tracing_invocation_reorder.
    pub fn trace_backend_on(&self, device: &crate::vk::DeviceInfo) -> Result<TraceBackend, String> {
        let backend = self.backend.resolve(device)?;
        if self.invocation_reorder && backend != TraceBackend::Pipeline {
            return Err(format!(
                "--invocation-reorder reorders the ray-tracing pipeline's hit shading, so it needs --backend \
                 pipeline (this render's backend is {} on {})",
                backend.name(),
                device.name
            ));
        }
        if self.invocation_reorder && !device.invocation_reorder {
            return Err(format!(
                "--invocation-reorder needs VK_NV_ray_tracing_invocation_reorder (rayTracingInvocationReorder), \
                 which {} does not offer",
                device.name
            ));
        }
        Ok(backend)
    }

    /// Paths one launch should hold at least under `samples_per_pass = auto`: a launch has a
    /// fixed cost (submission, synchronisation, the counters' readback, the idle tail of the
    /// last workgroups; about 4 ms on lavapipe, measured at 64² where one sample takes 12 ms),
    /// so small images take several samples per launch. 2¹⁶ paths keep that cost near 2 % there.
    pub const AUTO_PATHS_PER_LAUNCH: u32 = 1 << 16;
    /// The most samples per pixel `auto` puts in one launch (a pass stays short enough for
    /// `--time-limit` and the progress bar).
    pub const AUTO_MAX_SAMPLES_PER_LAUNCH: u32 = 64;

    /// Samples per pixel one pass takes: `samples_per_pass`, or under `auto` the fewest that
    /// give a launch [`Self::AUTO_PATHS_PER_LAUNCH`] paths (1 from 256×256 up).
    pub fn samples_per_launch(&self) -> u32 {
        self.samples_per_pass.unwrap_or_else(|| {
            let pixels = (self.width as u64 * self.height as u64).max(1);
            (Self::AUTO_PATHS_PER_LAUNCH as u64).div_ceil(pixels).clamp(1, Self::AUTO_MAX_SAMPLES_PER_LAUNCH as u64)
                as u32
        })
    }

    /// Whether ReSTIR runs (`--light-sampler restir` with an integrator that does NEE).
    pub fn uses_restir(&self) -> bool {
        self.light_sampler == LightSamplerKind::Restir && matches!(self.integrator, Integrator::Nee | Integrator::Mis)
    }

    /// The light sampler NEE uses at the vertices ReSTIR does not handle (never `Restir`).
    pub fn nee_light_sampler(&self) -> LightSamplerKind {
        if self.light_sampler == LightSamplerKind::Restir {
            self.restir.secondary
        } else {
            self.light_sampler
        }
    }

    pub const DEFAULT_WIDTH: u32 = 256;
    pub const DEFAULT_HEIGHT: u32 = 256;
    pub const DEFAULT_SPP: u32 = 64;
    pub const DEFAULT_MAX_BOUNCES: u32 = 8;
    pub const DEFAULT_SEED: u32 = 0;

    /// The scene file's `[render]` values, defaults for the rest.
    pub fn from_scene_file(file: &RenderConfig) -> RenderSettings {
        let d = RenderSettings::default();
        RenderSettings {
            width: file.width.unwrap_or(d.width),
            height: file.height.unwrap_or(d.height),
            spp: file.spp.unwrap_or(d.spp),
            max_bounces: file.max_bounces.unwrap_or(d.max_bounces),
            seed: file.seed.unwrap_or(d.seed),
            ..d
        }
    }

    /// Every settings key's description, in table order (docs/settings.md is made from it).
    pub fn keys() -> Vec<crate::setting::KeyInfo> {
        let mut out = Vec::new();
        <RenderSettings as SettingsTable>::key_infos(&mut out);
        out
    }

    /// Checks ranges; returns what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        self.check_ranges()?;
        // Shaders index the accumulations with 32-bit integers: two vec4 per pixel, and one
        // per pixel and AOV.
        let per_pixel = super::aov::slots(&self.aovs).len().max(2) as u64;
        if self.width as u64 * self.height as u64 * per_pixel > u32::MAX as u64 {
            return Err(format!(
                "{}×{} with {} AOV slots per pixel is too many values for one image (at most 2^32)",
                self.width, self.height, per_pixel
            ));
        }
        // ReSTIR indexes three planes of reservoirs with 32-bit integers.
        if self.uses_restir() && 3 * self.width as u64 * self.height as u64 > u32::MAX as u64 {
            return Err(format!(
                "{}×{} is too many pixels for ReSTIR's reservoirs (3 per pixel, at most 2^32)",
                self.width, self.height
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every row marked `shader FIELD` packs into a frame-parameter field of its name and
    /// type, and reads back as its value.
    #[test]
    fn every_shader_row_packs_into_its_frame_field() {
        use crate::gpu_types::{write_shader_values, GlslStruct, GpuFrameParams};
        use crate::setting::{SettingsTable, ShaderValue};
        let settings =
            RenderSettings { light_samples: 7, ray_offset: 0.25, error_estimate: true, ..Default::default() };
        let mut values = Vec::new();
        settings.shader_values(&mut values);
        assert!(values.len() >= 20, "the shader-read rows: {values:?}");
        let mut params = bytemuck::Zeroable::zeroed();
        write_shader_values::<GpuFrameParams>(&mut params, &values).unwrap();
        let bytes = bytemuck::bytes_of(&params);
        for (name, value) in &values {
            let field = GpuFrameParams::fields().into_iter().find(|f| f.name == *name).unwrap();
            let word: [u8; 4] = bytes[field.offset..field.offset + 4].try_into().unwrap();
            let read = match value {
                ShaderValue::Uint(_) => ShaderValue::Uint(u32::from_ne_bytes(word)),
                ShaderValue::Float(_) => ShaderValue::Float(f32::from_ne_bytes(word)),
            };
            assert_eq!(read, *value, "{name}");
        }
        assert_eq!(params.light_samples, 7);
        assert_eq!(params.ray_offset, 0.25);
        assert_eq!(params.error_estimate, 1);
        assert_eq!(params.sampler_kind, SamplerKind::Sobol.gpu_value());
        assert_eq!(params.rr_start_bounce, 3);
        // A row naming a missing field, or one of another type, is refused by name.
        let missing = write_shader_values::<GpuFrameParams>(&mut params, &[("no_such_field", ShaderValue::Uint(1))]);
        assert!(missing.unwrap_err().contains("no_such_field"));
        let mistyped = write_shader_values::<GpuFrameParams>(&mut params, &[("ray_offset", ShaderValue::Uint(1))]);
        assert!(mistyped.unwrap_err().contains("ray_offset"));
    }

    /// `samples_per_pass = auto`: the fewest samples per launch that give 2¹⁶ paths, within
    /// 1..=64; a number given is taken as it is.
    #[test]
    fn auto_samples_per_pass_fills_a_launch() {
        let at = |width, height, samples_per_pass| {
            RenderSettings { width, height, samples_per_pass, ..Default::default() }.samples_per_launch()
        };
        assert_eq!(at(64, 64, None), 16);
        assert_eq!(at(256, 256, None), 1);
        assert_eq!(at(1920, 1080, None), 1);
        assert_eq!(at(100, 100, None), 7); // ⌈65536 / 10000⌉
        assert_eq!(at(1, 1, None), 64);
        assert_eq!(at(64, 64, Some(3)), 3);
        assert_eq!(RenderSettings::default().samples_per_pass, None, "auto is the default");
    }

    /// A settings key whose name is a frame-parameter field is packed by its row: nothing
    /// reaches the shaders by a second, hand-written route that could drift.
    #[test]
    fn keys_named_like_frame_fields_are_packed_by_their_rows() {
        use crate::gpu_types::{GlslStruct, GpuFrameParams};
        use crate::setting::SettingsTable;
        let mut keys = Vec::new();
        RenderSettings::key_infos(&mut keys);
        let mut values = Vec::new();
        RenderSettings::default().shader_values(&mut values);
        let fields = GpuFrameParams::fields();
        for key in keys {
            // Derived, so packed by hand: NEE's light sampler (ReSTIR's first-hit sampler is not
            // NEE's: `nee_light_sampler`) and the spatial radius (auto resolves against the size).
            if key.key == "light_sampler" || key.key == "restir_radius" {
                continue;
            }
            if fields.iter().any(|f| f.name == key.key) {
                assert!(
                    values.iter().any(|(n, _)| *n == key.key),
                    "{} is a frame field but its row has no `shader`",
                    key.key
                );
            }
        }
    }

    fn test_device(is_cpu: bool, ray_query: bool, float64: bool, invocation_reorder: bool) -> crate::vk::DeviceInfo {
        crate::vk::DeviceInfo {
            name: "test device".into(),
            kind: String::new(),
            is_cpu,
            driver: String::new(),
            api_version: String::new(),
            shader_group_handle_size: 32,
            shader_group_handle_alignment: 32,
            shader_group_base_alignment: 64,
            max_ray_recursion_depth: 1,
            min_scratch_offset_alignment: 128,
            float_atomic_add: false,
            ray_query,
            float64,
            invocation_reorder,
            timestamp_period_ns: 1.0,
            timestamp_valid_bits: 64,
        }
    }

    /// Reordering runs only through the pipeline, only where the device offers it, and says
    /// which of the two is missing.
    #[test]
    fn invocation_reorder_needs_the_pipeline_and_a_device_that_offers_it() {
        let reorder = |backend| RenderSettings { invocation_reorder: true, backend, ..RenderSettings::default() };
        let nvidia = test_device(false, true, true, true);
        assert_eq!(reorder(Backend::Auto).trace_backend_on(&nvidia), Ok(TraceBackend::Pipeline));
        assert_eq!(reorder(Backend::Pipeline).trace_backend_on(&nvidia), Ok(TraceBackend::Pipeline));
        let error = reorder(Backend::Query).trace_backend_on(&nvidia).unwrap_err();
        assert!(error.contains("--backend pipeline") && error.contains("query"), "{error}");
        let lavapipe = test_device(true, true, true, false);
        let error = reorder(Backend::Pipeline).trace_backend_on(&lavapipe).unwrap_err();
        assert!(error.contains("VK_NV_ray_tracing_invocation_reorder") && error.contains("test device"), "{error}");
        let error = reorder(Backend::Auto).trace_backend_on(&lavapipe).unwrap_err();
        assert!(error.contains("software"), "auto is software on a CPU device: {error}");
        assert_eq!(RenderSettings::default().trace_backend_on(&lavapipe), Ok(TraceBackend::Software));
    }

    #[test]
    fn auto_backend_takes_the_software_traversal_only_on_a_cpu_device_that_can_run_it() {
        let info = |is_cpu: bool, ray_query: bool, float64: bool| test_device(is_cpu, ray_query, float64, false);
        assert_eq!(Backend::Auto.resolve(&info(true, true, true)), Ok(TraceBackend::Software));
        assert_eq!(Backend::Auto.resolve(&info(true, true, false)), Ok(TraceBackend::Query));
        assert_eq!(Backend::Auto.resolve(&info(true, false, true)), Ok(TraceBackend::Pipeline));
        assert_eq!(Backend::Auto.resolve(&info(false, true, true)), Ok(TraceBackend::Pipeline));
        assert_eq!(Backend::Pipeline.resolve(&info(true, true, true)), Ok(TraceBackend::Pipeline));
        assert_eq!(Backend::Query.resolve(&info(false, true, false)), Ok(TraceBackend::Query));
        assert_eq!(Backend::Software.resolve(&info(false, true, true)), Ok(TraceBackend::Software));
        for (backend, device) in [
            (Backend::Query, info(true, false, true)),
            (Backend::Software, info(true, false, true)),
            (Backend::Software, info(true, true, false)),
        ] {
            let error = backend.resolve(&device).unwrap_err();
            assert!(error.contains("VK_KHR_ray_query") && error.contains("test device"), "{error}");
        }
    }

    #[test]
    fn the_scene_files_render_values_override_defaults() {
        let file = RenderConfig { width: Some(64), spp: Some(8), ..Default::default() };
        let s = RenderSettings::from_scene_file(&file);
        assert_eq!((s.width, s.height, s.spp, s.seed), (64, RenderSettings::DEFAULT_HEIGHT, 8, 0));
        assert!(s.validate().is_ok());
    }

    /// Every range check of the table fails on a value outside it, with the key in the message.
    #[test]
    fn range_checks_name_their_key() {
        let d = RenderSettings::default();
        let restir = |r: RestirSettings| RenderSettings { restir: r, ..d.clone() };
        let r = RestirSettings::default();
        for (bad, key) in [
            (RenderSettings { width: 0, ..d.clone() }, "width"),
            (RenderSettings { height: 16385, ..d.clone() }, "height"),
            (RenderSettings { spp: 0, ..d.clone() }, "spp"),
            (RenderSettings { samples_per_pass: Some(0), ..d.clone() }, "samples_per_pass"),
            (RenderSettings { ray_offset: f32::INFINITY, ..d.clone() }, "ray_offset"),
            (RenderSettings { ray_offset: -1e-6, ..d.clone() }, "ray_offset"),
            (RenderSettings { tmax_epsilon: 1.0, ..d.clone() }, "tmax_epsilon"),
            (RenderSettings { debug_light_pdf_scale: 0.0, ..d.clone() }, "debug_light_pdf_scale"),
            (restir(RestirSettings { candidates: 0, ..r }), "restir_candidates"),
            (restir(RestirSettings { neighbours: 9, ..r }), "restir_neighbours"),
            (restir(RestirSettings { radius: Some(0.5), ..r }), "restir_radius"),
            (restir(RestirSettings { chain: 0, ..r }), "restir_chain"),
            (restir(RestirSettings { source: LightSamplerKind::Restir, ..r }), "restir_source"),
            (restir(RestirSettings { secondary: LightSamplerKind::Restir, ..r }), "restir_secondary"),
        ] {
            let e = bad.validate().unwrap_err();
            assert!(e.starts_with(key), "{key}: {e}");
        }
        assert!(d.validate().is_ok());
    }

    /// Every key parses what it formats, and the clap flags made from the table parse typed.
    #[test]
    fn keys_round_trip_and_flags_are_typed() {
        let s = RenderSettings {
            ray_offset: 3.25e-7,
            integrator: Integrator::NeeBsdf,
            error_estimate: true,
            restir: RestirSettings { radius: Some(7.5), ..Default::default() },
            ..Default::default()
        };
        let mut text = Vec::new();
        s.assignments(&mut text);
        let mut back = RenderSettings::default();
        for (k, v) in &text {
            assert!(back.apply_key(k, v).unwrap(), "{k}");
        }
        assert_eq!(back, s);
        assert!(back.apply_key("shadow_offset", "2e-3").unwrap(), "the old name is read");
        assert_eq!(back.ray_offset, 2e-3);
        let mut args = Vec::new();
        <RenderSettings as SettingsTable>::clap_args(&mut args);
        let m = clap::Command::new("t")
            .args(args)
            .try_get_matches_from(["t", "--shadow-offset", "5e-5", "--integrator", "nee", "--error-estimate"])
            .unwrap();
        let mut flagged = RenderSettings::default();
        flagged.apply_matches(&m);
        assert_eq!((flagged.ray_offset, flagged.integrator, flagged.error_estimate), (5e-5, Integrator::Nee, true));
        let unflagged =
            RenderSettings { ray_offset: 1e-4, integrator: Integrator::Mis, error_estimate: false, ..flagged };
        assert_eq!(unflagged, RenderSettings::default(), "only the flags given change anything");
    }
}
