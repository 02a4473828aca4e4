//! Numerically hard cases against exact values (or a safe reference), not just "finite":
//! light leaking through walls next to a light, emitters touching surfaces, the default box at
//! 1e-4 and 1e4 scale and far from the origin, albedo-1 furnaces at 1000 bounces, a closed box
//! under a bright sky, many lights over six decades, one-sided lights seen from behind.
mod common;

use common::*;
use neelab::lights::LightSamplerKind;
use neelab::render::{Integrator, OffsetMode, RenderSettings, TriangleSampling};
use neelab::scene::{ObjWriter, Scene};
use std::path::Path;

fn settings(size: u32, spp: u32, max_bounces: u32, integrator: Integrator) -> RenderSettings {
    RenderSettings { width: size, height: size, spp, max_bounces, integrator, ..RenderSettings::default() }
}

/// Every pixel's every channel, the largest.
fn max_value(image: &neelab::output::Image) -> f32 {
    image.pixels.iter().flatten().fold(0.0f32, |m, &c| m.max(c))
}

/// A floor (y = 0, x, z ∈ [−10, 10]) split by a divider wall at x = 0 (10 high), a point light
/// 5 mm from the divider on the −x side; the camera looks down on the +x floor. With direct
/// light only, that floor is exactly black.
fn divider_scene(dir: &Path) -> Scene {
    let mut obj = ObjWriter::default();
    obj.object("floor", "white");
    obj.quad([[-10.0, 0.0, -10.0], [10.0, 0.0, -10.0], [10.0, 0.0, 10.0], [-10.0, 0.0, 10.0]], [0.0, 1.0, 0.0]);
    obj.object("divider", "white");
    obj.quad([[0.0, 0.0, -10.0], [0.0, 10.0, -10.0], [0.0, 10.0, 10.0], [0.0, 0.0, 10.0]], [-1.0, 0.0, 0.0]);
    write(dir, "divider.obj", &obj.finish("", "divider.mtl"));
    write(dir, "divider.mtl", "newmtl white\nKd 0.8 0.8 0.8\n");
    let toml = write(
        dir,
        "divider.toml",
        "[camera]\nfrom = [5.0, 3.0, 0.0]\nto = [5.0, 0.0, 0.01]\nvfov = 60\n[[mesh]]\npath = \"divider.obj\"\n\
         [[light]]\ntype = \"point\"\nposition = [-0.005, 1.0, 0.0]\nintensity = [10, 10, 10]\n",
    );
    Scene::load(&toml).unwrap()
}

#[test]
fn no_light_leaks_past_a_wall_next_to_a_point_light() {
    let dir = tempfile::tempdir().unwrap();
    let scene = divider_scene(dir.path());
    for integrator in [Integrator::Nee, Integrator::Mis, Integrator::Bsdf] {
        let (image, _) = render(&scene, settings(32, 2, 1, integrator));
        let lit = image.pixels.iter().filter(|p| p[1] > 0.0).count();
        assert_eq!(lit, 0, "{integrator:?}: {lit} of 1024 pixels lit through the divider (max {})", max_value(&image));
    }
}

/// A closed unit box with a light inside just under its lid (a point light, or a small area
/// light facing the lid), and a ceiling above the box seen from outside: with direct light
/// only, the ceiling is exactly black.
fn lidded_box_scene(dir: &Path, area_light: bool) -> Scene {
    let mut obj = ObjWriter::default();
    obj.object("box", "white");
    obj.cube(0.5, false);
    obj.object("ceiling", "white");
    obj.quad([[-5.0, 2.0, -5.0], [5.0, 2.0, -5.0], [5.0, 2.0, 5.0], [-5.0, 2.0, 5.0]], [0.0, -1.0, 0.0]);
    if area_light {
        obj.object("lamp", "lamp");
        obj.quad(
            [[-0.05, 0.499, -0.05], [0.05, 0.499, -0.05], [0.05, 0.499, 0.05], [-0.05, 0.499, 0.05]],
            [0.0, 1.0, 0.0],
        );
    }
    write(dir, "lid.obj", &obj.finish("", "lid.mtl"));
    write(dir, "lid.mtl", "newmtl white\nKd 0.8 0.8 0.8\nnewmtl lamp\nKd 0 0 0\nKe 500 500 500\n");
    let light = if area_light {
        ""
    } else {
        "[[light]]\ntype = \"point\"\nposition = [0.0, 0.499, 0.0]\nintensity = [10, 10, 10]\n"
    };
    let toml = write(
        dir,
        "lid.toml",
        &format!(
            "[camera]\nfrom = [0.0, 1.0, 2.5]\nto = [0.0, 2.0, 0.0]\nvfov = 60\n[[mesh]]\npath = \"lid.obj\"\n{light}"
        ),
    );
    Scene::load(&toml).unwrap()
}

