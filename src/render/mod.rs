//! The progressive renderer: uploads a scene once, then produces one progressive pass at a
//! time. Settings (integrator, bounces, offsets, resolution, …) change between passes without
//! reloading the scene; a change that needs other shader code compiles (and caches) another
//! pipeline variant, and any change resets accumulation. `neelab render` is a loop over
//! [`Renderer::render_pass`], and the inspector will be another.
#![forbid(unsafe_code)]

pub mod aov;
mod gpu_scene;
mod renderer;
mod settings;

pub use aov::{Aov, AovLayer};
pub use gpu_scene::GpuScene;
pub use renderer::{RenderError, RenderTotals, Renderer};
pub use settings::{Integrator, OffsetMode, RenderOverrides, RenderSettings, ShaderFeatures, TriangleSampling};
