//! Smooth dielectrics (OBJ `illum` 7, glTF KHR_materials_transmission/ior/volume) rendered
//! against closed forms: exact Fresnel reflectance at every angle, the energy a slab reflects
//! and transmits (with multiple internal reflections, tints and Beer–Lambert absorption), a
//! glass sphere that vanishes in a white furnace, and caustics that only BSDF sampling finds.
mod common;

use common::*;
use neelab::materials::MaterialKind;
use neelab::render::{Integrator, RenderSettings, ShaderFeatures};
use neelab::scene::{ObjWriter, Scene};
use neelab::stats::block_z_test;
use std::path::Path;

/// Exact unpolarised Fresnel reflectance in f64, written out independently of the renderer's.
fn fresnel(cos_i: f64, eta: f64) -> f64 {
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let r_s = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    let r_p = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    0.5 * (r_s * r_s + r_p * r_p)
}

/// The box x, y ∈ [−h, h], z ∈ [z0, z1], faces outwards.
fn slab(obj: &mut ObjWriter, h: f64, z0: f64, z1: f64) {
    obj.quad([[-h, -h, z1], [h, -h, z1], [h, h, z1], [-h, h, z1]], [0.0, 0.0, 1.0]);
    obj.quad([[-h, -h, z0], [h, -h, z0], [h, h, z0], [-h, h, z0]], [0.0, 0.0, -1.0]);
    for (axis, side) in [(0usize, -1.0), (0, 1.0), (1, -1.0), (1, 1.0)] {
        let p = |a: f64, z: f64| {
            let mut p = [0.0, 0.0, z];
            p[axis] = side * h;
            p[1 - axis] = a * h;
            p
        };
        let mut n = [0.0; 3];
        n[axis] = side;
        obj.quad([p(-1.0, z0), p(1.0, z0), p(1.0, z1), p(-1.0, z1)], n);
    }
}

fn settings(size: u32, spp: u32, max_bounces: u32) -> RenderSettings {
    RenderSettings { width: size, height: size, spp, max_bounces, ..RenderSettings::default() }
}

/// Only the first interface (max_bounces 1) of a glass slab under a white sky, seen from 45°
/// to 75°: every pixel is Fresnel's F at its own angle of incidence (reflected rays escape to
/// the sky, refracted ones end at the back face). Checked per band of rows within 4 standard
/// errors, so a Schlick approximation or a swapped polarisation term fails.
#[test]
fn fresnel_reflectance_is_exact_at_every_angle() {
    let dir = tempfile::tempdir().unwrap();
    let mut obj = ObjWriter::default();
    obj.object("glass", "glass");
    slab(&mut obj, 50.0, -1.0, 0.0);
    write(dir.path(), "s.obj", &obj.finish("", "s.mtl"));
    write(dir.path(), "s.mtl", "newmtl glass\nNi 1.5\nillum 7\n");
    // Looking down at 60° from the normal, ±15° vertically.
    let toml = write(
        dir.path(),
        "s.toml",
        "[camera]\nfrom = [0, 0, 1]\nto = [0, 1.7320508, 0]\nvfov = 30\n[[mesh]]\npath = \"s.obj\"\n\
         [environment]\ncolor = [1, 1, 1]\n",
    );
    let scene = Scene::load(&toml).unwrap();
    assert!(ShaderFeatures::of(&scene).dielectric);
    let size = 48;
    let r = render_with_variance(&scene, RenderSettings { integrator: Integrator::Mis, ..settings(size, 64, 1) });
    let camera = scene.camera.clone().unwrap();
    let bands = 6;
    let mut worst = 0.0f64;
    for band in 0..bands {
        let (mut diff, mut var) = (0.0f64, 0.0f64);
        for y in band * size / bands..(band + 1) * size / bands {
            for x in 0..size {
                let d = camera.ray_direction(size, size, x as f32 + 0.5, y as f32 + 0.5).unwrap();
                let expected = fresnel(-d.z as f64, 1.5);
                let i = (y * size + x) as usize;
                diff += r.mean.pixels[i][0] as f64 - expected;
                var += r.variance.pixels[i][0] as f64 / r.totals.spp as f64;
            }
        }
        let z = diff / var.sqrt();
        worst = worst.max(z.abs());
        assert!(z.abs() < 4.0, "band {band}: z = {z:.2}");
    }
    eprintln!("Fresnel bands: max |z| {worst:.2}");
}

