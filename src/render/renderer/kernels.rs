//! Kernels that measure or test the device on a renderer's scene, beside rendering: the
//! trace-only kernels of the bench's ceiling (`shaders/lib/trace_bench.glsl`) and the shader
//! twins' entry point (`shaders/twin_tests.rgen.glsl`).
use super::*;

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

    pub(super) fn define(self) -> &'static str {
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

impl Renderer {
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
        if backend != TraceBackend::Pipeline && !self.device.info.ray_query {
            return Err(RenderError::Settings("this device has no VK_KHR_ray_query".into()));
        }
        if backend == TraceBackend::Software && !self.device.info.float64 {
            return Err(RenderError::Settings(
                "the software traversal needs shaderFloat64, which this device lacks".into(),
            ));
        }
        let entry = if backend == TraceBackend::Pipeline { "trace_bench.rgen.glsl" } else { "trace_bench.comp.glsl" };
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
}
