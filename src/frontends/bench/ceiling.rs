//! What the device costs: milliseconds per sample of a configuration (interleaved, best of
//! several), what scene specialisation and AOVs cost, and the platform's ceiling — trace-only
//! kernels through both backends against the full integrator's rays/s.
use crate::render::{Aov, Backend, CoherenceKey, Integrator, RenderSettings, Renderer, TraceBackend, TraceKernel};
use crate::scene::Scene;
use crate::shaders::ShaderSources;
use crate::vk::Device;
use anyhow::{Context, Result};
use serde_json::{json, Value};
use std::sync::Arc;

/// Milliseconds per spp of each of `variants` (same scene), each pass of `spp` samples timed
/// `REPEATS` times, interleaved (so drift in the machine's speed hits all alike), the fastest kept.
pub fn ms_per_spp_of(device: &Arc<Device>, scene: &Scene, variants: &[RenderSettings]) -> Result<Vec<f64>> {
    const REPEATS: usize = 5;
    let mut renderers = Vec::new();
    for s in variants {
        let mut r = Renderer::new(
            device,
            scene,
            RenderSettings { samples_per_pass: Some(s.spp), ..s.clone() },
            ShaderSources::default(),
        )?;
        r.render_pass()?; // warm up
        renderers.push(r);
    }
    let mut best = vec![f64::INFINITY; variants.len()];
    for _ in 0..REPEATS {
        for (r, b) in renderers.iter_mut().zip(&mut best) {
            r.reset()?;
            let report = r.render_rows(r.settings().height, r.settings().spp)?.expect("a pass");
            let seconds = report.gpu.unwrap_or(report.wall).as_secs_f64();
            *b = b.min(seconds * 1e3 / report.samples_per_pixel as f64);
        }
    }
    Ok(best)
}

pub fn ms_per_spp(device: &Arc<Device>, scene: &Scene, settings: RenderSettings) -> Result<f64> {
    Ok(ms_per_spp_of(device, scene, &[settings])?[0])
}

pub fn feature_cost(device: &Arc<Device>, scene: &Scene, base: &RenderSettings, spp: u32) -> Result<Value> {
    let s = RenderSettings { spp, integrator: Integrator::Mis, ..base.clone() };
    let times = ms_per_spp_of(
        device,
        scene,
        &[
            s.clone(),
            RenderSettings { all_features: true, ..s.clone() },
            RenderSettings { aovs: Aov::ALL.to_vec(), ..s },
        ],
    )?;
    let (specialised, all_features, all_aovs) = (times[0], times[1], times[2]);
    Ok(json!({
        "specialised_ms_per_spp": specialised,
        "all_features_ms_per_spp": all_features,
        "all_aovs_ms_per_spp": all_aovs,
        "specialisation_saves": 1.0 - specialised / all_features,
    }))
}

/// One launch kind of the ceiling: `samples` per pixel of it, then (rays traced, seconds).
pub type Launch<'a> = Box<dyn FnMut(u32) -> Result<(u64, f64)> + 'a>;

