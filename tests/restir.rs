//! ReSTIR DI (`--light-sampler restir`, issue 11) on the device. Its samples are correlated —
//! along a pixel's chain (temporal reuse) and between neighbouring pixels (spatial reuse) —
//! so the per-pixel variance does not give its error: every statistic here comes from
//! independent replicas (different seeds), compared with a `mis` + `power` reference.
mod common;

use common::*;
use neelab::lights::LightSamplerKind;
use neelab::output::Image;
use neelab::render::{
    Integrator, RenderSettings, Renderer, RestirMode, RestirSettings, RestirVisibility, RestirWeights,
};
use neelab::scene::{ObjWriter, Scene};
use neelab::shaders::ShaderSources;
use std::path::Path;

const SIZE: u32 = 32;

/// A floor with a wall and a block, 80 small lights over four decades under a partial
/// ceiling (most of the floor sees only some of them), two lights facing away (their
/// candidates have p̂ = 0), a point light, and a dim sky seen past the ceiling (escaped
/// pixels: empty reservoirs).
fn many_light_scene(dir: &Path) -> Scene {
    let mut obj = ObjWriter::default();
    obj.object("floor", "grey");
    obj.quad([[-2.0, 0.0, -2.0], [2.0, 0.0, -2.0], [2.0, 0.0, 2.0], [-2.0, 0.0, 2.0]], [0.0, 1.0, 0.0]);
    obj.object("wall", "grey");
    obj.quad([[0.0, 0.0, -2.0], [0.0, 0.0, 0.5], [0.0, 1.2, 0.5], [0.0, 1.2, -2.0]], [1.0, 0.0, 0.0]);
    obj.object("ceiling", "grey");
    obj.quad([[-2.0, 1.6, -2.0], [2.0, 1.6, -2.0], [2.0, 1.6, 0.0], [-2.0, 1.6, 0.0]], [0.0, -1.0, 0.0]);
    obj.object("block", "grey");
    obj.rotated_box(0.9, 0.6, [0.4, 0.5, 0.4], 30.0);
    let mut mtl = String::from("newmtl grey\nKd 0.6 0.6 0.6\n");
    for k in 0..80u32 {
        let (x, z) = (-1.8 + 3.6 * (k % 10) as f64 / 9.0, -1.8 + 1.6 * (k / 10) as f64 / 7.0);
        let e = 10f64.powf(-1.0 + 4.0 * ((k * 37) % 80) as f64 / 79.0);
        mtl.push_str(&format!("newmtl l{k}\nKd 0 0 0\nKe {e:e} {:e} {:e}\n", e * 0.8, e * 0.6));
        obj.object(&format!("l{k}"), &format!("l{k}"));
        let s = 0.04;
        obj.triangle([[x - s, 1.55, z - s], [x + s, 1.55, z - s], [x, 1.55, z + s]]);
    }
    // Two lights facing up, into the ceiling: never anything but p̂ = 0 below.
    mtl.push_str("newmtl up\nKd 0 0 0\nKe 50 50 50\n");
    obj.object("up", "up");
    obj.quad([[-0.5, 1.5, -1.0], [-0.3, 1.5, -1.0], [-0.3, 1.5, -0.8], [-0.5, 1.5, -0.8]], [0.0, 1.0, 0.0]);
    write(dir, "rooms.obj", &obj.finish("", "rooms.mtl"));
    write(dir, "rooms.mtl", &mtl);
    let toml = write(
        dir,
        "rooms.toml",
        "[camera]\nfrom = [1.4, 1.1, 2.4]\nto = [-0.3, -0.2, -0.8]\nvfov = 50\n[[mesh]]\npath = \"rooms.obj\"\n\
         [[light]]\ntype = \"point\"\nposition = [1.2, 1.0, -1.0]\nintensity = [0.3, 0.3, 0.3]\n\
         [environment]\ncolor = [0.05, 0.06, 0.08]\n",
    );
    Scene::load(&toml).unwrap()
}

/// Direct light only unless said otherwise (`max_bounces` 1): ReSTIR is a direct-light
/// estimator, and paths through the small bright lights' surroundings would add heavy tails.
fn settings(integrator: Integrator, light_sampler: LightSamplerKind, spp: u32, seed: u32) -> RenderSettings {
    RenderSettings {
        width: SIZE,
        height: SIZE,
        spp,
        seed,
        max_bounces: 1,
        integrator,
        light_sampler,
        samples_per_pass: Some(8),
        sampler: neelab::sampling::sobol::SamplerKind::Independent,
        ..RenderSettings::default()
    }
}

