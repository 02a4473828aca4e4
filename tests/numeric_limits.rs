//! Exact values at the edges of the numeric limits of issue 24 (docs/next-event-estimation.md, "Precision"), one
//! group per class that failed: hit points on huge triangles (the per-term error bound), point
//! lights lying in a surface (moved off it at load; the shadow ray's end), powers beyond f32
//! (the tree's power scale). `tests/extremes.rs` generates more of the same at random.
mod common;

use common::*;
use glam::{DQuat, DVec3};
use neelab::lights::{Light, LightList, LightSamplerKind};
use neelab::render::{Aov, Integrator, RenderSettings, Renderer};
use neelab::scene::{ObjWriter, Scene};
use neelab::shaders::ShaderSources;
use std::f64::consts::PI;
use std::path::Path;

fn settings(size: u32, spp: u32, integrator: Integrator, light_sampler: LightSamplerKind) -> RenderSettings {
    RenderSettings {
        width: size,
        height: size,
        spp,
        max_bounces: 1,
        integrator,
        light_sampler,
        ..RenderSettings::default()
    }
}

fn v3(p: DVec3) -> String {
    format!("[{:e}, {:e}, {:e}]", p.x, p.y, p.z)
}

/// The radiance of a Lambert point x (normal n, albedo ρ) lit by point light `l`.
fn point_lit(l: &Light, x: DVec3, n: DVec3, albedo: f64) -> f64 {
    let Light::Point { position, intensity } = l else { panic!("a point light") };
    let d = position.as_dvec3() - x;
    let r2 = d.length_squared();
    albedo / PI * intensity.y as f64 * (n.dot(d) / r2.sqrt()).max(0.0) / r2
}

// --- 1. Huge triangles: the hit point's per-term bound ---

/// A ground of ±g around `centre` as four triangles sharing the vertex `centre`, a point lamp
/// 2 above `centre` + (0.3, 0, −0.2); the camera 1 above the ground point `at` looks straight
/// down with a tiny view.
fn fan_ground(dir: &Path, g: f64, centre: DVec3, at: DVec3) -> Scene {
    let mut obj = ObjWriter::precise();
    obj.object("ground", "ground");
    let ring = [[-g, 0.0, -g], [g, 0.0, -g], [g, 0.0, g], [-g, 0.0, g]].map(|p| centre + DVec3::from_array(p));
    for i in 0..4 {
        obj.triangle([centre.to_array(), ring[(i + 1) % 4].to_array(), ring[i].to_array()]);
    }
    write(dir, "g.obj", &obj.finish("", "g.mtl"));
    write(dir, "g.mtl", "newmtl ground\nKd 0.5 0.5 0.5\n");
    let lamp = centre + DVec3::new(0.3, 2.0, -0.2);
    let toml = format!(
        "[camera]\nfrom = {}\nto = {}\nup = [0, 0, -1]\nvfov = 0.02\n[[mesh]]\npath = \"g.obj\"\n\
         [[light]]\ntype = \"point\"\nposition = {}\nintensity = [3, 3, 3]\n",
        v3(at + DVec3::Y),
        v3(at),
        v3(lamp)
    );
    Scene::load(&write(dir, "g.toml", &toml)).unwrap()
}

