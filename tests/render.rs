//! Renders on the Vulkan device (lavapipe in CI) checked against known answers.
mod common;

use neelab::render::ShaderFeatures;

use common::*;
use neelab::render::{Integrator, RenderSettings};
use neelab::scene::Scene;

fn settings(width: u32, height: u32, spp: u32, max_bounces: u32) -> RenderSettings {
    RenderSettings { width, height, spp, max_bounces, ..RenderSettings::default() }
}

/// In a closed box whose walls emit 1 and reflect 0.5, a path with at most B scattering events
/// carries exactly Σ_{k=0..B} 0.5^k = 2 − 0.5^B while Russian roulette is off: every bounce
/// hits a wall. This pins down `max_bounces` semantics and one-sided emission exactly.
#[test]
fn closed_box_max_bounces_are_exact() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::load(&closed_box_scene(dir.path(), 0.5, 1.0)).unwrap();
    for (bounces, expected) in [(0u32, 1.0f32), (1, 1.5), (2, 1.75), (4, 1.9375)] {
        let s = RenderSettings { rr_start_bounce: 100, integrator: Integrator::Bsdf, ..settings(16, 16, 2, bounces) };
        let (image, _) = render(&scene, s);
        for p in &image.pixels {
            for c in p {
                assert!((c - expected).abs() < 1e-5, "max_bounces {bounces}: pixel {c}, expected {expected}");
            }
        }
    }
}

/// With Russian roulette (unbiased) and many bounces the same box converges to
/// L = Le / (1 − ρ) = 2 (less 0.5^(B+1)) for every unbiased integrator (every wall is a light,
/// so NEE and MIS do real work); checked within 4 standard errors of the image mean.
#[test]
fn closed_box_converges_to_le_over_one_minus_albedo() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::load(&closed_box_scene(dir.path(), 0.5, 1.0)).unwrap();
    let bounces = 24;
    let expected = 2.0 - 0.5f64.powi(bounces as i32 + 1);
    for integrator in [Integrator::Bsdf, Integrator::Nee, Integrator::Mis] {
        let r = render_with_variance(&scene, RenderSettings { integrator, ..settings(32, 32, 8, bounces) });
        let z = image_z(&r, &vec![[expected; 3]; 32 * 32]);
        assert!(z.abs() < 4.0, "{}: z = {z:.2}, mean {:?}, expected {expected}", integrator.name(), r.mean.mean());
        assert!(r.totals.rays_traced > 32 * 32 * 8 * 3);
    }
    // Double counting is visible here too: every bounce's direct light counts twice.
    let r = render_with_variance(
        &scene,
        RenderSettings { integrator: Integrator::NeeBsdf, ..settings(32, 32, 8, bounces) },
    );
    assert!(image_z(&r, &vec![[expected; 3]; 32 * 32]) > 10.0, "nee+bsdf must overshoot");
}

#[test]
fn same_seed_is_bit_identical_and_another_seed_differs() {
    let scene = Scene::load_default().unwrap();
    let s = settings(24, 24, 3, 4);
    let (a, _) = render(&scene, s.clone());
    let (b, _) = render(&scene, s.clone());
    let bits = |img: &neelab::output::Image| img.pixels.iter().flat_map(|p| p.map(f32::to_bits)).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b), "same seed, same device: identical bits");
    let (c, _) = render(&scene, RenderSettings { seed: 7, ..s });
    assert_ne!(bits(&a), bits(&c));
}