/// Rays per second of each launch kind, measured fairly and side by side: each kind's sample
/// count grows until one launch takes at least `min_seconds` of device time (so launch
/// overhead, ~1 ms on lavapipe, stays under a few per cent); then three rounds launch every
/// kind once in turn, and each kind's best launch counts. Interleaved because a machine's speed
/// drifts (this project's VM by up to 1.6× within minutes): measured one after the other, the
/// kinds would be compared across different speeds of the machine. Per kind: (rays/s, samples
/// per pixel of the timed launches, rays of the best one).
pub fn sustained_rays_per_second(min_seconds: f64, launches: &mut [Launch<'_>]) -> Result<Vec<(f64, u32, u64)>> {
    let mut sizes = Vec::with_capacity(launches.len());
    for launch in launches.iter_mut() {
        launch(1)?; // warm up: the first launch may pay for code the driver compiles lazily
        let mut samples = 1u32;
        loop {
            let (_, seconds) = launch(samples)?;
            if seconds >= min_seconds || samples >= 1 << 14 {
                break;
            }
            // Jump most of the way at once, then settle by doubling.
            let factor = (min_seconds / seconds.max(1e-6)).clamp(2.0, 64.0);
            samples = (samples as f64 * factor).ceil().min((1u32 << 14) as f64) as u32;
        }
        sizes.push(samples);
    }
    let mut best = vec![(0.0f64, 0u64); launches.len()];
    for _ in 0..3 {
        for (k, launch) in launches.iter_mut().enumerate() {
            let (rays, seconds) = launch(sizes[k])?;
            let rate = rays as f64 / seconds.max(1e-12);
            if rate > best[k].0 {
                best[k] = (rate, rays);
            }
        }
    }
    Ok(best.into_iter().zip(sizes).map(|((rate, rays), samples)| (rate, samples, rays)).collect())
}

/// The platform's ceiling on this scene: each trace-only kernel through the pipeline, ray
/// queries and the software traversal (where the device runs them), and the full `mis`
/// integrator through each backend measured the same way (same launch sizing, best of three,
/// the backends launched in turn), so their ratios compare like with like.
pub fn ceiling(device: &Arc<Device>, scene: &Scene, base: &RenderSettings, min_seconds: f64) -> Result<Value> {
    let backends: Vec<TraceBackend> = [TraceBackend::Pipeline, TraceBackend::Query, TraceBackend::Software]
        .into_iter()
        .filter(|b| match b {
            TraceBackend::Pipeline => true,
            TraceBackend::Query => device.info.ray_query,
            TraceBackend::Software => device.info.ray_query && device.info.float64,
        })
        .collect();
    // One renderer per backend, all sharing one upload of the scene (`Renderer::sharing`).
    let mut renderers: Vec<(TraceBackend, Renderer)> = Vec::with_capacity(backends.len());
    for &backend in &backends {
        let choice = match backend {
            TraceBackend::Pipeline => Backend::Pipeline,
            TraceBackend::Query => Backend::Query,
            TraceBackend::Software => Backend::Software,
        };
        let settings = RenderSettings { integrator: Integrator::Mis, spp: 1 << 20, backend: choice, ..base.clone() };
        let renderer = match renderers.first() {
            Some((_, first)) => first.sharing(settings)?,
            None => Renderer::new(device, scene, settings, ShaderSources::default())?,
        };
        renderers.push((backend, renderer));
    }
    // The full integrator through every backend, interleaved.
    let mut launches: Vec<Launch<'_>> = renderers
        .iter_mut()
        .map(|(_, r)| {
            let height = r.settings().height;
            Box::new(move |samples| {
                let report = r.render_rows(height, samples)?.context("the bench render has no samples left")?;
                Ok((report.rays, report.gpu.unwrap_or(report.wall).as_secs_f64()))
            }) as Launch<'_>
        })
        .collect();
    let integrator_rates = sustained_rays_per_second(min_seconds, &mut launches)?;
    drop(launches);
    let mut integrator = serde_json::Map::new();
    for (&backend, &(rate, samples, rays)) in backends.iter().zip(&integrator_rates) {
        integrator.insert(
            backend.name().into(),
            json!({ "rays": rays, "samples_per_pixel": samples, "rays_per_second": rate }),
        );
    }
    // Each trace-only kernel through every backend, interleaved.
    let mut kernels = serde_json::Map::new();
    let mut ratios = serde_json::Map::new();
    for kernel in TraceKernel::ALL {
        let mut launches: Vec<Launch<'_>> = renderers
            .iter_mut()
            .map(|(backend, r)| {
                let backend = *backend;
                Box::new(move |samples| {
                    let m = r.trace_benchmark(kernel, backend, samples)?;
                    Ok((m.rays, m.gpu.unwrap_or(m.wall).as_secs_f64()))
                }) as Launch<'_>
            })
            .collect();
        let rates = sustained_rays_per_second(min_seconds, &mut launches)?;
        drop(launches);
        let entry = kernels.entry(kernel.name()).or_insert_with(|| json!({}));
        for (k, (&backend, &(kernel_rate, samples, rays))) in backends.iter().zip(&rates).enumerate() {
            entry[backend.name()] =
                json!({ "rays": rays, "samples_per_pixel": samples, "rays_per_second": kernel_rate });
            if kernel == TraceKernel::MisMix && kernel_rate > 0.0 {
                ratios.insert(backend.name().into(), json!(integrator_rates[k].0 / kernel_rate));
            }
        }
    }
    let default = base.backend.resolve(&device.info).map_err(anyhow::Error::msg)?;
    let reordering = if device.info.ray_query { reordering(device, scene, base)? } else { Value::Null };
    Ok(json!({
        "kernels": kernels,
        "mis": integrator,
        "mis_over_bare_trace": ratios,
        "default_backend": default.name(),
        "reordering": reordering,
    }))
}

/// Samples per pixel of the reordering measurement's waves: rays per wave = pixels × this.
pub const REORDER_WAVE_SAMPLES: [u32; 4] = [1, 4, 16, 64];
/// The key resolutions measured: the full key (65 536 bins) and a coarse one (1024 bins, a
/// sort with less fixed cost).
pub const REORDER_KEY_RESOLUTIONS: [u32; 2] = [16, 10];
/// Each phase of a wave is timed this many times, interleaved; the fastest counts.
const REORDER_REPEATS: u32 = 3;

/// Ray reordering (docs/benchmarks.md, "Ray reordering"): per coherence key and wave size,
/// the first bounce's rays traced in the integrator's order and sorted by the key, the sort's
/// cost included in the net rate. Ray queries (the only backend whose rays a compute pass can
/// sort).
pub fn reordering(device: &Arc<Device>, scene: &Scene, base: &RenderSettings) -> Result<Value> {
    let settings =
        RenderSettings { integrator: Integrator::Mis, spp: 1 << 20, backend: Backend::Query, ..base.clone() };
    let mut r = Renderer::new(device, scene, settings, ShaderSources::default())?;
    let mut waves = Vec::new();
    for samples in REORDER_WAVE_SAMPLES {
        let mut keys = serde_json::Map::new();
        let mut ordered = 0.0f64;
        let mut wave = 0;
        for key in CoherenceKey::ALL {
            for bits in REORDER_KEY_RESOLUTIONS {
                let m = r.reorder_benchmark(key, bits, samples, scene.bounds(), REORDER_REPEATS)?;
                // Each key measures the integrator's order again: keep the best of them.
                ordered = ordered.max(m.ordered_rays_per_second());
                wave = m.wave;
                keys.insert(
                    format!("{}/{bits}", key.name()),
                    json!({
                        "rays": m.rays,
                        "sorted_rays_per_second": m.sorted_rays_per_second(),
                        "net_rays_per_second": m.net_rays_per_second(),
                        "sort_seconds": m.sort.as_secs_f64(),
                        "trace_seconds": m.sorted.as_secs_f64(),
                    }),
                );
            }
        }
        for value in keys.values_mut() {
            let (sorted, net) = (
                value["sorted_rays_per_second"].as_f64().unwrap_or(0.0),
                value["net_rays_per_second"].as_f64().unwrap_or(0.0),
            );
            value["gain"] = json!(sorted / ordered.max(1e-12));
            value["net_gain"] = json!(net / ordered.max(1e-12));
        }
        waves.push(json!({
            "samples_per_pixel": samples,
            "wave_rays": wave,
            "ordered_rays_per_second": ordered,
            "keys": keys,
        }));
    }
    Ok(json!({ "waves": waves }))
}

/// The reordering table of the ceiling: per wave, integrator order, then per key/bits the
/// sorted rate (its gain) and the rate net of the sort (its gain).
pub fn reordering_markdown(c: &Value) -> String {
    let Some(waves) = c["reordering"]["waves"].as_array() else {
        return String::new();
    };
    let Some(columns) =
        waves.first().and_then(|w| w["keys"].as_object()).map(|k| k.keys().cloned().collect::<Vec<_>>())
    else {
        return String::new();
    };
    let mut md = String::from(
        "Ray reordering (first-bounce rays in M rays/s through ray queries: the integrator's order, then sorted by \
         key/bits with the gain, and net of the sort's cost with the net gain):\n\n| rays per wave | integrator order |",
    );
    for c in &columns {
        md.push_str(&format!(" {c} |"));
    }
    md.push_str(&format!("\n|---:|---:|{}\n", "---:|".repeat(columns.len())));
    for w in waves {
        md.push_str(&format!(
            "| {} ({} spp) | {:.2} |",
            w["wave_rays"].as_u64().unwrap_or(0),
            w["samples_per_pixel"].as_u64().unwrap_or(0),
            w["ordered_rays_per_second"].as_f64().unwrap_or(0.0) / 1e6
        ));
        for c in &columns {
            let v = &w["keys"][c.as_str()];
            md.push_str(&format!(
                " {:.2} ({:.2}×), net {:.2} ({:.2}×) |",
                v["sorted_rays_per_second"].as_f64().unwrap_or(0.0) / 1e6,
                v["gain"].as_f64().unwrap_or(0.0),
                v["net_rays_per_second"].as_f64().unwrap_or(0.0) / 1e6,
                v["net_gain"].as_f64().unwrap_or(0.0),
            ));
        }
        md.push('\n');
    }
    md.push('\n');
    md
}