/// A glass slab between a red emitter behind the camera and a green one behind the slab, seen
/// head-on (vfov 4°): with every internal reflection followed (64 bounces), red is the slab's
/// reflectance r·ks + (1−r)²·tf²·r·ks / (1 − (r·ks)²) and green its transmittance
/// (1−r)²·tf² / (1 − (r·ks)²), r = ((η−1)/(η+1))². Untinted, they are 2r/(1+r) and
/// (1−r)/(1+r): the 1/η² radiance factors of entering and leaving cancel exactly.
#[test]
fn a_glass_slab_reflects_and_transmits_its_closed_forms() {
    for (ks, tf, eta) in [(1.0f64, 1.0f64, 1.5f64), (0.8, 0.5, 1.5), (1.0, 1.0, 2.5)] {
        let dir = tempfile::tempdir().unwrap();
        let mut obj = ObjWriter::default();
        obj.object("glass", "glass");
        slab(&mut obj, 5.0, -0.5, 0.0);
        obj.object("red", "red");
        obj.quad([[-20.0, -20.0, 3.0], [20.0, -20.0, 3.0], [20.0, 20.0, 3.0], [-20.0, 20.0, 3.0]], [0.0, 0.0, -1.0]);
        obj.object("green", "green");
        obj.quad([[-20.0, -20.0, -2.0], [20.0, -20.0, -2.0], [20.0, 20.0, -2.0], [-20.0, 20.0, -2.0]], [0.0, 0.0, 1.0]);
        write(dir.path(), "s.obj", &obj.finish("", "s.mtl"));
        write(
            dir.path(),
            "s.mtl",
            &format!(
                "newmtl glass\nKs {ks} {ks} {ks}\nTf {tf} {tf} {tf}\nNi {eta}\nillum 7\n\
                 newmtl red\nKd 0 0 0\nKe 1 0 0\nnewmtl green\nKd 0 0 0\nKe 0 1 0\n"
            ),
        );
        let toml = write(
            dir.path(),
            "s.toml",
            "[camera]\nfrom = [0, 0, 2]\nto = [0, 0, -1]\nvfov = 4\n[[mesh]]\npath = \"s.obj\"\n",
        );
        let scene = Scene::load(&toml).unwrap();
        let glass = scene.materials.iter().find(|m| m.name == "glass").unwrap();
        assert_eq!(glass.kind, MaterialKind::Dielectric);
        assert_eq!((glass.ior, glass.specular.x, glass.transmittance.x), (eta as f32, ks as f32, tf as f32));
        let r = render_with_variance(&scene, settings(32, 64, 64));
        let r0 = ((eta - 1.0) / (eta + 1.0)).powi(2);
        let rk = r0 * ks;
        let expected_t = (1.0 - r0).powi(2) * tf * tf / (1.0 - rk * rk);
        let expected_r = rk + (1.0 - r0).powi(2) * tf * tf * rk / (1.0 - rk * rk);
        // The widest ray is 2.8° off the normal: F moves by less than this there.
        let angle_bound = (fresnel((2.9f64).to_radians().cos(), eta) - r0).abs() * 4.0;
        for (channel, expected, what) in [(0, expected_r, "reflectance"), (1, expected_t, "transmittance")] {
            let (mean, se) = image_mean_and_error(&r, channel);
            assert!(
                (mean - expected).abs() < 4.0 * se + angle_bound,
                "ks {ks} tf {tf} η {eta}: {what} {mean} ± {se}, closed form {expected}"
            );
        }
    }
}