/// A mirror of reflectance 0.5 in front of an emitter of radiance 1 shows exactly 0.5 with
/// one bounce, and the emitter seen from behind shows nothing (front-side emission).
#[test]
fn mirror_reflects_front_side_emission() {
    let dir = tempfile::tempdir().unwrap();
    let mut obj = neelab::scene::ObjWriter::default();
    // The camera at z = 2 looks down −z at a mirror at z = 0 facing +z; the emitter is a big
    // quad at z = 1 facing −z (towards the mirror), so the camera sees its back side.
    obj.object("mirror", "mirror");
    obj.quad([[-10.0, -10.0, 0.0], [10.0, -10.0, 0.0], [10.0, 10.0, 0.0], [-10.0, 10.0, 0.0]], [0.0, 0.0, 1.0]);
    obj.object("emitter", "emitter");
    obj.quad([[-10.0, -10.0, 1.0], [10.0, -10.0, 1.0], [10.0, 10.0, 1.0], [-10.0, 10.0, 1.0]], [0.0, 0.0, -1.0]);
    write(dir.path(), "m.obj", &obj.finish("", "m.mtl"));
    write(dir.path(), "m.mtl", "newmtl mirror\nKs 0.5 0.5 0.5\nillum 5\nnewmtl emitter\nKd 0 0 0\nKe 1 1 1\n");
    // The camera sits between the emitter (behind it, z = 1) and the mirror.
    let toml = write(
        dir.path(),
        "m.toml",
        "[camera]\nfrom = [0, 0, 0.5]\nto = [0, 0, -1]\nvfov = 60\n[[mesh]]\npath = \"m.obj\"\n",
    );
    let scene = Scene::load(&toml).unwrap();
    assert!(ShaderFeatures::of(&scene).mirror);
    let (image, _) = render(&scene, RenderSettings { rr_start_bounce: 100, ..settings(8, 8, 2, 1) });
    for p in &image.pixels {
        assert!((p[0] - 0.5).abs() < 1e-6, "mirror pixel {p:?}");
    }
    // Behind the emitter, looking at its back: black.
    let toml = write(
        dir.path(),
        "back.toml",
        "[camera]\nfrom = [0, 0, 2]\nto = [0, 0, -1]\nvfov = 60\n[[mesh]]\npath = \"m.obj\"\n",
    );
    let (image, _) = render(&Scene::load(&toml).unwrap(), settings(8, 8, 1, 0));
    assert!(image.pixels.iter().all(|p| *p == [0.0; 3]), "back side of an emitter must be black");
}

/// Camera rays that escape see the lat-long map by the documented convention: for every pixel
/// whose footprint lies inside one texel, the pixel equals that texel × scale exactly.
#[test]
fn environment_map_follows_the_lat_long_convention() {
    use glam::Vec3;
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (8usize, 4usize);
    let texel = |i: usize, j: usize| [i as f32 + 1.0, j as f32 + 1.0, (i * h + j) as f32 * 0.5];
    exr::prelude::write_rgb_file(dir.path().join("env.exr"), w, h, |i, j| {
        let t = texel(i, j);
        (t[0], t[1], t[2])
    })
    .unwrap();
    let toml = write(
        dir.path(),
        "env.toml",
        "[camera]\nfrom = [0, 0, 0]\nto = [0.3, 0.2, -1]\nvfov = 100\n[environment]\npath = \"env.exr\"\nscale = 2.0\n",
    );
    let scene = Scene::load(&toml).unwrap();
    let (width, height) = (32u32, 24u32);
    let (image, _) = render(&scene, settings(width, height, 4, 0));
    let cam = scene.camera_or_default();
    let dir_at = |x: f32, y: f32| cam.ray_direction(width, height, x, y).unwrap();
    let texel_of = |d: Vec3| {
        let (u, v) = neelab::scene::EnvironmentMap::direction_to_uv(d);
        (((u * w as f32) as usize).min(w - 1), ((v * h as f32) as usize).min(h - 1))
    };
    let mut checked = 0;
    for y in 0..height {
        for x in 0..width {
            let corners = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
                .map(|(dx, dy)| texel_of(dir_at(x as f32 + dx, y as f32 + dy)));
            if corners.iter().all(|c| *c == corners[0]) {
                let (i, j) = corners[0];
                let expect = texel(i, j).map(|c| c * 2.0);
                let got = image.pixel(x, y);
                for c in 0..3 {
                    assert!(
                        (got[c] - expect[c]).abs() <= 1e-5 * expect[c].max(1.0),
                        "pixel ({x},{y}) {got:?} vs texel ({i},{j}) {expect:?}"
                    );
                }
                checked += 1;
            }
        }
    }
    assert!(checked > 300, "only {checked} pixels inside single texels");
}

#[test]
fn default_scene_renders_finite_and_lit() {
    let scene = Scene::load_default().unwrap();
    let (image, totals) = render(&scene, settings(32, 32, 4, 4));
    assert_eq!(totals.spp, 4);
    let mean = image.mean();
    assert!(mean.iter().all(|m| *m > 0.01), "default scene too dark: {mean:?}");
}