#[test]
fn no_light_leaks_through_the_lid_above_a_light() {
    let dir = tempfile::tempdir().unwrap();
    for area_light in [false, true] {
        let scene = lidded_box_scene(dir.path(), area_light);
        for integrator in [Integrator::Nee, Integrator::Mis] {
            for triangle_sampling in [TriangleSampling::Area, TriangleSampling::SolidAngle] {
                let s = RenderSettings { triangle_sampling, ..settings(32, 2, 1, integrator) };
                let (image, _) = render(&scene, s);
                let lit = image.pixels.iter().filter(|p| p[1] > 0.0).count();
                assert_eq!(
                    lit,
                    0,
                    "{} light, {integrator:?} {triangle_sampling:?}: {lit} pixels of the ceiling lit (max {})",
                    if area_light { "area" } else { "point" },
                    max_value(&image)
                );
            }
        }
    }
}

/// A 2 × 2 emitter (radiance 1) facing down at height `h` over a floor of albedo 0.5; the
/// camera sits between them looking straight down at (x, 0, z). The floor's radiance is
/// ρ·Le = 0.5 to within (h/1)² — the emitter covers all but a sliver at the horizon. At the
/// centre the point lies under the quad's diagonal, the shared edge of its two triangles: the
/// worst case for solid-angle sampling (each triangle is half the sky, split exactly overhead).
fn touching_emitter_scene(dir: &Path, h: f64, (x, z): (f64, f64)) -> Scene {
    let mut obj = ObjWriter::precise();
    obj.object("floor", "floor");
    obj.quad([[-1.0, 0.0, -1.0], [1.0, 0.0, -1.0], [1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]], [0.0, 1.0, 0.0]);
    obj.object("emitter", "lamp");
    obj.quad([[-1.0, h, -1.0], [1.0, h, -1.0], [1.0, h, 1.0], [-1.0, h, 1.0]], [0.0, -1.0, 0.0]);
    write(dir, "touch.obj", &obj.finish("", "touch.mtl"));
    write(dir, "touch.mtl", "newmtl floor\nKd 0.5 0.5 0.5\nnewmtl lamp\nKd 0 0 0\nKe 1 1 1\n");
    let toml = write(
        dir,
        "touch.toml",
        &format!(
            "[camera]\nfrom = [{x:e}, {:e}, {z:e}]\nto = [{x:e}, 0.0, {z:e}]\nup = [0.0, 0.0, -1.0]\nvfov = 20\n[[mesh]]\npath = \"touch.obj\"\n",
            h / 2.0
        ),
    );
    Scene::load(&toml).unwrap()
}

#[test]
fn an_emitter_touching_the_floor_lights_it_exactly() {
    let dir = tempfile::tempdir().unwrap();
    for (h, at) in [(1e-5, (0.0, 0.0)), (1e-5, (0.4, -0.4)), (1e-3, (0.0, 0.0))] {
        let scene = touching_emitter_scene(dir.path(), h, at);
        for (integrator, triangle_sampling) in [
            (Integrator::Bsdf, TriangleSampling::Area),
            (Integrator::Mis, TriangleSampling::Area),
            (Integrator::Mis, TriangleSampling::SolidAngle),
            // Area sampling of a light this close has unbounded variance: solid angle only.
            (Integrator::Nee, TriangleSampling::SolidAngle),
        ] {
            let s = RenderSettings { triangle_sampling, ..settings(16, 16, 1, integrator) };
            let r = render_with_variance(&scene, s);
            let (mean, se) = mean_and_standard_error(&r.mean, 1);
            assert!(
                (mean - 0.5).abs() <= 4.0 * se + 1e-4,
                "h = {h} at {at:?}, {integrator:?} {triangle_sampling:?}: {mean} ± {se}, exact 0.5"
            );
        }
    }
}

