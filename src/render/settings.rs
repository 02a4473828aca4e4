use crate::scene::{RenderConfig, Scene};

/// Which estimator the shaders run (`--integrator`). Each is its own shader variant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize)]
pub enum Integrator {
    /// Pure path tracing: emission counts only when a path hits an emitter or escapes.
    #[value(name = "bsdf")]
    #[serde(rename = "bsdf")]
    Bsdf,
    /// NEE at every non-delta vertex; emission found by BSDF rays is never counted after the
    /// camera vertex (the classic "count emission only at the camera vertex" fix of double counting): biased, misses mirror reflections of lights.
    #[value(name = "nee")]
    #[serde(rename = "nee")]
    Nee,
    /// NEE plus all emission found by BSDF rays, unweighted: the double-counting mistake,
    /// kept on purpose for debugging. WRONG by design (≈ twice the direct light).
    #[value(name = "nee+bsdf")]
    #[serde(rename = "nee+bsdf")]
    NeeBsdf,
    /// One NEE and one BSDF sample per vertex combined by MIS (`--mis-heuristic`).
    #[value(name = "mis")]
    #[serde(rename = "mis")]
    Mis,
}

impl Integrator {
    pub const ALL: [Integrator; 4] = [Integrator::Bsdf, Integrator::Nee, Integrator::NeeBsdf, Integrator::Mis];

    pub fn define(self) -> &'static str {
        match self {
            Integrator::Bsdf => "INTEGRATOR_BSDF",
            Integrator::Nee => "INTEGRATOR_NEE",
            Integrator::NeeBsdf => "INTEGRATOR_NEE_BSDF",
            Integrator::Mis => "INTEGRATOR_MIS",
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Integrator::Bsdf => "bsdf",
            Integrator::Nee => "nee",
            Integrator::NeeBsdf => "nee+bsdf",
            Integrator::Mis => "mis",
        }
    }
}

/// How NEE picks a point on a triangle light (`--triangle-sampling`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TriangleSampling {
    /// Uniform by area (pdf 1/area, converted to solid angle r²/|cos θ_light|).
    Area,
    /// Uniform over the subtended solid angle (Arvo 1995, pdf 1/Ω) where that is numerically
    /// safe (3e-4 ≤ Ω ≤ 6.22 sr), area sampling elsewhere.
    SolidAngle,
}

/// How ray origins leave a surface (`--offset-mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum OffsetMode {
    /// pbrt-v4's: the hit point is rebuilt from the triangle's object-space vertices with a
    /// bound on its rounding error, carried through the instance transform, and the origin
    /// moves along the geometric normal by exactly that bound (then one float further).
    /// Right at every scale; the default.
    ErrorBound,
    /// p + n × shadow offset (world units): the textbook fixed epsilon.
    Fixed,
    /// Wächter & Binder (Ray Tracing Gems, ch. 6): 256 ulps along n, or 1/65536 absolute
    /// within 1/32 of the origin. Kept to compare with; not scale-free (docs/next-event-estimation.md, "Shadow rays").
    Robust,
}

/// Where a shadow ray towards a light point ends (`--shadow-end`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ShadowEnd {
    /// By kind of light: a point or spot light at its exact distance (it has no surface to
    /// miss), a triangle light's sample point pushed off the light's surface towards the
    /// shading point by its error bound, directional and environment at infinity. The default.
    Exact,
    /// distance × (1 − `--tmax-epsilon`): ignores every occluder within ε·distance of the
    /// light point — kept so the leak it causes can be shown.
    Relative,
}

/// `--restir-mode`: how ReSTIR weights the reservoirs it combines (docs/next-event-estimation.md, "ReSTIR DI").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestirMode {
    /// 1/Z weights: only the reservoirs whose surface could have produced the sample count,
    /// visibility included (one shadow ray per reservoir combined): unbiased.
    Unbiased,
    /// 1/M weights without the extra shadow rays: cheaper, biased where surfaces disagree.
    Biased,
}