/// Grounds of ±1e3 … ±1e9 (with the fan's centre at the origin and 1e4 from it) under a lamp 2
/// above: the lamp's light is exact to f32's rounding near the lamp, and the first hits sit
/// where the camera's rays meet the ground (the position AOV). With the old bound (γ7 × the
/// largest vertex coordinate) the ±1e9 ground came out 2e-9 of the exact value and its hits
/// hundreds of units away.
#[test]
fn a_lamp_over_a_huge_ground_lights_it_exactly() {
    let dir = tempfile::tempdir().unwrap();
    for (g, centre) in [(1e3, DVec3::ZERO), (1e6, DVec3::ZERO), (1e9, DVec3::ZERO), (1e9, DVec3::new(1e4, 0.0, -1e4))] {
        let at = centre + DVec3::new(0.7, 0.0, -1.1);
        let scene = fan_ground(dir.path(), g, centre, at);
        let lights = LightList::build(&scene);
        let x = scene.camera_or_default().to.as_dvec3();
        let exact = point_lit(&lights.lights[0], x, DVec3::Y, 0.5);
        // f32 near the lamp: 16 u × the coordinates there over the distance to it.
        let rounding = 16.0 * 6e-8 * x.abs().max_element().max(1.0) / 2.0;
        for integrator in [Integrator::Nee, Integrator::Mis] {
            let mut s = settings(4, 4, integrator, LightSamplerKind::Power);
            s.aovs = vec![Aov::Position];
            let device = device();
            let mut renderer = Renderer::new(&device, &scene, s, ShaderSources::default()).unwrap();
            while !renderer.is_complete() {
                renderer.render_pass().unwrap();
            }
            let image = renderer.image().unwrap();
            let (m, _) = mean_and_standard_error(&image, 1);
            assert!(
                (m / exact - 1.0).abs() <= rounding + 1e-6,
                "ground ±{g:e} at {centre}, {integrator:?}: {m:e} vs exact {exact:e} ({:+.2e})",
                m / exact - 1.0
            );
            // Every first hit within rounding of where the tiny view meets the ground.
            let layers = renderer.aov_layers().unwrap();
            let position = layers.iter().find(|l| l.aov == Aov::Position).unwrap();
            let world = x + scene.origin;
            for p in &position.pixels {
                let d = (DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) - world).length();
                assert!(d < 1e-3 + 1e-6 * world.length(), "ground ±{g:e}: a first hit {d:e} from the target");
            }
            assert_eq!(device.validation_error_count(), 0);
        }
    }
}

// --- 2. A point light lying in a surface ---

/// A floor of ±f (two triangles) and a wall at x = −w facing +x, the whole rotated by `q`
/// about the origin; a point light at `light` (before rotation); the camera looks at the wall
/// point (−w, 0.4, 0.1) from +x.
fn floor_and_wall(dir: &Path, f: f64, w: f64, q: DQuat, light: DVec3, spot: bool) -> Scene {
    let r = |p: [f64; 3]| (q * DVec3::from_array(p)).to_array();
    let mut obj = ObjWriter::precise();
    obj.object("floor", "white");
    obj.quad([r([-f, 0.0, -f]), r([f, 0.0, -f]), r([f, 0.0, f]), r([-f, 0.0, f])], r([0.0, 1.0, 0.0]));
    obj.object("wall", "white");
    obj.quad([r([-w, 0.0, -f]), r([-w, 0.0, f]), r([-w, 2.0, f]), r([-w, 2.0, -f])], r([1.0, 0.0, 0.0]));
    write(dir, "w.obj", &obj.finish("", "w.mtl"));
    write(dir, "w.mtl", "newmtl white\nKd 0.5 0.5 0.5\n");
    let target = q * DVec3::new(-w, 0.4, 0.1);
    let kind = if spot {
        // Aimed along the floor at the wall, its cone wide enough to hold the target.
        format!("type = \"spot\"\ndirection = {}\ninner_angle = 80\nouter_angle = 85\n", v3(q * DVec3::NEG_X))
    } else {
        "type = \"point\"\n".to_string()
    };
    let toml = format!(
        "[camera]\nfrom = {}\nto = {}\nup = {}\nvfov = 0.02\n[[mesh]]\npath = \"w.obj\"\n\
         [[light]]\n{kind}position = {}\nintensity = [1, 1, 1]\n",
        v3(q * DVec3::new(-w + 0.5, 0.4, 0.1)),
        v3(target),
        v3(q * DVec3::Y),
        v3(q * light)
    );
    Scene::load(&write(dir, "w.toml", &toml)).unwrap()
}

/// The wall's radiance under every integrator that does NEE × every light sampler.
fn wall_values(scene: &Scene) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    for integrator in [Integrator::Nee, Integrator::Mis] {
        for sampler in [LightSamplerKind::Power, LightSamplerKind::Tree, LightSamplerKind::Restir] {
            let (image, _) = render(scene, settings(4, 8, integrator, sampler));
            out.push((format!("{integrator:?} {sampler:?}"), mean_and_standard_error(&image, 1).0));
        }
    }
    out
}