/// The green channel's mean over each region: the whole image, then its four quadrants.
fn region_means(image: &Image) -> [f64; 5] {
    let mut sums = [0.0f64; 5];
    let mut counts = [0.0f64; 5];
    for y in 0..image.height {
        for x in 0..image.width {
            let v = image.pixel(x, y)[1] as f64;
            let q = 1 + (x >= image.width / 2) as usize + 2 * (y >= image.height / 2) as usize;
            for r in [0, q] {
                sums[r] += v;
                counts[r] += 1.0;
            }
        }
    }
    std::array::from_fn(|r| sums[r] / counts[r])
}

/// Region means of the reference with their standard errors (its samples are independent).
fn reference(scene: &Scene, max_bounces: u32) -> ([f64; 5], [f64; 5]) {
    let s = RenderSettings { max_bounces, ..settings(Integrator::Mis, LightSamplerKind::Power, 1024, 99) };
    let r = render_with_variance(scene, s);
    let means = region_means(&r.mean);
    let mut var = [0.0f64; 5];
    let mut counts = [0.0f64; 5];
    for y in 0..SIZE {
        for x in 0..SIZE {
            let v = r.variance.pixel(x, y)[1] as f64 / r.totals.spp as f64;
            let q = 1 + (x >= SIZE / 2) as usize + 2 * (y >= SIZE / 2) as usize;
            for k in [0, q] {
                var[k] += v;
                counts[k] += 1.0;
            }
        }
    }
    (means, std::array::from_fn(|k| var[k].sqrt() / counts[k]))
}

