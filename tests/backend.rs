//! `--backend pipeline|query|software`: the integrator's one source traced through the
//! ray-tracing pipeline and through ray queries in a compute shader gives the same images, AOVs,
//! band passes and path probes. On a CPU device (lavapipe, where both compile through the same
//! LLVM back end) they are bit-identical; anywhere else they must agree within their
//! standard errors. neelab's own traversal (`software`) finds the same hits as the device's
//! with other roundings: the same paths, images equal to rounding, on every suite scene.
mod common;

use neelab::lights::LightSamplerKind;
use neelab::output::Image;
use neelab::render::{Aov, Backend, Integrator, ProbeRequest, RenderSettings, Renderer, TraceBackend, TraceKernel};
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
    let expected = match backend {
        Backend::Query => TraceBackend::Query,
        Backend::Software => TraceBackend::Software,
        _ => TraceBackend::Pipeline,
    };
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

/// The whole-image sums of `a` and `b` (`names`: "first − second") within 4 standard errors
/// of each other, per channel.
fn assert_sums_within_standard_errors(a: &Result, b: &Result, what: &str, names: &str) {
    assert_eq!(a.spp, b.spp);
    for c in 0..3 {
        let (mut diff, mut var) = (0.0f64, 0.0f64);
        for i in 0..a.image.pixels.len() {
            diff += a.image.pixels[i][c] as f64 - b.image.pixels[i][c] as f64;
            var += (a.variance.pixels[i][c] as f64 + b.variance.pixels[i][c] as f64) / a.spp as f64;
        }
        let z = if var > 0.0 { diff / var.sqrt() } else { diff / 1e-30 };
        assert!(z.abs() < 4.0, "{what}: channel {c}: {names} = {diff} ({z:.2} standard errors)");
    }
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
    assert_sums_within_standard_errors(&a, &b, what, "pipeline − query");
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

/// neelab's own BVH against the device's (ray queries) on one scene and settings. The two
/// trace the same rays with the same random numbers and find the same hits, but compute t
/// and the barycentrics with other roundings, so pixels differ in their last bits and a
/// path now and then takes another branch. Two checks: the whole-image sums within 4
/// standard errors (as for the other backends), and the images equal to rounding — the mean
/// absolute difference below 1e-4 of the mean (measured: 3e-8 to 2e-6 on the suite at 64²,
/// 256 spp). A wrong hit anywhere — a culled face seen, a mirrored winding, swapped
/// barycentrics, a missed leaf — moves whole regions and fails the second by orders of
/// magnitude; the rays traced must agree to 1e-3.
fn assert_software_traversal_agrees(scene: &Scene, settings: &RenderSettings, what: &str) {
    let device = common::device();
    if !device.info.ray_query {
        eprintln!("skipped: {} has no VK_KHR_ray_query", device.info.name);
        return;
    }
    let a = render(scene, settings, Backend::Query, None);
    let b = render(scene, settings, Backend::Software, None);
    assert_sums_within_standard_errors(&a, &b, what, "query − software");
    let (mut abs_diff, mut total) = (0.0f64, 0.0f64);
    for (p, q) in a.image.pixels.iter().zip(&b.image.pixels) {
        for c in 0..3 {
            abs_diff += (p[c] as f64 - q[c] as f64).abs();
            total += (p[c] as f64).abs();
        }
    }
    assert!(total > 0.0, "{what}: a black image tests nothing");
    let relative = abs_diff / total;
    assert!(relative < 1e-4, "{what}: the software traversal's image differs by {relative:.2e} of the mean");
    let rays = (a.rays as f64 - b.rays as f64).abs() / a.rays.max(1) as f64;
    assert!(rays < 1e-3, "{what}: rays traced {} against {}", a.rays, b.rays);
}

#[test]
fn the_software_traversal_finds_the_same_paths_on_every_suite_scene() {
    // Every scene of assets/scenes, so a scene added later is checked too.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().join(format!("{}.toml", e.file_name().to_string_lossy())).exists())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert!(names.len() >= 10, "suite scenes: {names:?}");
    for name in &names {
        let scene = common::suite_scene(name);
        assert_software_traversal_agrees(&scene, &small(Integrator::Mis), name);
    }
    let scene = common::suite_scene("cornell");
    for integrator in Integrator::ALL {
        let settings = RenderSettings { aovs: Aov::ALL.to_vec(), ..small(integrator) };
        assert_software_traversal_agrees(&scene, &settings, integrator.name());
    }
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

/// `--invocation-reorder` regroups the pipeline's path rays before their hit shaders run and
/// changes no arithmetic of the integrator: where the device offers it, every integrator's image
/// with it agrees with the image without it within their standard errors (not bit for bit: the
/// compiler may schedule the two raygens' arithmetic apart). Where the device does not offer
/// it, the renderer refuses the setting, naming the extension; that is all lavapipe can check.
#[test]
fn invocation_reorder_agrees_with_the_pipeline_where_the_device_offers_it() {
    let device = common::device();
    let scene = common::suite_scene("cornell");
    let reordered =
        |integrator| RenderSettings { invocation_reorder: true, backend: Backend::Pipeline, ..small(integrator) };
    if !device.info.invocation_reorder {
        let refused = Renderer::new(&device, &scene, reordered(Integrator::Mis), ShaderSources::default());
        let error = refused.err().expect("the setting is refused").to_string();
        assert!(error.contains("VK_NV_ray_tracing_invocation_reorder"), "{error}");
        eprintln!(
            "{} does not offer VK_NV_ray_tracing_invocation_reorder: only the refusal was checked",
            device.info.name
        );
        return;
    }
    for integrator in Integrator::ALL {
        let plain = render(&scene, &small(integrator), Backend::Pipeline, None);
        let with = render(&scene, &reordered(integrator), Backend::Pipeline, None);
        assert_sums_within_standard_errors(&plain, &with, integrator.name(), "plain − reordered");
    }
}

#[test]
fn auto_picks_the_software_traversal_on_a_cpu_device_and_the_pipeline_on_a_gpu() {
    let device = common::device();
    let expected =
        if device.info.is_cpu && device.info.ray_query { TraceBackend::Software } else { TraceBackend::Pipeline };
    assert_eq!(Backend::Auto.resolve(&device.info), Ok(expected));
    let settings = RenderSettings { width: 8, height: 8, spp: 1, ..Default::default() };
    let scene = common::suite_scene("cornell");
    let r = Renderer::new(&device, &scene, settings.clone(), ShaderSources::default()).unwrap();
    assert_eq!(r.trace_backend(&settings), expected);
}

/// The bench's trace-only kernels (`neelab bench --ceiling`) compile and trace through every
/// backend, and trace the same rays: identical counts through the pipeline and ray queries on
/// a CPU device, the software traversal's within 1e-3 (its hits end the same paths, to rounding).
#[test]
fn the_trace_only_kernels_run_through_every_backend() {
    let device = common::device();
    if !device.info.ray_query {
        return;
    }
    let scene = common::suite_scene("cornell");
    let mut r = Renderer::new(&device, &scene, small(Integrator::Mis), ShaderSources::default()).unwrap();
    for kernel in TraceKernel::ALL {
        let [pipeline, query, software] = [TraceBackend::Pipeline, TraceBackend::Query, TraceBackend::Software]
            .map(|backend| r.trace_benchmark(kernel, backend, 2).unwrap().rays);
        assert!(pipeline >= 2 * 37 * 29, "{kernel:?}: {pipeline} rays");
        if device.info.is_cpu {
            assert_eq!(pipeline, query, "{kernel:?}");
        }
        let difference = (query as f64 - software as f64).abs() / query as f64;
        assert!(
            difference < 1e-3,
            "{kernel:?}: {software} rays through the software traversal, {query} through queries"
        );
    }
    assert_eq!(device.validation_error_count(), 0);
}