/// The light's exact value at the wall from the moved light (the move is part of the rule: at
/// most twice the floor's slab, checked here too).
fn wall_exact(scene: &Scene, w_normal: DVec3) -> f64 {
    let lights = LightList::build(scene);
    let x = scene.camera_or_default().to.as_dvec3();
    match &lights.lights[0] {
        l @ Light::Point { .. } => point_lit(l, x, w_normal, 0.5),
        Light::Spot { position, direction, intensity, cos_inner, cos_outer } => {
            let d = position.as_dvec3() - x;
            let cos = (-d.normalize()).dot(direction.as_dvec3());
            let att = neelab::lights::spot_attenuation(cos as f32, *cos_inner, *cos_outer) as f64;
            point_lit(&Light::Point { position: *position, intensity: *intensity }, x, w_normal, 0.5) * att
        }
        _ => unreachable!(),
    }
}

/// A point (and a spot) light exactly on an axis-aligned floor, and within the rounding of
/// rotated ones, light the wall exactly (before: one NEE sample in four shadowed at random,
/// −5 % to −10 %); the light moved off the floor by no more than twice its slab.
#[test]
fn a_light_lying_in_a_floor_lights_the_wall_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let rotations = [
        DQuat::IDENTITY,
        DQuat::from_euler(glam::EulerRot::XYZ, 0.3, 1.8, 0.7),
        DQuat::from_euler(glam::EulerRot::XYZ, 1.5, 2.5, 1.1),
    ];
    for (f, w) in [(1.0, 1.0), (10.0, 1.0), (100.0, 0.3)] {
        for (k, q) in rotations.iter().enumerate() {
            for spot in [false, true] {
                let scene = floor_and_wall(dir.path(), f, w, *q, DVec3::new(0.13, 0.0, 0.07), spot);
                let lights = LightList::build(&scene);
                let moved = lights.surface_contacts.first().map_or(0.0, |c| c.1.moved);
                // Twice the slab: γ4 × the floor's per-term size at the light (at most 1.5 f
                // here) plus the vertices' transform error bound (γ3 + u/2 of their size).
                let slab = (2.4e-7 + 2.4e-7) * 1.5 * f.max(1.0);
                assert!(moved <= 2.0 * slab, "moved {moved:e} for a floor of ±{f}");
                if k == 0 {
                    assert!(moved > 0.0, "a light exactly in the floor is moved off it");
                }
                let exact = wall_exact(&scene, *q * DVec3::X);
                for (label, m) in wall_values(&scene) {
                    assert!(
                        (m / exact - 1.0).abs() < 1e-5,
                        "floor ±{f}, rotation {k}, {}: {label}: {m:e} vs {exact:e} ({:+.2e})",
                        if spot { "spot" } else { "point" },
                        m / exact - 1.0
                    );
                }
            }
        }
    }
}

/// Just past the slab the light is where it was put: 1e-6 below a unit floor, the wall above
/// it gets exactly nothing; 1e-6 above, exactly its light; and a wall 1e-6 from a light keeps
/// the light out of the far side (exactly 0), also rotated.
#[test]
fn a_light_just_past_a_surface_stays_on_its_side() {
    let dir = tempfile::tempdir().unwrap();
    for q in [DQuat::IDENTITY, DQuat::from_euler(glam::EulerRot::XYZ, 0.4, 1.1, 2.0)] {
        let below = floor_and_wall(dir.path(), 1.0, 1.0, q, DVec3::new(0.13, -1e-6, 0.07), false);
        assert!(LightList::build(&below).surface_contacts.is_empty(), "1e-6 is beyond a unit floor's slab");
        for (label, m) in wall_values(&below) {
            assert_eq!(m, 0.0, "1e-6 below the floor, {label}");
        }
        let above = floor_and_wall(dir.path(), 1.0, 1.0, q, DVec3::new(0.13, 1e-6, 0.07), false);
        let exact = wall_exact(&above, q * DVec3::X);
        for (label, m) in wall_values(&above) {
            assert!((m / exact - 1.0).abs() < 1e-5, "1e-6 above the floor, {label}: {m:e} vs {exact:e}");
        }
        // The light 1e-6 behind the wall (on its back side): the wall's front sees nothing.
        let behind = floor_and_wall(dir.path(), 1.0, 1.0, q, DVec3::new(-1.0 - 1e-6, 0.5, 0.07), false);
        for (label, m) in wall_values(&behind) {
            assert_eq!(m, 0.0, "1e-6 behind the wall, {label}");
        }
    }
}