#[test]
fn settings_change_between_passes_without_reloading() {
    use neelab::render::Renderer;
    use neelab::shaders::ShaderSources;
    let scene = Scene::load_default().unwrap();
    let device = device();
    // One sample per pass, so each pass shows (auto would take both samples in one launch).
    let one_per_pass = RenderSettings { samples_per_pass: Some(1), ..settings(16, 16, 2, 2) };
    let mut r = Renderer::new(&device, &scene, one_per_pass, ShaderSources::default()).unwrap();
    r.render_pass().unwrap();
    assert_eq!(r.totals().spp, 1);
    // Changing the resolution reallocates and resets accumulation.
    r.set_settings(settings(20, 12, 2, 0)).unwrap();
    assert_eq!(r.totals().spp, 0);
    while !r.is_complete() {
        r.render_pass().unwrap();
    }
    let img = r.image().unwrap();
    assert_eq!((img.width, img.height, img.pixels.len()), (20, 12, 240));
    // max_bounces 0: each of the 2 samples sees the light's radiance or black, so every pixel
    // is 0, half the radiance or all of it.
    let light = [15.0f32, 11.0, 6.0];
    for p in &img.pixels {
        let ok = [0.0f32, 0.5, 1.0].iter().any(|f| (0..3).all(|c| (p[c] - f * light[c]).abs() < 1e-4));
        assert!(ok, "pixel {p:?} is not 0, ½ or 1 × the light");
    }
    assert!(img.pixels.iter().any(|p| p[0] > 0.0), "the light is in view");
    assert_eq!(device.validation_error_count(), 0);
}

/// Shaders are read at run time: with `ShaderSources::from_dir`, an edited copy of the shader
/// folder changes the image after `reload_shaders`, without rebuilding anything.
#[test]
fn shaders_reload_from_a_folder() {
    use neelab::render::Renderer;
    use neelab::shaders::ShaderSources;
    let dir = tempfile::tempdir().unwrap();
    copy_shader_folder(dir.path());
    // A scene that is all environment: camera rays escape.
    let toml = write(
        dir.path(),
        "env.toml",
        "[camera]\nfrom = [0, 0, 0]\nto = [0, 0, -1]\nvfov = 40\n[environment]\ncolor = [0.25, 0.5, 1.0]\n",
    );
    let scene = Scene::load(&toml).unwrap();
    let device = device();
    // The pipeline backend: the miss shader is its own (ray queries call environment_radiance).
    let s = RenderSettings { backend: neelab::render::Backend::Pipeline, ..settings(4, 4, 1, 0) };
    let mut r = Renderer::new(&device, &scene, s, ShaderSources::from_dir(dir.path()).unwrap()).unwrap();
    r.render_pass().unwrap();
    assert_eq!(r.image().unwrap().pixels[0], [0.25, 0.5, 1.0]);
    // Edit the miss shader: the environment turns green.
    let miss = dir.path().join("miss_path.rmiss.glsl");
    let text = std::fs::read_to_string(&miss)
        .unwrap()
        .replace("environment_radiance(gl_WorldRayDirectionEXT)", "vec3(0.0, 1.0, 0.0)");
    std::fs::write(&miss, text).unwrap();
    r.reload_shaders(ShaderSources::from_dir(dir.path()).unwrap()).unwrap();
    r.render_pass().unwrap();
    assert_eq!(r.image().unwrap().pixels[0], [0.0, 1.0, 0.0]);
    // A broken shader is an error naming the file, and the renderer keeps working.
    std::fs::write(&miss, "#version 460\nvoid main() { oops }\n").unwrap();
    let err = r.reload_shaders(ShaderSources::from_dir(dir.path()).unwrap()).expect_err("a compile error").to_string();
    assert!(err.contains("miss_path.rmiss.glsl"), "{err}");
    r.render_pass().unwrap();
    assert_eq!(r.image().unwrap().pixels[0], [0.0, 1.0, 0.0], "the last good shaders stay in use");
    // A variant that does not compile leaves the renderer as it was.
    std::fs::write(dir.path().join("lib/integrator.glsl"), "broken\n").unwrap();
    r.reload_shaders(ShaderSources::from_dir(dir.path()).unwrap()).unwrap_err();
    // …and the last good shaders serve variants compiled later (here: another integrator).
    r.set_settings(RenderSettings { integrator: Integrator::Bsdf, ..r.settings().clone() }).unwrap();
    r.render_pass().unwrap();
    assert_eq!(r.image().unwrap().pixels[0], [0.0, 1.0, 0.0]);
    assert_eq!(device.validation_error_count(), 0);
}

