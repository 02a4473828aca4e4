//! Pipeline variants: what a ray-tracing pipeline (or, for `--backend query`, a ray-query
//! compute pipeline) is compiled from, and building one away from the renderer (on another
//! thread), so the inspector keeps rendering with the old pipeline while a new variant
//! compiles.
use super::renderer::RenderError;
use super::settings::TraceBackend;
use crate::shaders::{ShaderSources, Stage};
use crate::vk::{ComputePipeline, DescriptorLayout, DescriptorSet, RayTracingPipeline, RayTracingShaders, Recorder};
use std::sync::Arc;

/// What a pipeline variant is compiled from: the entry shader (a raygen shader for the
/// pipeline backend, a compute shader for ray queries) and the defines.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct VariantKey {
    pub(crate) entry: &'static str,
    pub(crate) backend: TraceBackend,
    pub(crate) defines: Vec<(String, String)>,
}

/// A compiled variant: a ray-tracing pipeline or a ray-query compute pipeline, launched the
/// same way over a block of pixels. (A few hundred bytes of handles either way, held in an
/// `Arc` per variant: boxing the larger one would buy nothing.)
#[allow(clippy::large_enum_variant)]
pub enum Kernel {
    Pipeline(RayTracingPipeline),
    Query(ComputePipeline),
}

impl Kernel {
    /// Records one launch over `width` × `rows` pixels (a compute dispatch rounds up to 8×8
    /// groups; the shader skips the rest by `push.launch_size`).
    pub(crate) fn record_launch(
        &self,
        rec: &mut Recorder,
        set: &DescriptorSet,
        push: &crate::gpu_types::GpuPassConstants,
        width: u32,
        rows: u32,
    ) {
        let push = crate::gpu_types::GpuPassConstants { launch_size: [width, rows], ..*push };
        let bytes = bytemuck::bytes_of(&push);
        match self {
            Kernel::Pipeline(p) => rec.trace_rays(p, set, bytes, width, rows),
            Kernel::Query(p) => rec.dispatch(p, set, bytes, [width.div_ceil(8), rows.div_ceil(8), 1]),
        }
    }
}

/// The compute shader of renders through ray queries.
pub(crate) const QUERY_ENTRY: &str = "integrator.comp.glsl";

impl VariantKey {
    /// The defines, as `NAME=VALUE` (for messages).
    pub fn describe(&self) -> String {
        self.defines.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ")
    }
}

/// The raygen shader of renders.
pub(crate) const RAYGEN: &str = "raygen.rgen.glsl";
/// The raygen shader of the shader-twin test entry point.
pub(crate) const TWIN_RAYGEN: &str = "twin_tests.rgen.glsl";

/// Everything needed to compile and create one variant, detached from the renderer: run it
/// anywhere (`Send`), then hand the result to `Renderer::install_pipeline`.
pub struct PipelineBuild {
    pub(crate) key: VariantKey,
    pub(crate) sources: ShaderSources,
    /// Which snapshot of the sources the renderer had when the build was made; a build from
    /// an older snapshot is dropped on install.
    pub(crate) generation: u64,
    /// Replace the renderer's sources (a shader reload) instead of adding a variant.
    pub(crate) reload: bool,
    pub(crate) layout: Arc<DescriptorLayout>,
}

/// A compiled variant, ready to install.
pub struct BuiltPipeline {
    pub(crate) key: VariantKey,
    pub(crate) sources: ShaderSources,
    pub(crate) generation: u64,
    pub(crate) reload: bool,
    pub(crate) pipeline: Arc<Kernel>,
}

impl PipelineBuild {
    pub fn key(&self) -> &VariantKey {
        &self.key
    }

    /// Compiles the shaders (glslang) and creates the pipeline. Seconds on lavapipe for a
    /// new variant: call it off the UI thread.
    pub fn run(self) -> Result<BuiltPipeline, RenderError> {
        let pipeline = compile_variant(&self.sources, &self.layout, &self.key)?;
        Ok(BuiltPipeline {
            key: self.key,
            sources: self.sources,
            generation: self.generation,
            reload: self.reload,
            pipeline: Arc::new(pipeline),
        })
    }
}

impl BuiltPipeline {
    pub fn key(&self) -> &VariantKey {
        &self.key
    }
}

pub(crate) fn compile_variant(
    sources: &ShaderSources,
    layout: &Arc<DescriptorLayout>,
    key: &VariantKey,
) -> Result<Kernel, RenderError> {
    let defines = &key.defines;
    if key.backend != TraceBackend::Pipeline {
        // The compute kernels trace through ray queries, or through neelab's own BVH.
        let mut defines = defines.clone();
        if key.backend == TraceBackend::Software {
            defines.push(("SOFTWARE_TRAVERSAL".into(), "1".into()));
        }
        let compute = sources.compile(key.entry, Stage::Compute, &defines)?;
        return Ok(Kernel::Query(ComputePipeline::new(layout, &compute)?));
    }
    let raygen = sources.compile(key.entry, Stage::RayGen, defines)?;
    let miss_path = sources.compile("miss_path.rmiss.glsl", Stage::Miss, defines)?;
    let miss_shadow = sources.compile("miss_shadow.rmiss.glsl", Stage::Miss, defines)?;
    let closest_hit = sources.compile("closest_hit.rchit.glsl", Stage::ClosestHit, defines)?;
    // The any-hit shader exists only in variants of scenes with alpha-masked materials.
    let any_hit = if defines.iter().any(|(name, _)| name == "FEATURE_ALPHA_MASK") {
        Some(sources.compile("any_hit.rahit.glsl", Stage::AnyHit, defines)?)
    } else {
        None
    };
    let misses: [&[u32]; 2] = [&miss_path, &miss_shadow];
    Ok(Kernel::Pipeline(RayTracingPipeline::new(
        layout,
        &RayTracingShaders { raygen: &raygen, misses: &misses, closest_hit: &closest_hit, any_hit: any_hit.as_deref() },
    )?))
}

#[cfg(test)]
mod tests {
    /// Builds move to a worker thread and back.
    #[test]
    fn builds_are_send() {
        fn assert_send<T: Send>() {}
        assert_send::<super::PipelineBuild>();
        assert_send::<super::BuiltPipeline>();
    }
}