/// A point light exactly in a corner of a closed box whose walls face inwards: it lies in
/// three walls and is moved inside, clear of all three; the inside is lit exactly, the ceiling
/// above the box (seen from outside) gets exactly nothing.
#[test]
fn a_light_in_a_box_corner_lights_the_inside_only() {
    let dir = tempfile::tempdir().unwrap();
    let mut obj = ObjWriter::precise();
    obj.object("box", "white");
    obj.cube(1.0, true);
    obj.object("ceiling", "white");
    obj.quad([[-5.0, 3.0, -5.0], [5.0, 3.0, -5.0], [5.0, 3.0, 5.0], [-5.0, 3.0, 5.0]], [0.0, -1.0, 0.0]);
    write(dir.path(), "c.obj", &obj.finish("", "c.mtl"));
    write(dir.path(), "c.mtl", "newmtl white\nKd 0.5 0.5 0.5\n");
    let light = "[[light]]\ntype = \"point\"\nposition = [1, 1, 1]\nintensity = [1, 1, 1]\n";
    // Inside: the camera at the box's centre looks at the floor point (−0.2, −1, −0.3).
    let inside = write(
        dir.path(),
        "in.toml",
        &format!("[camera]\nfrom = [-0.2, 0, -0.3]\nto = [-0.2, -1, -0.3]\nup = [0, 0, -1]\nvfov = 0.02\n[[mesh]]\npath = \"c.obj\"\n{light}"),
    );
    let scene = Scene::load(&inside).unwrap();
    let lights = LightList::build(&scene);
    assert_eq!(lights.surface_contacts.len(), 1);
    assert!(lights.surface_contacts[0].1.triangles >= 3, "{:?}", lights.surface_contacts);
    let Light::Point { position, .. } = lights.lights[0] else { unreachable!() };
    assert!(position.max_element() < 1.0, "moved inside the box: {position}");
    let x = scene.camera_or_default().to.as_dvec3();
    let exact = point_lit(&lights.lights[0], x, DVec3::Y, 0.5);
    for (label, m) in wall_values(&scene) {
        assert!((m / exact - 1.0).abs() < 1e-5, "inside, {label}: {m:e} vs {exact:e}");
    }
    let outside = write(
        dir.path(),
        "out.toml",
        &format!("[camera]\nfrom = [0.5, 1.5, 0.5]\nto = [0.5, 3, 0.5]\nup = [0, 0, -1]\nvfov = 30\n[[mesh]]\npath = \"c.obj\"\n{light}"),
    );
    for (label, m) in wall_values(&Scene::load(&outside).unwrap()) {
        assert_eq!(m, 0.0, "the ceiling outside the box, {label}");
    }
}

// --- 3. Powers beyond f32 ---

/// Three point lights over a floor at intensities (1, 0.5, 2) × `scale`, the camera looking
/// down at the floor.
fn three_lights(dir: &Path, scale: f64, third_below: bool) -> Scene {
    let mut obj = ObjWriter::precise();
    obj.object("floor", "white");
    obj.quad([[-3.0, 0.0, -3.0], [3.0, 0.0, -3.0], [3.0, 0.0, 3.0], [-3.0, 0.0, 3.0]], [0.0, 1.0, 0.0]);
    write(dir, "p.obj", &obj.finish("", "p.mtl"));
    write(dir, "p.mtl", "newmtl white\nKd 0.5 0.5 0.5\n");
    let mut toml = String::from(
        "[camera]\nfrom = [0.1, 0.5, 0]\nto = [0.1, 0, 0]\nup = [0, 0, -1]\nvfov = 0.02\n[[mesh]]\npath = \"p.obj\"\n",
    );
    let y3 = if third_below { -1.0 } else { 1.2 };
    for (p, i) in [([0.3, 1.0, 0.2], 1.0), ([-0.4, 1.5, -0.1], 0.5), ([0.0, y3, 0.4], 2.0)] {
        let i = i * scale;
        toml.push_str(&format!(
            "[[light]]\ntype = \"point\"\nposition = {}\nintensity = [{i:e}, {i:e}, {i:e}]\n",
            v3(DVec3::from_array(p))
        ));
    }
    Scene::load(&write(dir, "p.toml", &toml)).unwrap()
}