/// A settings change whose shader variant does not compile is refused, and the renderer goes
/// on with the settings it had.
#[test]
fn a_variant_that_fails_to_compile_leaves_the_renderer_as_it_was() {
    use neelab::render::Renderer;
    use neelab::shaders::ShaderSources;
    let dir = tempfile::tempdir().unwrap();
    copy_shader_folder(dir.path());
    // Planted in the integrator's one source, which both backends compile.
    let integrator = dir.path().join("lib/integrator.glsl");
    let text =
        format!("#ifdef INTEGRATOR_BSDF\n#error planted\n#endif\n{}", std::fs::read_to_string(&integrator).unwrap());
    std::fs::write(&integrator, text).unwrap();
    let scene = Scene::load_default().unwrap();
    let device = device();
    let one_per_pass = RenderSettings { samples_per_pass: Some(1), ..settings(8, 8, 2, 2) };
    let mut r = Renderer::new(&device, &scene, one_per_pass, ShaderSources::from_dir(dir.path()).unwrap()).unwrap();
    r.render_pass().unwrap();
    let err = r
        .set_settings(RenderSettings { integrator: Integrator::Bsdf, ..r.settings().clone() })
        .unwrap_err()
        .to_string();
    assert!(err.contains("planted"), "{err}");
    assert_eq!(r.settings().integrator, Integrator::Mis);
    assert_eq!(r.totals().spp, 1, "accumulation untouched");
    r.render_pass().unwrap();
    assert!(r.is_complete());
    assert_eq!(device.validation_error_count(), 0);
}

/// A sweep of row bands takes exactly the samples a full pass takes (same sample indices,
/// same random numbers): bit-identical images, and the sample count advances per sweep.
#[test]
fn band_passes_equal_full_passes() {
    use neelab::render::Renderer;
    use neelab::shaders::ShaderSources;
    let scene = Scene::load_default().unwrap();
    let device = device();
    let s = settings(16, 13, 2, 3);
    let mut full = Renderer::new(&device, &scene, s.clone(), ShaderSources::default()).unwrap();
    let mut bands = Renderer::new(&device, &scene, s, ShaderSources::default()).unwrap();
    full.render_pass().unwrap();
    full.render_pass().unwrap();
    let mut rows_done = 0;
    while !bands.is_complete() {
        let report = bands.render_rows(5, 7).unwrap().expect("not complete yet");
        assert_eq!(report.samples_per_pixel, 1, "bands take one sample");
        assert!(report.rows <= 5);
        rows_done += report.rows;
        assert_eq!(bands.totals().spp, rows_done / 13);
    }
    assert_eq!(rows_done, 26);
    assert_eq!(bands.render_rows(5, 1).unwrap(), None, "complete");
    assert_eq!(full.image().unwrap(), bands.image().unwrap());
    assert_eq!(full.totals().pixel_samples, bands.totals().pixel_samples);
    assert!(full.totals().gpu_time > std::time::Duration::ZERO, "lavapipe has timestamps");
    assert_eq!(device.validation_error_count(), 0);
}