/// The light is one-sided and faces away from the floor: NEE gives exactly 0 (and the BSDF
/// rays that hit its back find no emission).
#[test]
fn a_one_sided_light_seen_from_behind_gives_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let mut obj = ObjWriter::default();
    obj.object("floor", "floor");
    obj.quad([[-1.0, 0.0, -1.0], [1.0, 0.0, -1.0], [1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]], [0.0, 1.0, 0.0]);
    obj.object("lamp", "lamp");
    obj.quad([[-0.3, 0.5, -0.3], [0.3, 0.5, -0.3], [0.3, 0.5, 0.3], [-0.3, 0.5, 0.3]], [0.0, 1.0, 0.0]);
    write(dir.path(), "back.obj", &obj.finish("", "back.mtl"));
    write(dir.path(), "back.mtl", "newmtl floor\nKd 0.5 0.5 0.5\nnewmtl lamp\nKd 0 0 0\nKe 10 10 10\n");
    let toml = write(
        dir.path(),
        "back.toml",
        "[camera]\nfrom = [0.0, 0.2, 1.5]\nto = [0.0, 0.0, 0.0]\nvfov = 50\n[[mesh]]\npath = \"back.obj\"\n",
    );
    let scene = Scene::load(&toml).unwrap();
    for integrator in Integrator::ALL {
        for triangle_sampling in [TriangleSampling::Area, TriangleSampling::SolidAngle] {
            let (image, _) = render(&scene, RenderSettings { triangle_sampling, ..settings(16, 4, 1, integrator) });
            assert_eq!(max_value(&image), 0.0, "{integrator:?} {triangle_sampling:?}");
        }
    }
}

/// The default box's OBJ and camera with every coordinate x ↦ s·x + t.
fn transformed_default_box(dir: &Path, scale: f64, offset: f64) -> Scene {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/cornell");
    let obj = std::fs::read_to_string(root.join("cornell.obj")).unwrap();
    let moved: Vec<String> = obj
        .lines()
        .map(|l| match l.strip_prefix("v ") {
            Some(rest) => {
                let c: Vec<f64> = rest.split_whitespace().map(|x| x.parse().unwrap()).collect();
                format!("v {:e} {:e} {:e}", c[0] * scale + offset, c[1] * scale + offset, c[2] * scale + offset)
            }
            None => l.to_string(),
        })
        .collect();
    write(dir, "cornell.obj", &moved.join("\n"));
    std::fs::copy(root.join("cornell.mtl"), dir.join("cornell.mtl")).unwrap();
    let p = |x: f64| x * scale + offset;
    let toml = write(
        dir,
        "box.toml",
        &format!(
            "[camera]\nfrom = [{:e}, {:e}, {:e}]\nto = [{:e}, {:e}, {:e}]\nvfov = 38\n[[mesh]]\npath = \"cornell.obj\"\n",
            p(0.0),
            p(1.0),
            p(3.9),
            p(0.0),
            p(1.0),
            p(0.0)
        ),
    );
    Scene::load(&toml).unwrap()
}