impl RestirMode {
    pub fn gpu_value(self) -> u32 {
        match self {
            RestirMode::Unbiased => 0,
            RestirMode::Biased => 1,
        }
    }
}

/// `--restir-weights`: the unbiased mode's resampling MIS weights, the share m(y) each combined
/// reservoir gets of a sample y (docs/next-event-estimation.md, "ReSTIR DI"). Both count only the reservoirs that
/// could have produced y (target > 0 and y visible from their surface: the same shadow rays),
/// so both are unbiased; they differ in variance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestirWeights {
    /// 1/Z: M_i / Σ M_j for every reservoir that could have produced y, whatever its target.
    /// The default: measured slightly better than `balance` on the many-light rooms.
    Z,
    /// The balance heuristic over the reservoirs, their targets standing in for their
    /// densities (Bitterli et al. 2020, eq. 22): m = p̂_winner(y) / Σ M_i p̂_i(y). A dissimilar
    /// neighbour's sample weighs little where the pixel's own target is large.
    Balance,
}

impl RestirWeights {
    pub fn gpu_value(self) -> u32 {
        match self {
            RestirWeights::Z => 0,
            RestirWeights::Balance => 1,
        }
    }
}

/// `--restir-visibility`: where visibility enters ReSTIR (docs/next-event-estimation.md, "ReSTIR DI").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestirVisibility {
    /// Visibility reuse (Bitterli et al. 2020): every reservoir keeps only samples its
    /// own surface sees (a shadow ray per reservoir), so the unbiased mode's weights need one more
    /// per combined reservoir that did not produce the sample. Reuse passes on lit samples only.
    Reuse,
    /// The targets stay unshadowed all the way: no shadow ray while reservoirs are made and
    /// combined (the unbiased weights count the reservoirs with p̂ > 0), one for the final
    /// sample at shading. Fewer rays; the shaded sample may be occluded.
    Shading,
}

impl RestirVisibility {
    pub fn gpu_value(self) -> u32 {
        match self {
            RestirVisibility::Reuse => 0,
            RestirVisibility::Shading => 1,
        }
    }
}

/// ReSTIR DI at primary hits (`--light-sampler restir`; Bitterli et al. 2020).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RestirSettings {
    pub mode: RestirMode,
    /// The unbiased mode's MIS weights (the biased mode's are 1/M).
    pub weights: RestirWeights,
    /// Where visibility enters: reservoirs and their combination, or only the final shading.
    pub visibility: RestirVisibility,
    /// Initial candidates per pixel and sample, drawn from `source`.
    pub candidates: u32,
    /// The light sampler the initial candidates come from (uniform, power or tree; the
    /// issue's design and the default: power).
    pub source: crate::lights::LightSamplerKind,
    /// Spatial neighbours combined per pixel (0: no spatial reuse).
    pub neighbours: u32,
    /// Radius (pixels) the neighbours are drawn in; `None`: auto, [`RestirSettings::AUTO_RADIUS`]
    /// of the image's smaller side (`radius_pixels`).
    pub radius: Option<f32>,
    /// Temporal reuse: the previous sample's reservoir at the pixel, its M clamped to this
    /// many times the new reservoir's (0: no temporal reuse).
    pub history: u32,
    /// Samples per independent chain: the history is dropped every this many samples, so
    /// chains are independent of each other (docs/next-event-estimation.md, "ReSTIR DI", says what this does to the statistics).
    pub chain: u32,
    /// The light sampler of the vertices after the first (uniform, power or tree).
    pub secondary: crate::lights::LightSamplerKind,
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

impl Default for RestirSettings {
    fn default() -> Self {
        RestirSettings {
            mode: RestirMode::Unbiased,
            weights: RestirWeights::Z,
            visibility: RestirVisibility::Reuse,
            candidates: 16,
            source: crate::lights::LightSamplerKind::Power,
            neighbours: 3,
            radius: None,
            history: 20,
            chain: 8,
            secondary: crate::lights::LightSamplerKind::Tree,
        }
    }
}