/// A glass sphere (flat facets, η 1.5) in a white furnace is invisible: every path leaves the
/// glass again, each Fresnel choice has weight 1 and the 1/η² of entering cancels the η² of
/// leaving, so every pixel is exactly 1 with no variance — under the default Russian roulette
/// too, which judges throughput × η² (a path inside glass is not at risk). Seen from inside,
/// the same sky is η² brighter (radiance is compressed into the denser medium's smaller solid
/// angle), which pins down the radiance factor itself.
#[test]
fn a_glass_sphere_in_a_white_furnace_is_invisible() {
    let dir = tempfile::tempdir().unwrap();
    let mut obj = ObjWriter::default();
    obj.object("ball", "glass");
    obj.icosphere([0.0, 0.0, 0.0], 1.0, 3);
    write(dir.path(), "b.obj", &obj.finish("", "b.mtl"));
    write(dir.path(), "b.mtl", "newmtl glass\nNi 1.5\nillum 7\n");
    let toml = write(
        dir.path(),
        "b.toml",
        "[camera]\nfrom = [0, 0, 3]\nto = [0, 0, 0]\nvfov = 45\n[[mesh]]\npath = \"b.obj\"\n\
         [environment]\ncolor = [1, 1, 1]\n",
    );
    let scene = Scene::load(&toml).unwrap();
    for integrator in [Integrator::Mis, Integrator::Bsdf] {
        // Up to 1000 events: near the silhouette a path can circle inside by total internal
        // reflection from facet to facet (a sphere proper would let it out), and 64 events
        // cut 0.3 % of the samples there (measured); none survive 1000.
        let (image, totals) = render(&scene, RenderSettings { integrator, ..settings(32, 8, 1000) });
        assert_eq!(totals.nonfinite_samples, 0);
        let worst = image.pixels.iter().map(|p| (p[0] as f64 - 1.0).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-4, "{}: a pixel is off by {worst}", integrator.name());
    }
    // From inside the glass, radiance is η² times the sky's: the camera sees exactly 2.25.
    let inside = write(
        dir.path(),
        "inside.toml",
        "[camera]\nfrom = [0, 0.1, 0.2]\nto = [0, 0, -1]\nvfov = 60\n[[mesh]]\npath = \"b.obj\"\n\
         [environment]\ncolor = [1, 1, 1]\n",
    );
    let (image, _) = render(&Scene::load(&inside).unwrap(), settings(16, 8, 1000));
    let worst = image.pixels.iter().map(|p| (p[0] as f64 - 2.25).abs()).fold(0.0, f64::max);
    assert!(worst < 1e-4, "inside the glass: a pixel is off η² by {worst}");
}

/// KHR_materials_volume: a glTF glass slab of thickness L with attenuationColor c at
/// attenuationDistance d absorbs a = c^(L/d) per crossing, so its transmittance is
/// (1−r)²·a / (1 − r²·a²) — the 1/η² factors and the Fresnel terms as for the OBJ slab.
#[test]
fn gltf_transmission_with_volume_absorption_follows_beer_lambert() {
    let dir = tempfile::tempdir().unwrap();
    let (c, d, thickness) = (0.5f64, 0.25f64, 0.5f64);
    write_gltf_slab(dir.path(), c, d, thickness);
    let toml = write(
        dir.path(),
        "s.toml",
        "[camera]\nfrom = [0, 0, 2]\nto = [0, 0, -1]\nvfov = 4\n[[mesh]]\npath = \"slab.gltf\"\n\
         [[mesh]]\npath = \"green.obj\"\n",
    );
    let mut obj = ObjWriter::default();
    obj.object("green", "green");
    obj.quad([[-20.0, -20.0, -2.0], [20.0, -20.0, -2.0], [20.0, 20.0, -2.0], [-20.0, 20.0, -2.0]], [0.0, 0.0, 1.0]);
    write(dir.path(), "green.obj", &obj.finish("", "green.mtl"));
    write(dir.path(), "green.mtl", "newmtl green\nKd 0 0 0\nKe 0 1 0\n");
    let scene = Scene::load(&toml).unwrap();
    let glass = scene.materials.iter().find(|m| m.name == "glass").unwrap();
    assert_eq!(glass.kind, MaterialKind::Dielectric, "transmission 1, metallic 0: all glass");
    assert!((glass.absorption.x as f64 - (-c.ln() / d)).abs() < 1e-5);
    let r = render_with_variance(&scene, settings(32, 64, 64));
    let r0 = 0.04f64; // η = 1.5
    let a = c.powf(thickness / d);
    let expected = (1.0 - r0).powi(2) * a / (1.0 - r0 * r0 * a * a);
    let (mean, se) = image_mean_and_error(&r, 1);
    let angle_bound = (fresnel((2.9f64).to_radians().cos(), 1.5) - r0).abs() * 4.0;
    assert!((mean - expected).abs() < 4.0 * se + angle_bound, "transmittance {mean} ± {se}, closed form {expected}");
}