#[test]
fn the_default_box_renders_the_same_at_every_scale_and_far_from_the_origin() {
    let dir = tempfile::tempdir().unwrap();
    for integrator in [Integrator::Mis, Integrator::Bsdf] {
        let s = settings(24, if integrator == Integrator::Bsdf { 1024 } else { 64 }, 6, integrator);
        let unit = render_with_variance(&transformed_default_box(dir.path(), 1.0, 0.0), s.clone());
        let (u, u_se) = image_mean_and_error(&unit, 1);
        // The cases, and the limits measured (docs/next-event-estimation.md, "Precision").
        for (scale, offset) in [(1e4, 0.0), (1e-4, 0.0), (1.0, 1e4), (1.0, 1e5), (1e-9, 0.0), (1e9, 0.0), (1.0, 1e9)] {
            let r = render_with_variance(&transformed_default_box(dir.path(), scale, offset), s.clone());
            let (m, se) = image_mean_and_error(&r, 1);
            let z = (m - u) / (se * se + u_se * u_se).sqrt();
            assert!(
                (m / u - 1.0).abs() < 0.01 && z.abs() < 4.0,
                "{integrator:?} ×{scale} +{offset}: {m} vs unit box {u} ({:+.2} %, z = {z:.1})",
                100.0 * (m / u - 1.0)
            );
        }
    }
}

/// A closed box whose walls all emit 1 and reflect `albedo`, at 1000 bounces:
/// L = Σ_{k=0}^{1000} albedo^k (1001 for albedo 1). Roulette must not amplify.
#[test]
fn furnaces_at_a_thousand_bounces() {
    let dir = tempfile::tempdir().unwrap();
    for albedo in [1.0f64, 0.995] {
        let scene = Scene::load(&closed_box_scene(dir.path(), albedo as f32, 1.0)).unwrap();
        let exact: f64 = (0..=1000).map(|k| albedo.powi(k)).sum();
        for integrator in [Integrator::Bsdf, Integrator::Mis] {
            let r = render_with_variance(&scene, settings(16, 64, 1000, integrator));
            let (mean, se) = mean_and_standard_error(&r.mean, 1);
            let worst = max_value(&r.mean) as f64;
            assert!(
                (mean / exact - 1.0).abs() < 0.01 && (mean - exact).abs() < 4.0 * se + 1e-6 * exact,
                "albedo {albedo} {integrator:?}: {mean} ± {se} against {exact} (largest pixel {worst})"
            );
        }
    }
}

/// A closed box under a sky 1e4 times brighter than anything inside: not one path in 1e7
/// escapes (the image stays exactly black).
#[test]
fn a_closed_box_keeps_a_bright_sky_out() {
    let dir = tempfile::tempdir().unwrap();
    let path = closed_box_scene(dir.path(), 0.8, 0.0);
    let text = std::fs::read_to_string(&path).unwrap() + "[environment]\ncolor = [10000, 10000, 10000]\n";
    std::fs::write(&path, text).unwrap();
    let scene = Scene::load(&path).unwrap();
    let s = RenderSettings { samples_per_pass: Some(64), ..settings(50, 4000, 8, Integrator::Bsdf) };
    let (image, totals) = render(&scene, s);
    let escaped = image.pixels.iter().filter(|p| p[1] > 0.0).count();
    assert_eq!(
        escaped,
        0,
        "{escaped} pixels saw the sky (max {}) in {} paths",
        max_value(&image),
        totals.pixel_samples
    );
}