/// Which trace path the integrator's rays take (`--backend`). Both run the same integrator
/// source (shaders/lib/integrator.glsl) and give the same images (tests/backend.rs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Backend {
    /// The faster one measured on this kind of device (`cargo xtask bench`, "The platform's
    /// ceiling"): `query` on a CPU device such as lavapipe where ray queries are supported,
    /// `pipeline` on GPUs (not yet measured there: the pipeline is the path GPU drivers
    /// optimise first). The default.
    Auto,
    /// The ray-tracing pipeline: traceRayEXT with closest-hit and miss shaders.
    Pipeline,
    /// Ray queries (VK_KHR_ray_query) in a compute shader.
    Query,
}

/// The trace path a renderer uses: [`Backend`] resolved on a device.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TraceBackend {
    Pipeline,
    Query,
}

impl TraceBackend {
    pub fn name(self) -> &'static str {
        match self {
            TraceBackend::Pipeline => "pipeline",
            TraceBackend::Query => "query",
        }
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

/// CLI overrides of the scene file's `[render]` (None = keep the file's value).
#[derive(Debug, Clone, Default)]
pub struct RenderOverrides {
    pub width: Option<u32>,
    pub height: Option<u32>,
    pub spp: Option<u32>,
    pub max_bounces: Option<u32>,
    pub seed: Option<u32>,
}

/// Everything that decides the image besides the scene.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    /// Samples per pixel in total.
    pub spp: u32,
    /// At most this many scattering events per path.
    pub max_bounces: u32,
    pub seed: u32,
    pub integrator: Integrator,
    /// Samples per pixel taken by one pass (one launch).
    pub samples_per_pass: u32,
    /// Russian roulette applies after this many scattering events.
    pub rr_start_bounce: u32,
    /// Ray origin offset along the geometric normal in world units (`OffsetMode::Fixed`).
    /// Absolute, as the textbook epsilon is: an offset is a length, and its bias is one too —
    /// BSDF rays leaving from 1e-3 above a floor see a light 1 m overhead 0.2% larger
    /// (tests/nee.rs measured exactly that with an extent-relative offset). Scenes at other
    /// scales set it, or use `OffsetMode::Robust`.
    pub ray_offset: f32,
    /// Where shadow rays end (`ShadowEnd`).
    pub shadow_end: ShadowEnd,
    /// `ShadowEnd::Relative`: shadow rays end at distance × (1 − tmax_epsilon).
    pub tmax_epsilon: f32,
    pub light_sampler: crate::lights::LightSamplerKind,
    pub triangle_sampling: TriangleSampling,
    pub mis_heuristic: crate::sampling::mis::MisHeuristic,
    pub offset_mode: OffsetMode,
    /// Debug switch (1 = correct): scales the light pdf the BSDF-hit side of MIS uses, planting
    /// the classic inconsistent-pdf bug so tests can prove the MIS audit and the statistical
    /// checks catch it.
    pub debug_light_pdf_scale: f32,
    /// Per-light NEE statistics (selections, unoccluded shadow rays, contributions); needs
    /// float atomics (VK_EXT_shader_atomic_float), compiled in only when on.
    pub light_stats: bool,
    /// Debugging switch (`--all-features`): compile every scene feature in, not only those the
    /// scene needs — the bench measures what specialisation saves with it.
    pub all_features: bool,
    /// The trace path (`Backend`).
    pub backend: Backend,
    /// The path's random numbers (`--sampler`; docs/next-event-estimation.md "Samplers").
    pub sampler: crate::sampling::sobol::SamplerKind,
    /// `--light-sampler restir`'s parameters.
    pub restir: RestirSettings,
    /// Split the samples into two independent halves (independent seeds; under ReSTIR, whole
    /// chains alternate) and accumulate one half's mean besides the whole's, so the render
    /// can estimate its own error without a reference (`Renderer::error_estimate`;
    /// docs/next-event-estimation.md, "Samplers"). Off by default: the halves change the
    /// sample sequence (a Sobol render becomes two independent Sobol sequences of half the
    /// length), so images are not bit-identical to a render without it.
    pub error_estimate: bool,
    /// The global index of the first sample this render takes (`neelab render --samples A..B`,
    /// `--shard K/N`): it takes samples `first_sample .. first_sample + spp` of every pixel's
    /// sequence — the same samples a render of all of them takes there, so ranges rendered
    /// apart merge into it (`neelab merge`; docs/cluster.md). Not a settings key: the ranges of
    /// one render share every setting but this.
    pub first_sample: u32,
    /// AOVs to fill besides beauty (sorted, no duplicates); each costs only when present.
    #[serde(serialize_with = "serialize_aovs")]
    pub aovs: Vec<super::aov::Aov>,
}