/// Intensities × 2¹²⁶ (≈ 8.5e37: powers 4π·I up to 2.1e39, infinite in f32) give the image of
/// intensities × 1, times 2¹²⁶, bit for bit, under every light sampler: the tree's power
/// scale is exact and the alias table is built in f64. (Before, the tree's φ was infinite.)
#[test]
fn powers_beyond_f32_give_the_scaled_image_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let unit = three_lights(dir.path(), 1.0, false);
    let big = three_lights(dir.path(), 2f64.powi(126), false);
    assert!(LightList::build(&big).powers.iter().any(|&p| p as f32 == f32::INFINITY));
    for sampler in [LightSamplerKind::Uniform, LightSamplerKind::Power, LightSamplerKind::Tree] {
        for integrator in [Integrator::Nee, Integrator::Mis] {
            let s = settings(4, 16, integrator, sampler);
            let device = device();
            let image = |scene: &Scene| {
                let mut r = Renderer::new(&device, scene, s.clone(), ShaderSources::default()).unwrap();
                while !r.is_complete() {
                    r.render_pass().unwrap();
                }
                assert_eq!(r.totals().nonfinite_samples, 0);
                r.image().unwrap()
            };
            let (a, b) = (image(&unit), image(&big));
            for (pa, pb) in a.pixels.iter().zip(&b.pixels) {
                for c in 0..3 {
                    assert_eq!(
                        (pa[c] as f64 * 2f64.powi(126)) as f32,
                        pb[c],
                        "{sampler:?} {integrator:?}: {} × 2^126 vs {}",
                        pa[c],
                        pb[c]
                    );
                }
            }
        }
    }
}

/// A unit light above a floor beside one of 3e38 below it (just under f32's largest value):
/// the tree gives the unit light everything (the bright one cannot light the floor's top), so
/// the floor is exact; so are the uniform sampler and two lights of 1e-30 beside one of 1e30.
#[test]
fn dim_lights_beside_lights_at_the_f32_limit_are_exact() {
    let dir = tempfile::tempdir().unwrap();
    for (dim, bright) in [(1.0, 3e38 / 2.0), (1e-30, 1e30)] {
        let scene = three_lights(dir.path(), 1.0, true);
        // Rewrite the intensities: the first two dim, the third (below the floor) bright.
        let text = std::fs::read_to_string(dir.path().join("p.toml")).unwrap();
        let text = text
            .replacen("intensity = [1e0, 1e0, 1e0]", &format!("intensity = [{dim:e}, {dim:e}, {dim:e}]"), 1)
            .replacen("intensity = [5e-1, 5e-1, 5e-1]", &format!("intensity = [{0:e}, {0:e}, {0:e}]", dim * 0.5), 1)
            .replacen("intensity = [2e0, 2e0, 2e0]", &format!("intensity = [{0:e}, {0:e}, {0:e}]", bright * 2.0), 1);
        drop(scene);
        let scene = Scene::load(&write(dir.path(), "p.toml", &text)).unwrap();
        let lights = LightList::build(&scene);
        let x = scene.camera_or_default().to.as_dvec3();
        let exact: f64 = lights.lights[..2].iter().map(|l| point_lit(l, x, DVec3::Y, 0.5)).sum();
        assert!(exact > 0.0 && (exact / dim).is_finite());
        for sampler in [LightSamplerKind::Uniform, LightSamplerKind::Tree] {
            for integrator in [Integrator::Nee, Integrator::Mis] {
                let (image, _) = render(&scene, settings(4, 64, integrator, sampler));
                let (m, se) = mean_and_standard_error(&image, 1);
                assert!(
                    (m - exact).abs() <= 4.5 * se + 1e-5 * exact,
                    "dim {dim:e} beside {bright:e}, {sampler:?} {integrator:?}: {m:e} ± {se:.1e} vs {exact:e}"
                );
            }
        }
    }
}