/// 1000 small lights whose powers span six decades: `nee` (light selection alone) agrees with
/// `mis` per block, so no light is left out by a zero pmf.
#[test]
fn a_thousand_lights_over_six_decades() {
    let dir = tempfile::tempdir().unwrap();
    let mut obj = ObjWriter::precise();
    obj.object("floor", "floor");
    obj.quad([[-2.0, 0.0, -2.0], [2.0, 0.0, -2.0], [2.0, 0.0, 2.0], [-2.0, 0.0, 2.0]], [0.0, 1.0, 0.0]);
    let mut mtl = String::from("newmtl floor\nKd 0.5 0.5 0.5\n");
    for i in 0..1000 {
        // Powers 10^-3 … 10^3, shuffled over a 40 × 25 grid under the ceiling.
        let k = (i * 379) % 1000;
        let le = 10f64.powf(-3.0 + 6.0 * k as f64 / 999.0);
        let (x, z) = (-1.9 + 3.8 * (i % 40) as f64 / 39.0, -1.9 + 3.8 * (i / 40) as f64 / 24.0);
        obj.object(&format!("l{i}"), &format!("m{i}"));
        let s = 0.02;
        obj.quad(
            [[x - s, 1.0, z - s], [x + s, 1.0, z - s], [x + s, 1.0, z + s], [x - s, 1.0, z + s]],
            [0.0, -1.0, 0.0],
        );
        mtl.push_str(&format!("newmtl m{i}\nKd 0 0 0\nKe {le:e} {le:e} {le:e}\n"));
    }
    write(dir.path(), "many.obj", &obj.finish("", "many.mtl"));
    write(dir.path(), "many.mtl", &mtl);
    let toml = write(
        dir.path(),
        "many.toml",
        "[camera]\nfrom = [0.0, 0.5, 0.0]\nto = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, -1.0]\nvfov = 120\n[[mesh]]\npath = \"many.obj\"\n",
    );
    let scene = Scene::load(&toml).unwrap();
    let nee = render_with_variance(&scene, settings(16, 64, 1, Integrator::Nee));
    let mis = render_with_variance(&scene, settings(16, 64, 1, Integrator::Mis));
    let t = neelab::stats::block_z_test(&nee.estimate(), &mis.estimate(), 4, 0.01);
    assert!(t.passed(), "nee against mis: max |z| {:.1} (threshold {:.1})", t.max_abs_z(), t.threshold);
    // The light tree, on both sides of MIS and alone, agrees with mis + power.
    for integrator in [Integrator::Nee, Integrator::Mis] {
        let s = RenderSettings { light_sampler: LightSamplerKind::Tree, ..settings(16, 64, 1, integrator) };
        let tree = render_with_variance(&scene, s);
        let t = neelab::stats::block_z_test(&tree.estimate(), &mis.estimate(), 4, 0.01);
        assert!(
            t.passed(),
            "{} + tree against mis + power: max |z| {:.1} (threshold {:.1})",
            integrator.name(),
            t.max_abs_z(),
            t.threshold
        );
    }
}

/// Edge-on, coplanar, tiny, micro and mirrored lights and a point light on a surface stay
/// finite and non-negative for every integrator, triangle sampling and offset mode.
#[test]
fn hard_cases_stay_finite_for_every_technique() {
    let dir = tempfile::tempdir().unwrap();
    let mut obj = ObjWriter::default();
    obj.object("floor", "floor");
    obj.quad([[-3.0, 0.0, -3.0], [3.0, 0.0, -3.0], [3.0, 0.0, 3.0], [-3.0, 0.0, 3.0]], [0.0, 1.0, 0.0]);
    obj.object("standing_light", "lamp");
    obj.quad([[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, 0.6, 0.0], [-0.5, 0.6, 0.0]], [0.0, 0.0, 1.0]);
    obj.object("coplanar_light", "lamp");
    obj.quad([[1.0, 0.0, 0.5], [1.5, 0.0, 0.5], [1.5, 0.0, 1.0], [1.0, 0.0, 1.0]], [0.0, 1.0, 0.0]);
    obj.object("tiny_far_light", "lamp");
    obj.triangle([[0.0, 50.0, -50.0], [1e-4, 50.0, -50.0], [0.0, 50.0 + 1e-4, -50.0]]);
    obj.object("micro_light", "lamp");
    obj.triangle([[0.2, 1e-5, 0.8], [0.2003, 1e-5, 0.8], [0.2, 1e-5, 0.8003]]);
    obj.object("mirror", "mirror");
    obj.quad([[-1.5, 0.0, -1.0], [-1.5, 0.0, 1.0], [-1.5, 1.0, 1.0], [-1.5, 1.0, -1.0]], [1.0, 0.0, 0.0]);
    write(dir.path(), "hard.obj", &obj.finish("", "hard.mtl"));
    write(
        dir.path(),
        "hard.mtl",
        "newmtl floor\nKd 0.7 0.7 0.7\nnewmtl lamp\nKd 0.5 0.5 0.5\nKe 20 20 20\nnewmtl mirror\nKs 1 1 1\nillum 3\n",
    );
    let toml = write(
        dir.path(),
        "hard.toml",
        "[camera]\nfrom = [0.0, 1.2, 2.5]\nto = [0.0, 0.0, 0.0]\nvfov = 70\n[[mesh]]\npath = \"hard.obj\"\n\
         [[light]]\ntype = \"point\"\nposition = [0.3, 1e-6, 0.3]\nintensity = [1, 1, 1]\n\
         [environment]\ncolor = [0.1, 0.1, 0.1]\n",
    );
    let scene = Scene::load(&toml).unwrap();
    for integrator in Integrator::ALL {
        for triangle_sampling in [TriangleSampling::Area, TriangleSampling::SolidAngle] {
            for offset_mode in [OffsetMode::Fixed, OffsetMode::Robust] {
                let s = RenderSettings { triangle_sampling, offset_mode, ..settings(24, 8, 6, integrator) };
                // `render` asserts zero non-finite samples and zero validation messages.
                let (image, _) = render(&scene, s);
                assert!(
                    image.pixels.iter().flatten().all(|c| c.is_finite() && *c >= 0.0),
                    "{integrator:?} {triangle_sampling:?} {offset_mode:?}"
                );
            }
        }
    }
}