fn serialize_aovs<S: serde::Serializer>(aovs: &[super::aov::Aov], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(aovs.iter().map(|a| a.name()))
}

/// The most spatial neighbours ReSTIR combines (the shader's fixed-size input array).
pub const RESTIR_MAX_NEIGHBOURS: u32 = 8;

impl RenderSettings {
    /// Whether ReSTIR runs (`--light-sampler restir` with an integrator that does NEE).
    pub fn uses_restir(&self) -> bool {
        self.light_sampler == crate::lights::LightSamplerKind::Restir
            && matches!(self.integrator, Integrator::Nee | Integrator::Mis)
    }

    /// The light sampler NEE uses at the vertices ReSTIR does not handle.
    pub fn nee_light_sampler(&self) -> crate::lights::LightSamplerKind {
        if self.light_sampler == crate::lights::LightSamplerKind::Restir {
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

    /// The file's `[render]` values with CLI overrides applied, defaults for the rest.
    pub fn resolve(file: &RenderConfig, cli: &RenderOverrides) -> RenderSettings {
        RenderSettings {
            width: cli.width.or(file.width).unwrap_or(Self::DEFAULT_WIDTH),
            height: cli.height.or(file.height).unwrap_or(Self::DEFAULT_HEIGHT),
            spp: cli.spp.or(file.spp).unwrap_or(Self::DEFAULT_SPP),
            max_bounces: cli.max_bounces.or(file.max_bounces).unwrap_or(Self::DEFAULT_MAX_BOUNCES),
            seed: cli.seed.or(file.seed).unwrap_or(Self::DEFAULT_SEED),
            ..RenderSettings::default()
        }
    }

    /// Checks ranges; returns what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        if self.width == 0 || self.height == 0 || self.width > 16384 || self.height > 16384 {
            return Err(format!("resolution {}×{} must be within 1..=16384", self.width, self.height));
        }
        // Shaders index the accumulations with 32-bit integers: two vec4 per pixel, and one
        // per pixel and AOV.
        let per_pixel = super::aov::slots(&self.aovs).len().max(2) as u64;
        if self.width as u64 * self.height as u64 * per_pixel > u32::MAX as u64 {
            return Err(format!(
                "{}×{} with {} AOV slots per pixel is too many values for one image (at most 2^32)",
                self.width, self.height, per_pixel
            ));
        }
        if self.spp == 0 {
            return Err("spp must be at least 1".into());
        }
        if self.samples_per_pass == 0 {
            return Err("samples per pass must be at least 1".into());
        }
        if !(self.ray_offset.is_finite() && self.ray_offset >= 0.0) {
            return Err(format!("ray offset must be finite and >= 0, got {}", self.ray_offset));
        }
        if !(self.debug_light_pdf_scale.is_finite() && self.debug_light_pdf_scale > 0.0) {
            return Err(format!("debug light pdf scale must be finite and > 0, got {}", self.debug_light_pdf_scale));
        }
        // ReSTIR indexes three planes of reservoirs with 32-bit integers.
        if self.uses_restir() && 3 * self.width as u64 * self.height as u64 > u32::MAX as u64 {
            return Err(format!(
                "{}×{} is too many pixels for ReSTIR's reservoirs (3 per pixel, at most 2^32)",
                self.width, self.height
            ));
        }
        let r = &self.restir;
        if r.candidates == 0 || r.candidates > 1024 {
            return Err(format!("restir candidates must be in 1..=1024, got {}", r.candidates));
        }
        if r.neighbours > RESTIR_MAX_NEIGHBOURS {
            return Err(format!("restir neighbours must be at most {RESTIR_MAX_NEIGHBOURS}, got {}", r.neighbours));
        }
        if let Some(radius) = r.radius {
            if !(radius.is_finite() && radius >= 1.0) {
                return Err(format!("restir radius must be finite and >= 1 pixel (or auto), got {radius}"));
            }
        }
        if r.chain == 0 {
            return Err("restir chain must be at least 1 sample".into());
        }
        if r.secondary == crate::lights::LightSamplerKind::Restir {
            return Err("restir secondary sampler must be uniform, power or tree".into());
        }
        if r.source == crate::lights::LightSamplerKind::Restir {
            return Err("restir candidate source must be uniform, power or tree".into());
        }
        if !(self.tmax_epsilon.is_finite() && (0.0..1.0).contains(&self.tmax_epsilon)) {
            return Err(format!("t_max epsilon must be in [0, 1), got {}", self.tmax_epsilon));
        }
        Ok(())
    }
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: Self::DEFAULT_WIDTH,
            height: Self::DEFAULT_HEIGHT,
            spp: Self::DEFAULT_SPP,
            max_bounces: Self::DEFAULT_MAX_BOUNCES,
            seed: Self::DEFAULT_SEED,
            integrator: Integrator::Mis,
            samples_per_pass: 1,
            rr_start_bounce: 3,
            ray_offset: 1e-4,
            tmax_epsilon: 1e-3,
            light_sampler: crate::lights::LightSamplerKind::Power,
            triangle_sampling: TriangleSampling::Area,
            mis_heuristic: crate::sampling::mis::MisHeuristic::Power,
            offset_mode: OffsetMode::ErrorBound,
            shadow_end: ShadowEnd::Exact,
            aovs: Vec::new(),
            debug_light_pdf_scale: 1.0,
            light_stats: false,
            all_features: false,
            backend: Backend::Auto,
            sampler: crate::sampling::sobol::SamplerKind::Sobol,
            restir: RestirSettings::default(),
            error_estimate: false,
            first_sample: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_backend_takes_ray_queries_only_on_a_cpu_device_that_has_them() {
        let info = |is_cpu: bool, ray_query: bool| crate::vk::DeviceInfo {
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
            timestamp_period_ns: 1.0,
            timestamp_valid_bits: 64,
        };
        assert_eq!(Backend::Auto.resolve(&info(true, true)), Ok(TraceBackend::Query));
        assert_eq!(Backend::Auto.resolve(&info(true, false)), Ok(TraceBackend::Pipeline));
        assert_eq!(Backend::Auto.resolve(&info(false, true)), Ok(TraceBackend::Pipeline));
        assert_eq!(Backend::Pipeline.resolve(&info(true, true)), Ok(TraceBackend::Pipeline));
        assert_eq!(Backend::Query.resolve(&info(false, true)), Ok(TraceBackend::Query));
        let error = Backend::Query.resolve(&info(true, false)).unwrap_err();
        assert!(error.contains("VK_KHR_ray_query") && error.contains("test device"), "{error}");
    }

    #[test]
    fn cli_overrides_file_overrides_defaults() {
        let file = RenderConfig { width: Some(64), spp: Some(8), ..Default::default() };
        let cli = RenderOverrides { spp: Some(2), seed: Some(9), ..Default::default() };
        let s = RenderSettings::resolve(&file, &cli);
        assert_eq!((s.width, s.height, s.spp, s.seed), (64, RenderSettings::DEFAULT_HEIGHT, 2, 9));
        assert!(s.validate().is_ok());
        assert!(RenderSettings { spp: 0, ..s }.validate().is_err());
    }
}
