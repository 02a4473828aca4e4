//! `--backend pipeline|query`: the integrator's one source traced through the ray-tracing
//! pipeline and through ray queries in a compute shader gives the same images, AOVs, band
//! passes and path probes. On a CPU device (lavapipe, where both compile through the same
//! LLVM back end) they are bit-identical; anywhere else they must agree within their
//! standard errors.
mod common;

use neelab::lights::LightSamplerKind;
use neelab::output::Image;
use neelab::render::{Aov, Backend, Integrator, ProbeRequest, RenderSettings, Renderer, TraceBackend};
use neelab::scene::Scene;
use neelab::shaders::ShaderSources;

struct Result {
    image: Image,
    variance: Image,
    aovs: Vec<(Aov, Vec<[f32; 4]>)>,
    spp: u32,
    rays: u64,
}

/// Renders `settings` with `backend`, in bands of `band_rows` rows when given.
fn render(scene: &Scene, settings: &RenderSettings, backend: Backend, band_rows: Option<u32>) -> Result {
    let device = common::device();
    let settings = RenderSettings { backend, ..settings.clone() };
    let mut r = Renderer::new(&device, scene, settings.clone(), ShaderSources::default()).unwrap();
    let expected = if backend == Backend::Query { TraceBackend::Query } else { TraceBackend::Pipeline };
    assert_eq!(r.trace_backend(&settings), expected);
    while !r.is_complete() {
        match band_rows {
            Some(rows) => {
                r.render_rows(rows, 1).unwrap();
            }
            None => {
                r.render_pass().unwrap();
            }
        }
    }
    let (image, variance) = r.image_with_variance().unwrap();
    let aovs = r.aov_layers().unwrap().into_iter().map(|l| (l.aov, l.pixels)).collect();
    assert_eq!(device.validation_error_count(), 0, "validation: {:?}", device.validation().map(|v| v.messages()));
    Result { image, variance, aovs, spp: r.totals().spp, rays: r.totals().rays_traced }
}

/// Both backends on one scene and settings: bit-identical on a CPU device, and within
/// 4 standard errors of each other (whole-image sums, per channel) everywhere.
fn assert_backends_agree(scene: &Scene, settings: &RenderSettings, band_rows: Option<u32>, what: &str) {
    let device = common::device();
    if !device.info.ray_query {
        eprintln!("skipped: {} has no VK_KHR_ray_query", device.info.name);
        return;
    }
    let a = render(scene, settings, Backend::Pipeline, band_rows);
    let b = render(scene, settings, Backend::Query, band_rows);
    assert_eq!(a.spp, b.spp);
    for c in 0..3 {
        let (mut diff, mut var) = (0.0f64, 0.0f64);
        for i in 0..a.image.pixels.len() {
            diff += a.image.pixels[i][c] as f64 - b.image.pixels[i][c] as f64;
            var += (a.variance.pixels[i][c] as f64 + b.variance.pixels[i][c] as f64) / a.spp as f64;
        }
        let z = if var > 0.0 { diff / var.sqrt() } else { diff / 1e-30 };
        assert!(z.abs() < 4.0, "{what}: channel {c}: pipeline − query = {diff} ({z:.2} standard errors)");
    }
    if device.info.is_cpu {
        assert_eq!(a.rays, b.rays, "{what}: rays traced");
        let first_difference = a.image.pixels.iter().zip(&b.image.pixels).position(|(p, q)| p != q);
        assert_eq!(first_difference, None, "{what}: beauty differs at pixel index {first_difference:?}");
        assert_eq!(a.aovs.len(), b.aovs.len());
        for ((aov, p), (_, q)) in a.aovs.iter().zip(&b.aovs) {
            let first_difference = p.iter().zip(q).position(|(x, y)| x != y);
            assert_eq!(
                first_difference,
                None,
                "{what}: AOV {} differs at pixel index {first_difference:?}",
                aov.name()
            );
        }
    }
}

