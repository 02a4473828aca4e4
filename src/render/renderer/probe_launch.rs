//! The path probe's launch: one pixel's next samples traced vertex by vertex
//! (`render::probe` decodes what it records).
use super::*;

impl Renderer {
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
            kernel_args: 0,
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
}