/// A light 1e5 away subtending 1.25e-3 sr (above pbrt-v4's Arvo threshold of 3e-4 sr, below
/// ours of 0.05): `nee` with solid-angle sampling (area sampling here) and with area sampling
/// give the exact irradiance of a floor point to 1e-5 relative.
#[test]
fn a_light_far_away_is_unbiased() {
    let dir = tempfile::tempdir().unwrap();
    let (d, s) = (1e5f64, 2.5e3f64);
    let v = [[-s, d, -s], [s, d, -s], [0.0, d, s]];
    let mut obj = ObjWriter::precise();
    obj.object("floor", "floor");
    obj.quad([[-1.0, 0.0, -1.0], [1.0, 0.0, -1.0], [1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]], [0.0, 1.0, 0.0]);
    obj.object("lamp", "lamp");
    obj.triangle(v); // counter-clockwise seen from below: it faces the floor
    write(dir.path(), "far.obj", &obj.finish("", "far.mtl"));
    write(dir.path(), "far.mtl", "newmtl floor\nKd 0.5 0.5 0.5\nnewmtl lamp\nKd 0 0 0\nKe 1000 1000 1000\n");
    let toml = write(
        dir.path(),
        "far.toml",
        "[camera]\nfrom = [0.0, 0.5, 0.0]\nto = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, -1.0]\nvfov = 1\n[[mesh]]\npath = \"far.obj\"\n",
    );
    let scene = Scene::load(&toml).unwrap();
    // Exact: L = ρ/π · Le · ∫cos dω (Lambert's polygon formula, f64, on the f32 vertices).
    let p = glam::DVec3::ZERO;
    let verts: Vec<glam::DVec3> = v.iter().map(|c| glam::DVec3::from_array(*c).as_vec3().as_dvec3()).collect();
    let mut psa = 0.0;
    for i in 0..3 {
        let (a, b) = ((verts[i] - p).normalize(), (verts[(i + 1) % 3] - p).normalize());
        let c = a.cross(b);
        psa += c.length().atan2(a.dot(b)) * glam::DVec3::Y.dot(c.normalize());
    }
    let exact = 0.5 / std::f64::consts::PI * 1000.0 * (psa / 2.0).abs();
    for triangle_sampling in [TriangleSampling::SolidAngle, TriangleSampling::Area] {
        let r =
            render_with_variance(&scene, RenderSettings { triangle_sampling, ..settings(8, 256, 1, Integrator::Nee) });
        let (mean, se) = image_mean_and_error(&r, 1);
        assert!(
            (mean - exact).abs() <= 4.0 * se + 1e-5 * exact,
            "{triangle_sampling:?}: {mean} ± {se} vs exact {exact} ({:+.2e} relative)",
            mean / exact - 1.0
        );
    }
}