fn small(integrator: Integrator) -> RenderSettings {
    // 37 × 29: neither a multiple of 8, so the compute dispatch has invocations past the
    // image on both axes; a backend that let them run would overwrite the next row's pixels.
    RenderSettings { width: 37, height: 29, spp: 6, samples_per_pass: Some(3), integrator, ..Default::default() }
}

#[test]
fn every_integrator_gives_the_same_image_through_both_backends() {
    let scene = common::suite_scene("cornell");
    for integrator in Integrator::ALL {
        assert_backends_agree(&scene, &small(integrator), None, integrator.name());
    }
}

#[test]
fn every_aov_and_scene_feature_agrees_through_both_backends() {
    // Mirror, glossy metal, sun + sky environment, point/spot/directional lights, many lights.
    for name in ["mirror", "glossy", "sun", "punctual", "many_lights_1k"] {
        let scene = common::suite_scene(name);
        let settings = RenderSettings { aovs: Aov::ALL.to_vec(), ..small(Integrator::Mis) };
        assert_backends_agree(&scene, &settings, None, name);
    }
}

#[test]
fn the_light_tree_and_restir_agree_through_both_backends() {
    // ReSTIR's phases run in both entry points; the tree's walk in both integrators. (Off a
    // CPU device the 4-standard-error check is loose for ReSTIR: its samples are correlated,
    // so the per-pixel variance understates its error — docs/next-event-estimation.md, "ReSTIR DI".)
    let scene = common::suite_scene("many_lights_1k");
    for light_sampler in [LightSamplerKind::Tree, LightSamplerKind::Restir] {
        let settings =
            RenderSettings { light_sampler, aovs: vec![Aov::RestirW, Aov::LightPmf], ..small(Integrator::Mis) };
        assert_backends_agree(&scene, &settings, None, &format!("{light_sampler:?}"));
    }
}

#[test]
fn band_passes_agree_through_both_backends() {
    // Bands of 5 rows: the dispatch covers 8 rows, the launch 5 (or fewer at the bottom).
    let scene = common::suite_scene("cornell");
    assert_backends_agree(&scene, &small(Integrator::Mis), Some(5), "bands of 5 rows");
}

#[test]
fn the_path_probe_reads_the_same_through_both_backends() {
    let device = common::device();
    if !device.info.ray_query {
        return;
    }
    let scene = common::suite_scene("cornell");
    let request = ProbeRequest { x: 17, y: 20, detail_samples: 4, stat_samples: 64 };
    let probe = |backend: Backend| {
        let settings = RenderSettings { backend, ..small(Integrator::Mis) };
        let mut r = Renderer::new(&device, &scene, settings, ShaderSources::default()).unwrap();
        r.probe(&request).unwrap().to_json(&[], &[])
    };
    let (a, b) = (probe(Backend::Pipeline), probe(Backend::Query));
    assert!(a["samples"].as_array().is_some_and(|s| !s.is_empty()), "probe has samples: {a}");
    if device.info.is_cpu {
        assert_eq!(a, b);
    } else {
        assert_eq!(a["samples"].as_array().map(Vec::len), b["samples"].as_array().map(Vec::len));
    }
    assert_eq!(device.validation_error_count(), 0);
}

#[test]
fn auto_picks_ray_queries_on_a_cpu_device_and_the_pipeline_on_a_gpu() {
    let device = common::device();
    let expected =
        if device.info.is_cpu && device.info.ray_query { TraceBackend::Query } else { TraceBackend::Pipeline };
    assert_eq!(Backend::Auto.resolve(&device.info), Ok(expected));
    let settings = RenderSettings { width: 8, height: 8, spp: 1, ..Default::default() };
    let scene = common::suite_scene("cornell");
    let r = Renderer::new(&device, &scene, settings.clone(), ShaderSources::default()).unwrap();
    assert_eq!(r.trace_backend(&settings), expected);
}
