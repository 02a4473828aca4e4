//! glTF alphaMode MASK (and BLEND read as MASK at 0.5) through both trace backends: the
//! camera sees through the holes, shadow rays pass them exactly where geometry with real
//! holes lets light through, a masked emitter's holes emit nothing (NEE agrees with BSDF
//! sampling, power counts only the solid part), and scenes without masks compile no any-hit.
mod common;

use common::*;
use neelab::lights::LightList;
use neelab::materials::AlphaMode;
use neelab::render::{Backend, Integrator, RenderSettings, ShaderFeatures};
use neelab::scene::{ObjWriter, Scene};
use neelab::stats::block_z_test;
use serde_json::json;
use std::path::Path;

fn settings(size: u32, spp: u32, bounces: u32, backend: Backend) -> RenderSettings {
    RenderSettings { width: size, height: size, spp, max_bounces: bounces, backend, ..RenderSettings::default() }
}

/// A 4 × 4 alpha checkerboard (white, alpha 255 where i + j is even, else 0).
fn alpha_checker() -> Vec<[u8; 4]> {
    (0..16).map(|k| if (k % 4 + k / 4) % 2 == 0 { [255; 4] } else { [255, 255, 255, 0] }).collect()
}

fn solid(i: u32, j: u32) -> bool {
    (i + j).is_multiple_of(2)
}

/// Through the holes of a masked quad (cutoff 0.5, NEAREST) the camera sees the red sky; the
/// solid cells show their emission: exactly, pixel by pixel, through the pipeline's any-hit
/// shader, the ray-query loop and the software traversal alike.
#[test]
fn the_camera_sees_through_the_holes() {
    let dir = tempfile::tempdir().unwrap();
    write_png(dir.path(), "a.png", 4, 4, &alpha_checker());
    let material = json!({"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "baseColorTexture": {"index": 0}},
                          "emissiveFactor": [0.2, 0.3, 0.4], "alphaMode": "MASK"});
    let extra = json!({"textures": [{"source": 0, "sampler": 0}], "images": [{"uri": "a.png"}],
                       "samplers": [{"magFilter": 9728, "minFilter": 9728}]});
    let toml = quad_scene(dir.path(), material, extra, None, "[environment]\ncolor = [1, 0, 0]\n");
    let scene = Scene::load(&toml).unwrap();
    assert_eq!(scene.materials[0].alpha_mode, AlphaMode::Mask { cutoff: 0.5 });
    assert!(ShaderFeatures::of(&scene).alpha_mask);
    let n = 16;
    for backend in [Backend::Pipeline, Backend::Query, Backend::Software] {
        let (image, _) = render(&scene, settings(n, 4, 0, backend));
        for y in 0..n {
            for x in 0..n {
                let expected = if solid(x / 4, y / 4) { [0.2, 0.3, 0.4] } else { [1.0, 0.0, 0.0] };
                let p = image.pixels[(y * n + x) as usize];
                assert!(
                    p.iter().zip(expected).all(|(a, b)| (a - b).abs() < 1e-6),
                    "{backend:?}: pixel ({x}, {y}) {p:?}, expected {expected:?}"
                );
            }
        }
    }
}

/// floor.obj: a grey Lambert floor [−3, 3]² at y = 0 facing up.
fn write_floor(dir: &Path) {
    let mut floor = ObjWriter::default();
    floor.object("floor", "grey");
    floor.quad([[-3.0, 0.0, -3.0], [3.0, 0.0, -3.0], [3.0, 0.0, 3.0], [-3.0, 0.0, 3.0]], [0.0, 1.0, 0.0]);
    write(dir, "floor.obj", &floor.finish("", "floor.mtl"));
    write(dir, "floor.mtl", "newmtl grey\nKd 0.7 0.7 0.7\n");
}

/// A glTF mesh of quads in the plane y = `y` facing +y, each (x0, z0, size), with uvs over
/// [−1, 1]² (u along +x, v along +z) and `material`.
fn cells_gltf(
    dir: &Path,
    name: &str,
    cells: &[(f32, f32, f32)],
    y: f32,
    material: serde_json::Value,
    extra: serde_json::Value,
) {
    let (mut positions, mut uvs, mut indices) = (Vec::<f32>::new(), Vec::<f32>::new(), Vec::<u16>::new());
    for &(x0, z0, s) in cells {
        let base = (positions.len() / 3) as u16;
        for (dx, dz) in [(0.0, 0.0), (0.0, s), (s, s), (s, 0.0)] {
            positions.extend([x0 + dx, y, z0 + dz]);
            uvs.extend([(x0 + dx + 1.0) / 2.0, (z0 + dz + 1.0) / 2.0]);
        }
        // Counter-clockwise seen from above (+y).
        indices.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
    }
    let mut bin: Vec<u8> = positions.iter().flat_map(|f| f.to_le_bytes()).collect();
    bin.extend(uvs.iter().flat_map(|f| f.to_le_bytes()));
    bin.extend(indices.iter().flat_map(|i| i.to_le_bytes()));
    std::fs::write(dir.join(format!("{name}.bin")), &bin).unwrap();
    let (np, nu) = (positions.len() * 4, uvs.len() * 4);
    let mut gltf = json!({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "materials": [material],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": positions.len() / 3, "type": "VEC3", "min": [-1, y, -1], "max": [1, y, 1]},
            {"bufferView": 1, "componentType": 5126, "count": uvs.len() / 2, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5123, "count": indices.len(), "type": "SCALAR"}],
        "bufferViews": [{"buffer": 0, "byteLength": np}, {"buffer": 0, "byteOffset": np, "byteLength": nu},
                        {"buffer": 0, "byteOffset": np + nu, "byteLength": indices.len() * 2}],
        "buffers": [{"byteLength": bin.len(), "uri": format!("{name}.bin")}]
    });
    for (k, v) in extra.as_object().unwrap() {
        gltf[k] = v.clone();
    }
    write(dir, &format!("{name}.gltf"), &gltf.to_string());
}