/// Region means over `replicas` independent renders (seeds 1, 2, …): (mean, standard error).
fn replicated(scene: &Scene, s: RenderSettings, replicas: u32) -> ([f64; 5], [f64; 5]) {
    let device = device();
    let mut renderer = Renderer::new(&device, scene, s.clone(), ShaderSources::default()).unwrap();
    let mut per_replica = Vec::new();
    for seed in 1..=replicas {
        renderer.set_settings(RenderSettings { seed, ..s.clone() }).unwrap();
        while !renderer.is_complete() {
            renderer.render_pass().unwrap();
        }
        assert_eq!(renderer.totals().nonfinite_samples, 0, "non-finite samples");
        per_replica.push(region_means(&renderer.image().unwrap()));
    }
    assert_eq!(device.validation_error_count(), 0, "validation messages");
    let n = replicas as f64;
    let mean: [f64; 5] = std::array::from_fn(|k| per_replica.iter().map(|m| m[k]).sum::<f64>() / n);
    let se = std::array::from_fn(|k| {
        (per_replica.iter().map(|m| (m[k] - mean[k]).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt()
    });
    (mean, se)
}

/// The Šidák threshold on |z| for `tests` two-sided tests at 1 % family-wise, z following
/// Student's t with `replicas` − 1 degrees of freedom (the standard error comes from replicas).
fn sidak_threshold(tests: usize, replicas: u32) -> f64 {
    let per_test = 1.0 - 0.99f64.powf(1.0 / tests as f64);
    neelab::stats::student_t_two_sided_quantile(per_test, (replicas - 1) as f64)
}

/// Compares replica region means with the reference's, prints every z and records in
/// `failures` those past `threshold`, each named by `label` and its region.
fn check_regions(
    label: &str,
    (mean, se): ([f64; 5], [f64; 5]),
    (reference, reference_se): ([f64; 5], [f64; 5]),
    threshold: f64,
    failures: &mut Vec<String>,
) {
    for k in 0..5 {
        let z = (mean[k] - reference[k]) / (se[k].powi(2) + reference_se[k].powi(2)).sqrt();
        eprintln!("{label}, region {k}: {:.5} ± {:.5} against {:.5}: z = {z:.2}", mean[k], se[k], reference[k]);
        if z.abs() > threshold {
            failures.push(format!("{label}, region {k}: z = {z:.2}"));
        }
    }
}

/// Unbiased ReSTIR agrees with `mis` + `power` over the whole image and each quadrant — with
/// `mis` for direct light (candidates from the power sampler, and from the tree), and with
/// `nee` and the tree after the first hit for two bounces, at the auto radius (1.5 px here);
/// and with far neighbours (20 px of the 32² image: surfaces that pass the similarity test but
/// see other lights), by both MIS weights, 1/Z and the balance heuristic. The biased mode's
/// bias is measured and printed. (Planted bugs: reservoirs passing on samples their own surface cannot see made
/// this +4.5 %, z = 3.9, before it was fixed; ReSTIR's MIS weight left at 1 — the emission the
/// first BSDF ray finds counted twice — fails it too, z = 6–29.)
#[test]
fn unbiased_restir_agrees_with_mis_and_power() {
    let dir = tempfile::tempdir().unwrap();
    let scene = many_light_scene(dir.path());
    let replicas = 16;
    let configs = [
        (Integrator::Mis, 1, LightSamplerKind::Power, None, RestirWeights::Z, RestirVisibility::Reuse),
        (Integrator::Mis, 1, LightSamplerKind::Tree, None, RestirWeights::Z, RestirVisibility::Reuse),
        (Integrator::Nee, 2, LightSamplerKind::Power, None, RestirWeights::Z, RestirVisibility::Reuse),
        (Integrator::Mis, 1, LightSamplerKind::Power, Some(20.0), RestirWeights::Z, RestirVisibility::Reuse),
        (Integrator::Mis, 1, LightSamplerKind::Power, Some(20.0), RestirWeights::Balance, RestirVisibility::Reuse),
        (Integrator::Mis, 1, LightSamplerKind::Power, None, RestirWeights::Z, RestirVisibility::Shading),
        (Integrator::Nee, 2, LightSamplerKind::Power, Some(20.0), RestirWeights::Balance, RestirVisibility::Shading),
    ];
    // Šidák over the 5 regions × 7 unbiased configurations at α = 0.01 (0.00029 per test, two-
    // sided). The standard error comes from 16 replicas, so z follows Student's t with 15
    // degrees of freedom (the reference's error is 3–10× smaller): 4.70, where the normal's 3.63
    // would fail a correct estimator about one run in 10, not one in 100.
    let threshold = sidak_threshold(5 * configs.len(), replicas);
    let mut failures = Vec::new();
    let mut references = std::collections::HashMap::new();
    for (integrator, bounces, source, radius, weights, visibility) in configs {
        let (reference, reference_se) = *references.entry(bounces).or_insert_with(|| reference(&scene, bounces));
        let s = RenderSettings {
            max_bounces: bounces,
            restir: RestirSettings { source, radius, weights, visibility, ..RestirSettings::default() },
            ..settings(integrator, LightSamplerKind::Restir, 16, 1)
        };
        let source = neelab::cli::keys::value_name(source);
        let weights = neelab::cli::keys::value_name(weights);
        let visibility = neelab::cli::keys::value_name(visibility);
        let radius = radius.map_or("auto".to_string(), |r| format!("{r} px"));
        let label = format!(
            "{} + restir unbiased from {source}, weights {weights}, visibility {visibility}, radius {radius}, {bounces} bounces",
            integrator.name()
        );
        check_regions(&label, replicated(&scene, s, replicas), (reference, reference_se), threshold, &mut failures);
    }
    assert!(failures.is_empty(), "unbiased ReSTIR disagrees with mis + power (threshold {threshold:.2}): {failures:?}");

    // The biased mode: measured and stated, not asserted to be zero.
    let (reference, reference_se) = references[&1];
    let s = RenderSettings {
        restir: RestirSettings { mode: RestirMode::Biased, ..RestirSettings::default() },
        ..settings(Integrator::Mis, LightSamplerKind::Restir, 16, 1)
    };
    let (mean, se) = replicated(&scene, s, replicas);
    let bias = mean[0] / reference[0] - 1.0;
    let z = (mean[0] - reference[0]) / (se[0].powi(2) + reference_se[0].powi(2)).sqrt();
    eprintln!(
        "biased ReSTIR: image mean {:.5} ± {:.5} against {:.5}: bias {:+.2} % (z = {z:.1})",
        mean[0],
        se[0],
        reference[0],
        100.0 * bias
    );
    assert!(bias.is_finite() && bias.abs() < 0.5, "the biased mode is off by {:.1} %", 100.0 * bias);
}

/// A small dim panel light 30 cm above a floor among bright small lamps higher up: at the
/// floor below it the panel is most of the light and the light tree ranks it first, but the
/// power sampler — ReSTIR's candidate source — draws it 0.8 % of the time. This is where the
/// MIS proxy's cap (`restir_proxy_pmf`: the tree's pmf, at most M (k + 1) × the source's)
/// binds: with M = 1 and k = 0 the proxy is the power pmf there, BSDF sampling keeps the
/// panel, and both MIS sides must read the same capped proxy. Unbiased ReSTIR with those
/// settings and with the defaults agrees with `mis` + `power` over the image and each
/// quadrant (16 replicas, Student's t, Šidák over the 10 tests: 4.07). (Planted: the
/// emitter-hit side reading the tree's pmf without the cap fails it at M = 1, z = −8.9.)
#[test]
fn the_mis_proxy_cap_keeps_restir_unbiased_next_to_a_dim_panel() {
    let dir = tempfile::tempdir().unwrap();
    let mut obj = ObjWriter::default();
    obj.object("floor", "grey");
    obj.quad([[-2.0, 0.0, -2.0], [2.0, 0.0, -2.0], [2.0, 0.0, 2.0], [-2.0, 0.0, 2.0]], [0.0, 1.0, 0.0]);
    let mut mtl = String::from("newmtl grey\nKd 0.6 0.6 0.6\nnewmtl panel\nKd 0 0 0\nKe 5 5 5\n");
    obj.object("panel", "panel");
    obj.quad([[-0.1, 0.3, -0.1], [-0.1, 0.3, 0.1], [0.1, 0.3, 0.1], [0.1, 0.3, -0.1]], [0.0, -1.0, 0.0]);
    mtl.push_str("newmtl lamp\nKd 0 0 0\nKe 200 200 200\n");
    for k in 0..40u32 {
        let (x, z) = (-1.8 + 3.6 * (k % 8) as f64 / 7.0, -1.8 + 3.6 * (k / 8) as f64 / 4.0);
        obj.object(&format!("lamp{k}"), "lamp");
        let s = 0.04;
        obj.triangle([[x - s, 2.0, z - s], [x + s, 2.0, z - s], [x, 2.0, z + s]]);
    }
    write(dir.path(), "panel.obj", &obj.finish("", "panel.mtl"));
    write(dir.path(), "panel.mtl", &mtl);
    let toml = write(
        dir.path(),
        "panel.toml",
        "[camera]\nfrom = [0.0, 1.2, 2.2]\nto = [0.0, 0.0, 0.0]\nvfov = 55\n[[mesh]]\npath = \"panel.obj\"\n",
    );
    let scene = Scene::load(&toml).unwrap();
    let replicas = 16;
    let reference = reference(&scene, 1);
    let default = RestirSettings::default();
    let configs = [(1, 0), (default.candidates, default.neighbours)];
    let threshold = sidak_threshold(5 * configs.len(), replicas);
    let mut failures = Vec::new();
    for (candidates, neighbours) in configs {
        let s = RenderSettings {
            restir: RestirSettings { candidates, neighbours, ..default },
            ..settings(Integrator::Mis, LightSamplerKind::Restir, 16, 1)
        };
        let label = format!("panel, M {candidates}, k {neighbours}");
        check_regions(&label, replicated(&scene, s, replicas), reference, threshold, &mut failures);
    }
    assert!(failures.is_empty(), "unbiased ReSTIR disagrees with mis + power (threshold {threshold:.2}): {failures:?}");
}

/// Temporal reuse follows a moving camera (the inspector's case): the first sample after a
/// move finds each pixel's history where the old camera saw the same surface point, and stays
/// unbiased. The camera dollies a quarter of the way towards its target, so every surface's
/// distance changes by about 25 %: a history looked up at the same pixel (no reprojection)
/// fails the 10 % depth test nearly everywhere, and so does a history dropped at the move.
/// Replicas (seeds): 3 spp at the first camera, then 1 spp at the second, whose image is
/// compared with a `mis` + `power` reference rendered from the second camera.
#[test]
fn temporal_reuse_follows_a_moving_camera() {
    let dir = tempfile::tempdir().unwrap();
    let scene = many_light_scene(dir.path());
    let toml = std::fs::read_to_string(dir.path().join("rooms.toml")).unwrap();
    let moved_toml = toml.replace("from = [1.4, 1.1, 2.4]", "from = [0.975, 0.775, 1.6]");
    assert_ne!(moved_toml, toml);
    let moved_scene = Scene::load(&write(dir.path(), "rooms_moved.toml", &moved_toml)).unwrap();
    let (first, second) = (scene.camera_or_default(), moved_scene.camera_or_default());
    let (reference, reference_se) = reference(&moved_scene, 1);
    let device = device();
    let base =
        RenderSettings { samples_per_pass: Some(1), ..settings(Integrator::Mis, LightSamplerKind::Restir, 64, 1) };
    let mut renderer = Renderer::new(&device, &scene, base.clone(), ShaderSources::default()).unwrap();
    let replicas = 48;
    let (mut per_replica, mut reused) = (Vec::new(), Vec::new());
    for seed in 1..=replicas {
        renderer.set_settings(RenderSettings { seed, ..base.clone() }).unwrap();
        renderer.set_camera(first.clone()).unwrap();
        for _ in 0..3 {
            renderer.render_pass().unwrap();
        }
        renderer.set_camera(second.clone()).unwrap();
        renderer.render_pass().unwrap();
        assert_eq!(renderer.totals().spp, 1);
        assert_eq!(renderer.totals().nonfinite_samples, 0, "non-finite samples");
        per_replica.push(region_means(&renderer.image().unwrap()));
        // Plane 0: the first sample's initial reservoirs after temporal reuse.
        let reservoirs = renderer.reservoirs().unwrap();
        let surfaces: Vec<_> = reservoirs[..(SIZE * SIZE) as usize]
            .iter()
            .filter(|r| r.material != neelab::gpu_types::NO_MATERIAL)
            .collect();
        let candidates = base.restir.candidates as f32;
        reused.push(surfaces.iter().filter(|r| r.m > candidates).count() as f64 / surfaces.len().max(1) as f64);
    }
    assert_eq!(device.validation_error_count(), 0, "validation messages");
    let reused = reused.iter().sum::<f64>() / reused.len() as f64;
    eprintln!("after the move, {:.1} % of the surface pixels reused their history", 100.0 * reused);
    assert!(reused > 0.5, "only {:.1} % of the pixels found their history after the move", 100.0 * reused);
    // Šidák over the 5 regions at α = 0.01, two-sided, Student's t with 47 degrees of freedom.
    let threshold = 3.272;
    let n = replicas as f64;
    let mut failures = Vec::new();
    for k in 0..5 {
        let mean = per_replica.iter().map(|m| m[k]).sum::<f64>() / n;
        let se = (per_replica.iter().map(|m| (m[k] - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
        let z = (mean - reference[k]) / (se.powi(2) + reference_se[k].powi(2)).sqrt();
        eprintln!("moved camera, region {k}: {mean:.5} ± {se:.5} against {:.5}: z = {z:.2}", reference[k]);
        if z.abs() > threshold {
            failures.push(format!("region {k}: z = {z:.2}"));
        }
    }
    assert!(failures.is_empty(), "ReSTIR after a camera move disagrees with mis + power: {failures:?}");
}

/// Reservoirs stay finite and non-negative with candidates of zero target, empty reservoirs
/// (sky pixels), every reuse option, a moved camera, the biased mode and the balance weights.
#[test]
fn reservoirs_never_hold_nan_or_inf() {
    let dir = tempfile::tempdir().unwrap();
    let scene = many_light_scene(dir.path());
    let device = device();
    let base = settings(Integrator::Mis, LightSamplerKind::Restir, 12, 3);
    let mut renderer = Renderer::new(&device, &scene, base.clone(), ShaderSources::default()).unwrap();
    let variants = [
        RestirSettings::default(),
        RestirSettings { mode: RestirMode::Biased, neighbours: 8, radius: Some(40.0), ..RestirSettings::default() },
        RestirSettings { candidates: 1, neighbours: 0, history: 0, ..RestirSettings::default() },
        RestirSettings { history: 1000, chain: 1000, ..RestirSettings::default() },
        RestirSettings {
            weights: RestirWeights::Balance,
            neighbours: 8,
            radius: Some(40.0),
            ..RestirSettings::default()
        },
        RestirSettings { visibility: RestirVisibility::Shading, neighbours: 8, ..RestirSettings::default() },
        RestirSettings {
            mode: RestirMode::Biased,
            visibility: RestirVisibility::Shading,
            radius: Some(40.0),
            ..RestirSettings::default()
        },
    ];
    for (i, restir) in variants.into_iter().enumerate() {
        renderer.set_settings(RenderSettings { restir, ..base.clone() }).unwrap();
        if i == 3 {
            // Half the samples, then a moved camera: the history is found by reprojection,
            // where the old camera saw the surface at all (disoccluded pixels start afresh).
            for _ in 0..2 {
                renderer.render_pass().unwrap();
            }
            let mut cam = scene.camera_or_default();
            cam.from += glam::Vec3::new(0.3, 0.0, 0.0);
            renderer.set_camera(cam).unwrap();
        }
        while !renderer.is_complete() {
            renderer.render_pass().unwrap();
        }
        assert_eq!(renderer.totals().nonfinite_samples, 0, "variant {i}: non-finite samples");
        let reservoirs = renderer.reservoirs().unwrap();
        assert_eq!(reservoirs.len(), 3 * (SIZE * SIZE) as usize);
        let plane = |p: usize| &reservoirs[p * (SIZE * SIZE) as usize..(p + 1) * (SIZE * SIZE) as usize];
        let (mut empty, mut held) = (0, 0);
        for r in plane(1) {
            if r.material == neelab::gpu_types::NO_MATERIAL {
                empty += 1;
                continue;
            }
            assert!(r.w.is_finite() && r.w >= 0.0, "variant {i}: W = {}", r.w);
            assert!(r.m.is_finite() && r.m >= 0.0, "variant {i}: M = {}", r.m);
            assert!(r.w_sum.is_finite() && r.w_sum >= 0.0, "variant {i}: w_sum = {}", r.w_sum);
            if r.light != neelab::gpu_types::NO_LIGHT && r.w > 0.0 {
                held += 1;
                assert!(r.target > 0.0, "variant {i}: a held sample of target {}", r.target);
            }
        }
        assert!(empty > 0 && held > 0, "variant {i}: {empty} sky pixels, {held} reservoirs holding a sample");
    }
    assert_eq!(device.validation_error_count(), 0, "validation messages");
}

/// The probe shows the reservoir that won at the first hit: its light, W and M, and what it
/// added — the same reservoir the last pass shaded (read back), and an AOV of W.
#[test]
fn the_probe_and_the_aovs_show_the_reservoir() {
    use neelab::render::{Aov, ProbeRequest};
    let dir = tempfile::tempdir().unwrap();
    let scene = many_light_scene(dir.path());
    let device = device();
    let s = RenderSettings {
        aovs: vec![Aov::RestirW, Aov::RestirM],
        ..settings(Integrator::Mis, LightSamplerKind::Restir, 8, 5)
    };
    let mut renderer = Renderer::new(&device, &scene, s, ShaderSources::default()).unwrap();
    while !renderer.is_complete() {
        renderer.render_pass().unwrap();
    }
    // A floor pixel near the bottom of the image.
    let (x, y) = (SIZE / 2, SIZE - 3);
    let shaded = renderer.reservoirs().unwrap()[(SIZE * SIZE + y * SIZE + x) as usize];
    let p = renderer.probe(&ProbeRequest { x, y, detail_samples: 1, stat_samples: 1 }).unwrap();
    let r = p.samples[0].vertices[0].restir.expect("a ReSTIR event at the first hit");
    assert_eq!(r.w, shaded.w, "the probed reservoir is the one the last pass left");
    assert_eq!(r.m, shaded.m);
    assert_eq!(r.light, (shaded.light != neelab::gpu_types::NO_LIGHT).then_some(shaded.light));
    assert!(r.m >= 16.0, "M {} counts at least the initial candidates", r.m);
    let layers = renderer.aov_layers().unwrap();
    let w_layer = layers.iter().find(|l| l.aov == Aov::RestirW).unwrap();
    let m_layer = layers.iter().find(|l| l.aov == Aov::RestirM).unwrap();
    let at = (y * SIZE + x) as usize;
    assert!(
        w_layer.pixels[at][0] > 0.0 && m_layer.pixels[at][0] >= 16.0,
        "AOVs {:?} {:?}",
        w_layer.pixels[at],
        m_layer.pixels[at]
    );
    assert_eq!(device.validation_error_count(), 0);
}
