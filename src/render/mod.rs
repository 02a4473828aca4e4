//! The progressive renderer: uploads a scene once, then produces one progressive pass at a
//! time. Settings (integrator, bounces, offsets, resolution, …) change between passes without
//! reloading the scene; a change that needs other shader code compiles (and caches) another
//! pipeline variant, and any change resets accumulation. `neelab render` is a loop over
//! [`Renderer::render_pass`]; the inspector (`view`) is another, with band passes
//! ([`Renderer::render_rows`]) sized to its frame budget and pipeline variants built off its
//! thread ([`Renderer::pipeline_build`]).
#![forbid(unsafe_code)]

pub mod aov;
mod gpu_scene;
pub mod keys;
pub mod probe;
mod renderer;
mod settings;
pub mod stop;
mod variants;

pub use aov::{Aov, AovLayer};
pub use gpu_scene::GpuScene;
pub use gpu_scene::SceneMemory;
pub use probe::{Probe, ProbeRequest};
pub use renderer::{
    CoherenceKey, MergeData, PassReport, RenderError, RenderTotals, Renderer, ReorderMeasurement, TraceKernel,
    TraceMeasurement,
};
pub use settings::{
    Backend, Integrator, OffsetMode, RenderSettings, RestirMode, RestirSettings, RestirVisibility, RestirWeights,
    ShaderFeatures, ShadowEnd, TraceBackend, TriangleSampling, MAX_LIGHT_SAMPLES, RESTIR_MAX_NEIGHBOURS,
};
pub use stop::ErrorEstimate;
pub use variants::{BuiltPipeline, PipelineBuild, VariantKey};
