//! The renderer's pipeline variants: which one settings need (`VariantKey`: entry, backend,
//! defines), builds made here or on another thread and installed, shader reloads.
use super::*;

impl Renderer {
    /// The trace path `settings` take on this device (checked by `check_device_support`
    /// before any settings are taken).
    pub fn trace_backend(&self, settings: &RenderSettings) -> TraceBackend {
        settings.backend.resolve(&self.device.info).unwrap_or(TraceBackend::Pipeline)
    }

    /// The shader defines of `settings` on this scene.
    pub(super) fn variant_key(&self, settings: &RenderSettings) -> VariantKey {
        let features = if settings.all_features { ShaderFeatures::everything() } else { self.shared.features };
        let mut defines: Vec<(String, String)> =
            features.enabled_defines().into_iter().map(|d| (d.to_string(), "1".to_string())).collect();
        defines.push((settings.integrator.define().to_string(), "1".to_string()));
        defines.extend(crate::render::aov::defines(&settings.aovs));
        if settings.light_stats {
            defines.push(("LIGHT_STATS".into(), "1".into()));
        }
        if settings.uses_restir() {
            defines.push(("RESTIR".into(), "1".into()));
        }
        let backend = self.trace_backend(settings);
        if settings.invocation_reorder && backend == TraceBackend::Pipeline {
            defines.push(("SHADER_EXECUTION_REORDER".into(), "1".into()));
        }
        let entry = if backend == TraceBackend::Pipeline { RAYGEN } else { QUERY_ENTRY };
        VariantKey { entry, backend, defines }
    }

    /// The probe variant of the current settings: the integrator and scene features, no AOVs
    /// or light statistics (a probe writes only the probe buffers).
    pub(super) fn probe_key(&self) -> VariantKey {
        let plain = RenderSettings { aovs: Vec::new(), light_stats: false, ..self.settings.clone() };
        let mut key = self.variant_key(&plain);
        key.defines.push(("PROBE".into(), "1".into()));
        key
    }

    pub(super) fn build_for(&self, key: VariantKey) -> PipelineBuild {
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

    pub(super) fn ensure_pipeline(&mut self, key: &VariantKey) -> Result<(), RenderError> {
        if !self.pipelines.contains_key(key) {
            let built = self.build_for(key.clone()).run()?;
            self.install_pipeline(built)?;
        }
        Ok(())
    }

    /// Recompiles the current variant from `sources` and drops every other cached variant
    /// (after editing the shaders). On a compile error nothing changes: the old sources and
    /// pipelines stay in use.
    pub fn reload_shaders(&mut self, sources: ShaderSources) -> Result<(), RenderError> {
        let built = self.reload_build(sources).run()?;
        self.install_pipeline(built)?;
        Ok(())
    }
}