/// A masked plate over a floor under a directional light casts the shadow of a plate with
/// real holes: with one bounce into a black sky the image is deterministic (NEE of a delta
/// light), and the two agree pixel by pixel (but for pixels whose jittered samples graze a
/// cell edge), on both backends.
#[test]
fn shadow_rays_pass_the_holes_as_real_holes() {
    let dir = tempfile::tempdir().unwrap();
    write_png(dir.path(), "a.png", 4, 4, &alpha_checker());
    write_floor(dir.path());
    let base = json!({"pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.8, 0.3, 1], "metallicFactor": 0}});
    let mut masked = base.clone();
    masked["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0});
    masked["alphaMode"] = json!("MASK");
    let extra = json!({"textures": [{"source": 0, "sampler": 0}], "images": [{"uri": "a.png"}],
                       "samplers": [{"magFilter": 9728, "minFilter": 9728}]});
    cells_gltf(dir.path(), "masked", &[(-1.0, -1.0, 2.0)], 1.0, masked, extra);
    // Texel (i, j) covers x ∈ [−1 + i/2, −½ + i/2], z likewise with j (v along +z).
    let cells: Vec<(f32, f32, f32)> = (0..16u32)
        .filter(|k| solid(k % 4, k / 4))
        .map(|k| (-1.0 + 0.5 * (k % 4) as f32, -1.0 + 0.5 * (k / 4) as f32, 0.5))
        .collect();
    cells_gltf(dir.path(), "holes", &cells, 1.0, base, json!({}));
    let scene = |plate: &str| {
        let toml = write(
            dir.path(),
            &format!("{plate}.toml"),
            &format!(
                "[camera]\nfrom = [0, 4, 3.5]\nto = [0, 0, 0]\nvfov = 50\n[[mesh]]\npath = \"floor.obj\"\n[[mesh]]\npath = \"{plate}.gltf\"\n\
                 [[light]]\ntype = \"directional\"\ndirection = [0.2, -1, -0.3]\nirradiance = [3, 3, 3]\n"
            ),
        );
        Scene::load(&toml).unwrap()
    };
    let (masked, holes) = (scene("masked"), scene("holes"));
    assert!(ShaderFeatures::of(&masked).alpha_mask && !ShaderFeatures::of(&holes).alpha_mask);
    let n = 48u32;
    for backend in [Backend::Pipeline, Backend::Query, Backend::Software] {
        let s = RenderSettings { integrator: Integrator::Mis, ..settings(n, 4, 1, backend) };
        let (a, _) = render(&masked, s.clone());
        let (b, _) = render(&holes, s);
        let differing = a
            .pixels
            .iter()
            .zip(&b.pixels)
            .filter(|(p, q)| p.iter().zip(q.iter()).any(|(x, y)| (x - y).abs() > 1e-4))
            .count();
        let shadowed = b.pixels.iter().filter(|p| p[0] == 0.0).count();
        assert!(shadowed > 100, "{backend:?}: the plate casts a shadow ({shadowed} black pixels)");
        assert!(differing <= (n * n / 50) as usize, "{backend:?}: {differing} of {} pixels differ", n * n);
    }
}

/// A masked emitter (checker alpha inside each of its two triangles): its holes emit
/// nothing, for NEE at its sampled points as for BSDF rays (which pass them), so `nee` and
/// `mis` agree with `bsdf` per block; its power is half the unmasked one; BLEND reads as MASK
/// at 0.5 with a warning; a negative alphaCutoff is refused.
#[test]
fn a_masked_emitter_emits_only_where_it_is_solid() {
    let dir = tempfile::tempdir().unwrap();
    write_png(dir.path(), "a.png", 4, 4, &alpha_checker());
    write_floor(dir.path());
    let extra = json!({"textures": [{"source": 0, "sampler": 0}], "images": [{"uri": "a.png"}],
                       "samplers": [{"magFilter": 9728, "minFilter": 9728}],
                       "extensionsUsed": ["KHR_materials_emissive_strength"]});
    let lamp = |mode: &str| {
        json!({"pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1], "baseColorTexture": {"index": 0}},
               "emissiveFactor": [1, 1, 1], "alphaMode": mode,
               "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4}}})
    };
    // The lamp at y = 0.8 facing down: the cell quads are wound for +y, so flip with a node.
    cells_gltf(dir.path(), "lamp", &[(-1.0, -1.0, 2.0)], 0.8, lamp("MASK"), extra.clone());
    let mut gltf: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("lamp.gltf")).unwrap()).unwrap();
    gltf["nodes"] = json!([{"mesh": 0, "matrix": [1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1, 0, 0, 1.6, 0, 1]}]);
    write(dir.path(), "lamp.gltf", &gltf.to_string());
    let toml = write(
        dir.path(),
        "s.toml",
        "[camera]\nfrom = [0, 2.5, 3]\nto = [0, 0, 0]\nvfov = 55\n[[mesh]]\npath = \"floor.obj\"\n[[mesh]]\npath = \"lamp.gltf\"\n",
    );
    let scene = Scene::load(&toml).unwrap();
    let lights = LightList::build(&scene);
    let unmasked = 4.0 * 2.0 * std::f64::consts::PI; // Le × area of a triangle (2) × π
    assert_eq!(lights.powers.len(), 2);
    // The integration grid (k = 12 sub-triangles a side here) does not follow the cells'
    // edges: sub-triangles straddling them (≈ 1/k of the area) miscount by up to half each.
    for p in &lights.powers {
        assert!((p - 0.5 * unmasked).abs() < 0.05 * unmasked, "power {p} vs half of {unmasked}");
    }
    let s = |integrator, spp, seed| RenderSettings { integrator, seed, ..settings(32, spp, 1, Backend::Auto) };
    let bsdf = render_with_variance(&scene, s(Integrator::Bsdf, 1024, 1));
    for integrator in [Integrator::Nee, Integrator::Mis] {
        let other = render_with_variance(&scene, s(integrator, 256, 2));
        let t = block_z_test(&bsdf.estimate(), &other.estimate(), 8, 0.01);
        assert!(t.passed(), "{} vs bsdf: max |z| {:.2} ≥ {:.2}", integrator.name(), t.max_abs_z(), t.threshold);
    }
    // BLEND and a bad cutoff.
    cells_gltf(dir.path(), "blend", &[(-1.0, -1.0, 2.0)], 0.8, lamp("BLEND"), extra.clone());
    let blend = Scene::load(&dir.path().join("blend.gltf")).unwrap();
    assert_eq!(blend.materials[0].alpha_mode, AlphaMode::Mask { cutoff: 0.5 });
    assert!(blend.stats.warnings.iter().any(|w| w.contains("BLEND")), "{:?}", blend.stats.warnings);
    let mut bad = lamp("MASK");
    bad["alphaCutoff"] = json!(-0.5);
    cells_gltf(dir.path(), "bad", &[(-1.0, -1.0, 2.0)], 0.8, bad, extra);
    let e = Scene::load(&dir.path().join("bad.gltf")).unwrap_err().to_string();
    assert!(e.contains("bad.gltf") && e.contains("alphaCutoff"), "{e}");
}

/// glTF doubleSided: a single-sided quad (the default) is invisible from behind — the camera
/// sees the sky through it (every ray culls back faces alike, shadow rays included) — while
/// from the front it is there; a double-sided one is seen from both sides. Exactly, on every
/// backend. (tests/scenes.rs: under a mirroring transform the front stays the front.)
#[test]
fn single_sided_gltf_surfaces_vanish_from_behind() {
    let dir = tempfile::tempdir().unwrap();
    for (double_sided, backend) in [
        (false, Backend::Pipeline),
        (false, Backend::Query),
        (false, Backend::Software),
        (true, Backend::Query),
        (true, Backend::Software),
    ] {
        let material = json!({"doubleSided": double_sided, "emissiveFactor": [0.2, 0.3, 0.4],
                              "pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1]}});
        // The quad faces +z, the camera at z = 2 sees its front...
        let front = quad_scene(dir.path(), material.clone(), json!({}), None, "[environment]\ncolor = [1, 0, 0]\n");
        let scene = Scene::load(&front).unwrap();
        assert_eq!(ShaderFeatures::of(&scene).single_sided, !double_sided);
        let (image, _) = render(&scene, settings(8, 1, 0, backend));
        assert!(image.pixels.iter().all(|p| *p == [0.2, 0.3, 0.4]), "{backend:?}: the front is seen");
        // ... and from z = −2 its back: the sky through a single-sided quad, black (no
        // emission on the back, and a black base colour) through a double-sided one.
        let back = write(
            dir.path(),
            "back.toml",
            &format!(
                "[camera]\nfrom = [0, 0, -2]\nto = [0, 0, 0]\nvfov = {}\n[[mesh]]\npath = \"quad.gltf\"\n[environment]\ncolor = [1, 0, 0]\n",
                2.0 * 0.4f64.atan().to_degrees()
            ),
        );
        let (image, _) = render(&Scene::load(&back).unwrap(), settings(8, 1, 0, backend));
        let expected = if double_sided { [0.0; 3] } else { [1.0, 0.0, 0.0] };
        assert!(
            image.pixels.iter().all(|p| *p == expected),
            "{backend:?}, double-sided {double_sided}: {:?}",
            image.pixels[0]
        );
    }
}