/// The slab [−5, 5]² × [−thickness, 0] as glTF: 12 triangles, a clear glass material with
/// KHR_materials_volume (attenuation `c` at distance `d`).
fn write_gltf_slab(dir: &Path, c: f64, d: f64, thickness: f64) {
    let mut obj = ObjWriter::default();
    obj.object("s", "s");
    slab(&mut obj, 5.0, -thickness, 0.0);
    // Reuse the OBJ writer's winding: read its vertices back, three per triangle.
    let text = obj.finish("", "unused.mtl");
    let mut verts: Vec<[f32; 3]> = Vec::new();
    let mut faces: Vec<Vec<usize>> = Vec::new();
    for line in text.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.first() {
            Some(&"v") => verts.push([w[1].parse().unwrap(), w[2].parse().unwrap(), w[3].parse().unwrap()]),
            Some(&"f") => faces.push(w[1..].iter().map(|i| i.parse::<usize>().unwrap() - 1).collect()),
            _ => {}
        }
    }
    let mut bin: Vec<u8> = Vec::new();
    let mut count = 0;
    for f in &faces {
        for k in 2..f.len() {
            for v in [f[0], f[k - 1], f[k]] {
                bin.extend(verts[v].iter().flat_map(|x| x.to_le_bytes()));
                count += 1;
            }
        }
    }
    std::fs::write(dir.join("slab.bin"), &bin).unwrap();
    let json = serde_json::json!({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "extensionsUsed": ["KHR_materials_transmission", "KHR_materials_ior", "KHR_materials_volume"],
        "materials": [{"name": "glass", "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.0},
            "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0},
                           "KHR_materials_ior": {"ior": 1.5},
                           "KHR_materials_volume": {"attenuationColor": [c, c, c], "attenuationDistance": d,
                                                    "thicknessFactor": thickness}}}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "material": 0}]}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": count, "type": "VEC3",
                       "min": [-5.0, -5.0, -thickness], "max": [5.0, 5.0, 0.0]}],
        "bufferViews": [{"buffer": 0, "byteLength": bin.len()}],
        "buffers": [{"byteLength": bin.len(), "uri": "slab.bin"}]
    });
    write(dir, "slab.gltf", &json.to_string());
}

/// A floor lit through a glass slab: shadow rays cannot pass glass, so the light under it (a
/// caustic) arrives only by BSDF sampling. `mis` must agree with pure path tracing (`bsdf`)
/// everywhere, and NEE alone (`nee`), which never counts BSDF-found emission, leaves the
/// floor under the slab black.
#[test]
fn light_through_glass_arrives_only_by_bsdf_sampling() {
    let dir = tempfile::tempdir().unwrap();
    let mut obj = ObjWriter::default();
    obj.object("floor", "floor");
    obj.quad([[-2.0, -2.0, 0.0], [2.0, -2.0, 0.0], [2.0, 2.0, 0.0], [-2.0, 2.0, 0.0]], [0.0, 0.0, 1.0]);
    obj.object("glass", "glass");
    slab(&mut obj, 0.6, 0.5, 0.7);
    obj.object("lamp", "lamp");
    obj.quad([[-1.0, -1.0, 2.0], [1.0, -1.0, 2.0], [1.0, 1.0, 2.0], [-1.0, 1.0, 2.0]], [0.0, 0.0, -1.0]);
    write(dir.path(), "c.obj", &obj.finish("", "c.mtl"));
    write(
        dir.path(),
        "c.mtl",
        "newmtl floor\nKd 0.8 0.8 0.8\nnewmtl glass\nNi 1.5\nillum 7\nnewmtl lamp\nKd 0 0 0\nKe 4 4 4\n",
    );
    // Straight down at the floor from below the lamp: the slab fills the middle of the view.
    let toml = write(
        dir.path(),
        "c.toml",
        "[camera]\nfrom = [0, 0, 1.9]\nto = [0, 0, 0]\nup = [0, 1, 0]\nvfov = 70\n[[mesh]]\npath = \"c.obj\"\n",
    );
    let scene = Scene::load(&toml).unwrap();
    let s = |integrator, spp, seed| RenderSettings { integrator, seed, ..settings(32, spp, 6) };
    let mis = render_with_variance(&scene, s(Integrator::Mis, 256, 1));
    let bsdf = render_with_variance(&scene, s(Integrator::Bsdf, 512, 2));
    let t = block_z_test(&bsdf.estimate(), &mis.estimate(), 8, 0.01);
    assert!(t.passed(), "bsdf vs mis max |z| {:.2} ≥ {:.2}", t.max_abs_z(), t.threshold);
    // The centre pixels see the floor through the slab: lit for mis, black for nee alone.
    let (nee, _) = render(&scene, s(Integrator::Nee, 64, 3));
    let centre = |img: &neelab::output::Image| {
        let mut sum = 0.0f64;
        for y in 12..20 {
            for x in 12..20 {
                sum += img.pixels[y * 32 + x][1] as f64;
            }
        }
        sum / 64.0
    };
    assert!(centre(&mis.mean) > 0.1, "the floor under the glass is lit: {}", centre(&mis.mean));
    // Only the light reflected by the slab's top (seen through it, back from the floor) is
    // NEE's: the floor's NEE shadow rays all hit glass.
    assert!(centre(&nee) < 0.05 * centre(&mis.mean), "nee {} vs mis {}", centre(&nee), centre(&mis.mean));
}
