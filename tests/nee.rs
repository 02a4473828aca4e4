//! NEE, MIS and light selection against closed-form answers. Every unbiased integrator must
//! match within 4 standard errors (from per-pixel sample variances); the biased ones must not.
mod common;

use common::*;
use neelab::lights::LightSamplerKind;
use neelab::render::{Integrator, OffsetMode, RenderSettings, TriangleSampling};
use neelab::sampling::mis::MisHeuristic;
use neelab::scene::{ObjWriter, Scene};

const Z_LIMIT: f64 = 4.0;

/// Form factor from a differential area to a parallel rectangle [0, a] × [0, b] at height h
/// whose corner is straight above it; signed (odd in a and b) for inclusion–exclusion.
fn form_factor_corner(a: f64, b: f64, h: f64) -> f64 {
    let (x, y) = (a / h, b / h);
    let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
    (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / (2.0 * std::f64::consts::PI)
}

/// Form factor from point (px, 0, pz) facing +y to the rectangle [x1, x2] × [z1, z2] at y = h.
fn form_factor(px: f64, pz: f64, (x1, x2, z1, z2, h): (f64, f64, f64, f64, f64)) -> f64 {
    let f = |a, b| form_factor_corner(a, b, h);
    f(x2 - px, z2 - pz) - f(x1 - px, z2 - pz) - f(x2 - px, z1 - pz) + f(x1 - px, z1 - pz)
}

struct RectLight {
    rect: (f64, f64, f64, f64, f64),
    radiance: f64,
}

const ALBEDO: f64 = 0.5;
const LIGHTS: [RectLight; 2] = [
    RectLight { rect: (-0.5, 0.5, -0.25, 0.25, 1.0), radiance: 5.0 },
    // Coplanar with the first, so neither can shadow the other (the closed form ignores
    // occlusion).
    RectLight { rect: (0.6, 0.8, -0.1, 0.1, 1.0), radiance: 1.0 },
];

/// A Lambertian plane (y = 0) under two rectangle lights facing down, seen from between them.
fn plane_scene(dir: &std::path::Path) -> Scene {
    let mut obj = ObjWriter::default();
    obj.object("plane", "plane");
    obj.quad([[-10.0, 0.0, -10.0], [10.0, 0.0, -10.0], [10.0, 0.0, 10.0], [-10.0, 0.0, 10.0]], [0.0, 1.0, 0.0]);
    for (i, l) in LIGHTS.iter().enumerate() {
        let (x1, x2, z1, z2, h) = l.rect;
        obj.object(&format!("light{i}"), &format!("light{i}"));
        obj.quad([[x1, h, z1], [x2, h, z1], [x2, h, z2], [x1, h, z2]], [0.0, -1.0, 0.0]);
    }
    write(dir, "plane.obj", &obj.finish("", "plane.mtl"));
    let mut mtl = format!("newmtl plane\nKd {ALBEDO} {ALBEDO} {ALBEDO}\n");
    for (i, l) in LIGHTS.iter().enumerate() {
        mtl += &format!("newmtl light{i}\nKd 0 0 0\nKe {r} {r} {r}\n", r = l.radiance);
    }
    write(dir, "plane.mtl", &mtl);
    let toml = write(
        dir,
        "plane.toml",
        "[camera]\nfrom = [0.1, 0.5, 0.05]\nto = [0.1, 0.0, 0.05]\nup = [0.0, 0.0, -1.0]\nvfov = 40\n[[mesh]]\npath = \"plane.obj\"\n",
    );
    Scene::load(&toml).unwrap()
}

/// Per-pixel expectation: L = ρ Σ L_k F_k(x), averaged over a 4×4 grid in each pixel.
fn plane_expected(scene: &Scene, width: u32, height: u32, emission_scale: f64) -> Vec<[f64; 3]> {
    let cam = scene.camera_or_default();
    let mut out = Vec::new();
    for y in 0..height {
        for x in 0..width {
            let mut sum = 0.0;
            for sy in 0..4 {
                for sx in 0..4 {
                    let d = cam
                        .ray_direction(
                            width,
                            height,
                            x as f32 + (sx as f32 + 0.5) / 4.0,
                            y as f32 + (sy as f32 + 0.5) / 4.0,
                        )
                        .unwrap();
                    let t = -cam.from.y / d.y;
                    let p = cam.from + d * t;
                    sum += LIGHTS.iter().map(|l| l.radiance * form_factor(p.x as f64, p.z as f64, l.rect)).sum::<f64>();
                }
            }
            let v = ALBEDO * sum / 16.0 * emission_scale;
            out.push([v; 3]);
        }
    }
    out
}

fn settings(integrator: Integrator, spp: u32) -> RenderSettings {
    RenderSettings { width: 24, height: 24, spp, max_bounces: 1, integrator, ..RenderSettings::default() }
}

#[test]
fn form_factor_sanity() {
    // Under the middle of a huge rectangle the form factor tends to 1; quadrants add up.
    assert!((form_factor(0.0, 0.0, (-1e4, 1e4, -1e4, 1e4, 1.0)) - 1.0).abs() < 1e-3);
    let whole = form_factor(0.3, 0.1, (-1.0, 1.0, -1.0, 1.0, 0.7));
    let halves = form_factor(0.3, 0.1, (-1.0, 0.0, -1.0, 1.0, 0.7)) + form_factor(0.3, 0.1, (0.0, 1.0, -1.0, 1.0, 0.7));
    assert!((whole - halves).abs() < 1e-12);
}

#[test]
fn unbiased_integrators_match_the_rectangle_light_irradiance() {
    let dir = tempfile::tempdir().unwrap();
    let scene = plane_scene(dir.path());
    let expected = plane_expected(&scene, 24, 24, 1.0);
    let mut configs: Vec<(String, RenderSettings)> = vec![("bsdf".into(), settings(Integrator::Bsdf, 256))];
    for integrator in [Integrator::Nee, Integrator::Mis] {
        for light_sampler in [LightSamplerKind::Uniform, LightSamplerKind::Power, LightSamplerKind::Tree] {
            for triangle_sampling in [TriangleSampling::Area, TriangleSampling::SolidAngle] {
                let s = RenderSettings { light_sampler, triangle_sampling, ..settings(integrator, 32) };
                configs.push((format!("{} {light_sampler:?} {triangle_sampling:?}", integrator.name()), s));
            }
        }
    }
    configs.push((
        "mis balance".into(),
        RenderSettings { mis_heuristic: MisHeuristic::Balance, ..settings(Integrator::Mis, 32) },
    ));
    configs.push((
        "mis robust offsets".into(),
        RenderSettings { offset_mode: OffsetMode::Robust, ..settings(Integrator::Mis, 32) },
    ));
    let truth = expected.iter().map(|e| e[0]).sum::<f64>() / expected.len() as f64;
    let mut failures = Vec::new();
    for (name, s) in configs {
        let r = render_with_variance(&scene, s);
        let z = image_z(&r, &expected);
        eprintln!("{name}: z = {z:.2}, mean {:.5} vs {truth:.5}", r.mean.mean()[0]);
        if z.abs() >= Z_LIMIT {
            failures.push(format!("{name}: z = {z:.2} (mean {:.5} vs expected {truth:.5})", r.mean.mean()[0]));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn nee_plus_bsdf_double_counts_direct_light() {
    let dir = tempfile::tempdir().unwrap();
    let scene = plane_scene(dir.path());
    let r = render_with_variance(&scene, settings(Integrator::NeeBsdf, 64));
    let z_double = image_z(&r, &plane_expected(&scene, 24, 24, 2.0));
    let z_right = image_z(&r, &plane_expected(&scene, 24, 24, 1.0));
    assert!(z_double.abs() < Z_LIMIT, "nee+bsdf should be ≈ 2× the direct light: z = {z_double:.2}");
    assert!(z_right > 10.0, "nee+bsdf must be detectably wrong: z against the truth = {z_right:.2}");
}

/// White furnace: a convex diffuse polyhedron (albedo 0.8) in a constant environment of 1
/// reflects exactly 0.8 everywhere.
#[test]
fn white_furnace() {
    let dir = tempfile::tempdir().unwrap();
    let mut obj = ObjWriter::default();
    obj.object("sphere", "grey");
    obj.icosphere([0.0, 0.0, 0.0], 1.0, 2);
    write(dir.path(), "sphere.obj", &obj.finish("", "sphere.mtl"));
    write(dir.path(), "sphere.mtl", "newmtl grey\nKd 0.8 0.8 0.8\n");
    let toml = write(
        dir.path(),
        "furnace.toml",
        "[camera]\nfrom = [0, 0, 4]\nto = [0, 0, 0]\nvfov = 10\n[[mesh]]\npath = \"sphere.obj\"\n[environment]\ncolor = [1, 1, 1]\n",
    );
    let scene = Scene::load(&toml).unwrap();
    let expected = vec![[0.8f64; 3]; 16 * 16];
    for integrator in [Integrator::Bsdf, Integrator::Nee, Integrator::Mis] {
        let r = render_with_variance(
            &scene,
            RenderSettings { width: 16, height: 16, spp: 32, max_bounces: 8, integrator, ..Default::default() },
        );
        let z = image_z(&r, &expected);
        assert!(z.abs() < Z_LIMIT, "{}: z = {z:.2}, mean {:?}", integrator.name(), r.mean.mean());
    }
}

/// An environment map that is black but for one bright texel above a Lambertian plane:
/// L = ρ/π · L_texel · Δφ · (sin²θ1 − sin²θ0) / 2 everywhere on the plane.
#[test]
fn single_bright_texel_environment() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h, ti, tj, value) = (16usize, 8usize, 5usize, 2usize, 50.0f32);
    exr::prelude::write_rgb_file(dir.path().join("sun.exr"), w, h, |i, j| {
        if (i, j) == (ti, tj) {
            (value, value, value)
        } else {
            (0.0, 0.0, 0.0)
        }
    })
    .unwrap();
    let mut obj = ObjWriter::default();
    obj.object("plane", "plane");
    obj.quad([[-10.0, 0.0, -10.0], [10.0, 0.0, -10.0], [10.0, 0.0, 10.0], [-10.0, 0.0, 10.0]], [0.0, 1.0, 0.0]);
    write(dir.path(), "plane.obj", &obj.finish("", "plane.mtl"));
    write(dir.path(), "plane.mtl", &format!("newmtl plane\nKd {ALBEDO} {ALBEDO} {ALBEDO}\n"));
    let toml = write(
        dir.path(),
        "env.toml",
        "[camera]\nfrom = [0, 1, 0]\nto = [0, 0, 0]\nup = [0, 0, -1]\nvfov = 30\n[[mesh]]\npath = \"plane.obj\"\n[environment]\npath = \"sun.exr\"\n",
    );
    let scene = Scene::load(&toml).unwrap();
    let pi = std::f64::consts::PI;
    let (t0, t1) = (tj as f64 / h as f64 * pi, (tj + 1) as f64 / h as f64 * pi);
    let irradiance = value as f64 * (2.0 * pi / w as f64) * (t1.sin().powi(2) - t0.sin().powi(2)) / 2.0;
    let expected = vec![[ALBEDO / pi * irradiance; 3]; 16 * 16];
    for (integrator, spp) in [(Integrator::Bsdf, 256), (Integrator::Nee, 32), (Integrator::Mis, 32)] {
        let r = render_with_variance(
            &scene,
            RenderSettings { width: 16, height: 16, spp, max_bounces: 1, integrator, ..Default::default() },
        );
        let z = image_z(&r, &expected);
        assert!(
            z.abs() < Z_LIMIT,
            "{}: z = {z:.2}, mean {:?}, expected {:.5}",
            integrator.name(),
            r.mean.mean(),
            expected[0][0]
        );
    }
}

/// NEE splitting (`light_samples` N, `light_samples_depth` D): N light samples and one BSDF
/// sample per vertex in Veach's multi-sample model stay unbiased for N = 1, 2, 4 on every
/// integrator that does NEE — direct light under the two rectangle lights (closed form), and
/// a closed box of emitting walls (L = Le Σ ρ^k, MIS and ReSTIR), where every vertex's emitter
/// hits are weighted against the N samples taken at the vertex before (with D = 1 only the
/// first has N) — and nee+bsdf still counts direct light exactly twice.
#[test]
fn nee_splitting_is_unbiased() {
    use neelab::sampling::sobol::SamplerKind;
    let dir = tempfile::tempdir().unwrap();
    let plane = plane_scene(dir.path());
    let expected = plane_expected(&plane, 24, 24, 1.0);
    let mut failures = Vec::new();
    let mut check = |name: String, z: f64| {
        eprintln!("{name}: z = {z:.2}");
        if z.abs() >= Z_LIMIT {
            failures.push(format!("{name}: z = {z:.2}"));
        }
    };
    for integrator in [Integrator::Nee, Integrator::Mis] {
        for light_samples in [1, 2, 4] {
            for sampler in [SamplerKind::Sobol, SamplerKind::Independent] {
                let s = RenderSettings { light_samples, sampler, ..settings(integrator, 16) };
                let r = render_with_variance(&plane, s);
                check(
                    format!("plane {} N={light_samples} {}", integrator.name(), sampler.name()),
                    image_z(&r, &expected),
                );
            }
        }
    }
    let r = render_with_variance(&plane, RenderSettings { light_samples: 2, ..settings(Integrator::NeeBsdf, 32) });
    check(
        "plane nee+bsdf N=2 against twice the direct light".into(),
        image_z(&r, &plane_expected(&plane, 24, 24, 2.0)),
    );

    let box_dir = tempfile::tempdir().unwrap();
    let closed_box = Scene::load(&closed_box_scene(box_dir.path(), 0.5, 1.0)).unwrap();
    let bounces = 6;
    // Le Σ_{k=0}^{B} ρ^k: emission seen after 0 … B scattering events.
    let box_expected = vec![[2.0 - 0.5f64.powi(bounces as i32); 3]; 16 * 16];
    let box_settings = |integrator, light_samples, light_samples_depth, light_sampler| RenderSettings {
        width: 16,
        height: 16,
        spp: 8,
        max_bounces: bounces,
        integrator,
        light_samples,
        light_samples_depth,
        light_sampler,
        ..Default::default()
    };
    for (integrator, n, depth, light_sampler) in [
        (Integrator::Mis, 2, 0, LightSamplerKind::Power),
        (Integrator::Mis, 4, 0, LightSamplerKind::Tree),
        (Integrator::Mis, 4, 1, LightSamplerKind::Power),
        (Integrator::Mis, 2, 2, LightSamplerKind::Uniform),
        (Integrator::Mis, 2, 0, LightSamplerKind::Restir),
    ] {
        // (The nee integrator is checked on the plane only: in the box's corners its light
        // points come arbitrarily close with no BSDF side to weigh them, a heavy tail whose
        // sample variance at 8 spp is no standard error — N = 1 misses too.)
        let r = render_with_variance(&closed_box, box_settings(integrator, n, depth, light_sampler));
        check(
            format!("box {} {} N={n} D={depth}", integrator.name(), light_sampler.name()),
            image_z(&r, &box_expected),
        );
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