/// How many samples a launch holds (samples_per_pass: 1, 3 or 8) changes nothing but speed:
/// each pixel takes the same samples in the same order, so the mean, the variance, the
/// per-technique AOVs, the error estimate's half and the ray count come out bit for bit the
/// same. A path state that leaked from one sample into the next inside a launch (radiance,
/// throughput, the MIS memory of the previous vertex) would change them; so would a launch
/// that restarted the sample indices.
#[test]
fn samples_per_launch_change_nothing_but_speed() {
    use neelab::render::aov::Aov;
    use neelab::render::Renderer;
    use neelab::shaders::ShaderSources;
    let scene = Scene::load_default().unwrap();
    let device = device();
    let aovs = vec![Aov::Nee, Aov::BsdfHit, Aov::Bounce3Plus, Aov::Depth];
    let run = |samples_per_pass: u32| {
        let s = RenderSettings {
            samples_per_pass: Some(samples_per_pass),
            aovs: aovs.clone(),
            error_estimate: true,
            ..settings(12, 10, 8, 8)
        };
        let mut r = Renderer::new(&device, &scene, s, ShaderSources::default()).unwrap();
        while !r.is_complete() {
            r.render_pass().unwrap();
        }
        let (mean, variance) = r.image_with_variance().unwrap();
        let layers: Vec<Vec<[f32; 4]>> = r.aov_layers().unwrap().into_iter().map(|l| l.pixels).collect();
        let half = r.merge_data().unwrap().half;
        (mean, variance, layers, half, r.totals().rays_traced)
    };
    let one = run(1);
    assert!(one.4 > 12 * 10 * 8, "paths longer than their camera ray");
    for samples_per_pass in [3, 8] {
        let batched = run(samples_per_pass);
        assert!(one.0 == batched.0, "mean, {samples_per_pass} samples per launch");
        assert!(one.1 == batched.1, "variance, {samples_per_pass} samples per launch");
        assert!(one.2 == batched.2, "AOVs, {samples_per_pass} samples per launch");
        assert!(one.3 == batched.3, "error-estimate half, {samples_per_pass} samples per launch");
        assert_eq!(one.4, batched.4, "rays traced, {samples_per_pass} samples per launch");
    }
    assert_eq!(device.validation_error_count(), 0);
}

/// The camera moves without reloading; a camera that cannot form a view is refused.
#[test]
fn camera_changes_reset_and_bad_cameras_are_refused() {
    use neelab::render::Renderer;
    use neelab::shaders::ShaderSources;
    let scene = Scene::load_default().unwrap();
    let device = device();
    let mut r = Renderer::new(&device, &scene, settings(12, 12, 1, 2), ShaderSources::default()).unwrap();
    r.render_pass().unwrap();
    let front = r.image().unwrap();
    let mut cam = r.camera().clone();
    cam.from.x += 0.5;
    r.set_camera(cam.clone()).unwrap();
    assert_eq!(r.totals().spp, 0, "reset");
    r.render_pass().unwrap();
    assert_ne!(r.image().unwrap(), front);
    let mut bad = cam.clone();
    bad.to = bad.from;
    assert!(r.set_camera(bad).is_err());
    assert_eq!(r.camera(), &cam);
    assert_eq!(device.validation_error_count(), 0);
}

/// Compare mode's second renderer shares the scene but not the accumulation; variants built
/// on another thread install and are then used without compiling; a build from sources a
/// reload has replaced is dropped.
#[test]
fn sharing_renderers_and_background_builds() {
    use neelab::render::Renderer;
    use neelab::shaders::ShaderSources;
    let scene = Scene::load_default().unwrap();
    let device = device();
    let s = settings(10, 10, 2, 2);
    let mut a = Renderer::new(&device, &scene, s.clone(), ShaderSources::default()).unwrap();
    let mut b = a.sharing(s.clone()).unwrap();
    a.render_pass().unwrap();
    b.render_pass().unwrap();
    assert_eq!(a.image().unwrap(), b.image().unwrap(), "same settings, same image");
    let bsdf = RenderSettings { integrator: Integrator::Bsdf, ..s.clone() };
    let build = b.pipeline_build(&bsdf).expect("bsdf is not compiled yet");
    let built = std::thread::spawn(move || build.run()).join().unwrap().unwrap();
    assert!(b.install_pipeline(built).unwrap());
    assert!(b.pipeline_build(&bsdf).is_none(), "installed");
    b.set_settings(bsdf).unwrap();
    b.render_pass().unwrap();
    assert_ne!(a.image().unwrap(), b.image().unwrap());
    a.render_pass().unwrap();
    assert_eq!(a.totals().spp, 2, "b's reset left a alone");
    // A stale build: made before a reload, installed after it.
    let stale = a.pipeline_build(&RenderSettings { max_bounces: 3, integrator: Integrator::Nee, ..s }).unwrap();
    a.reload_shaders(ShaderSources::default()).unwrap();
    assert!(!a.install_pipeline(stale.run().unwrap()).unwrap());
    assert_eq!(device.validation_error_count(), 0);
}
