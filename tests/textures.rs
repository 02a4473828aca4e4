//! Textures on the device against known pixels: emissive and base-colour texels through uv
//! interpolation, sRGB decoding, samplers and KHR_texture_transform; metallic-roughness
//! textures render exactly like the factors they stand for; normal maps (given tangents,
//! MikkTSpace, OBJ `norm`) against the closed form of a directional light; an emissive
//! checkerboard's black half gets no NEE samples and the image matches the same light made of
//! geometry; ray-cone LOD picks coarse mips far away and level 0 close up; bad textures are
//! errors naming the file.
mod common;

use common::*;
use glam::{Vec2, Vec3};
use neelab::lights::LightList;
use neelab::materials::bsdf::Bsdf;
use neelab::render::{Integrator, RenderSettings, Renderer, ShaderFeatures};
use neelab::scene::texture::{srgb_to_linear, UvTransform};
use neelab::scene::{ObjWriter, Scene};
use neelab::shaders::ShaderSources;
use neelab::stats::block_z_test;
use serde_json::json;

/// Settings: `size`² pixels, `spp`, at most `bounces` scattering events, independent samples.
fn settings(size: u32, spp: u32, bounces: u32, integrator: Integrator) -> RenderSettings {
    RenderSettings { width: size, height: size, spp, max_bounces: bounces, integrator, ..RenderSettings::default() }
}

/// A 4×4 texture of distinct colours (alpha 255): texel (i, j) = (40 i + 30, 50 j + 20, 13 (i + 4 j)).
fn distinct_texels() -> Vec<[u8; 4]> {
    (0..16u32).map(|k| [(40 * (k % 4) + 30) as u8, (50 * (k / 4) + 20) as u8, (13 * k) as u8, 255]).collect()
}

fn nearest_texel(texels: &[[u8; 4]], n: u32, uv: Vec2) -> [u8; 4] {
    let i = ((uv.x * n as f32).floor() as i64).rem_euclid(n as i64) as usize;
    let j = ((uv.y * n as f32).floor() as i64).rem_euclid(n as i64) as usize;
    texels[j * n as usize + i]
}

fn close(a: f32, b: f32, rel: f32) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-3)
}

/// The camera sees emission at LOD 0: every pixel is emissiveFactor × the sRGB-decoded texel
/// its uv names, through NEAREST sampling and KHR_texture_transform (offset, rotation, scale
/// with REPEAT wrapping).
#[test]
fn emissive_texels_reach_the_camera_through_uv_transforms() {
    let dir = tempfile::tempdir().unwrap();
    let texels = distinct_texels();
    write_png(dir.path(), "t.png", 4, 4, &texels);
    let transform =
        UvTransform { offset: Vec2::new(0.25, 0.5), rotation: std::f32::consts::FRAC_PI_2, scale: Vec2::new(2.0, 1.0) };
    for with_transform in [false, true] {
        let mut info = json!({"index": 0});
        if with_transform {
            info["extensions"] = json!({"KHR_texture_transform": {"offset": [0.25, 0.5], "rotation": std::f32::consts::FRAC_PI_2, "scale": [2.0, 1.0]}});
        }
        let material = json!({"pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1]}, "emissiveFactor": [1.0, 0.5, 0.25],
                               "emissiveTexture": info});
        let extra = json!({"textures": [{"source": 0, "sampler": 0}], "images": [{"uri": "t.png"}],
                           "samplers": [{"magFilter": 9728, "minFilter": 9728}]});
        let toml = quad_scene(dir.path(), material, extra, None, "");
        let scene = Scene::load(&toml).unwrap();
        assert_eq!(scene.textures.len(), 1);
        let f = ShaderFeatures::of(&scene);
        assert!(f.textures && f.emissive_textures && !f.normal_maps);
        let n = 16;
        let (image, _) = render(&scene, settings(n, 4, 0, Integrator::Mis));
        for y in 0..n {
            for x in 0..n {
                let uv = Vec2::new((x as f32 + 0.5) / n as f32, (y as f32 + 0.5) / n as f32);
                let uv = if with_transform { transform.apply(uv) } else { uv };
                // Pixels whose footprint straddles a texel edge after the transform are skipped.
                let fx = (uv.x * 4.0).fract().abs();
                let fy = (uv.y * 4.0).fract().abs();
                let edge = |f: f32| !(0.15..=0.85).contains(&f);
                if with_transform && (edge(fx) || edge(fy)) {
                    continue;
                }
                let t = nearest_texel(&texels, 4, uv);
                let expected = [1.0f32, 0.5, 0.25]
                    .iter()
                    .zip(t)
                    .map(|(s, c)| s * srgb_to_linear(c as f32 / 255.0))
                    .collect::<Vec<_>>();
                let p = image.pixels[(y * n + x) as usize];
                for c in 0..3 {
                    assert!(
                        close(p[c], expected[c], 2e-3),
                        "transform {with_transform}: pixel ({x}, {y}) {p:?}, expected {expected:?} (texel {t:?})"
                    );
                }
            }
        }
    }
}

/// `distinct_texels` with every texel doubled in both directions (8×8): bilinear filtering
/// inside a 2×2 block returns its colour exactly.
fn doubled(texels: &[[u8; 4]]) -> Vec<[u8; 4]> {
    (0..64usize).map(|k| texels[(k / 8 / 2) * 4 + (k % 8) / 2]).collect()
}

/// OBJ `map_Kd` in a white furnace (`bsdf`, one bounce: every path escapes with weight
/// albedo): each pixel is exactly Kd × the sRGB-decoded texel, v flipped (OBJ's v is up). The
/// texture's 2×2 blocks keep bilinear filtering exact in the pixels inside them. A JPEG loads
/// to the texels the `image` crate decodes from it.
#[test]
fn obj_map_kd_is_the_albedo_texel_by_texel() {
    let dir = tempfile::tempdir().unwrap();
    let cells = distinct_texels();
    let texels = doubled(&cells);
    write_png(dir.path(), "t.png", 8, 8, &texels);
    // The quad with vt: OBJ v = 1 at the top edge.
    let obj = "mtllib q.mtl\nv -1 1 0\nv 1 1 0\nv 1 -1 0\nv -1 -1 0\nvt 0 1\nvt 1 1\nvt 1 0\nvt 0 0\nusemtl tex\nf 1/1 4/4 3/3 2/2\n";
    write(dir.path(), "q.obj", obj);
    write(dir.path(), "q.mtl", "newmtl tex\nKd 0.5 1 0.8\nmap_Kd t.png\n");
    let toml = write(
        dir.path(),
        "q.toml",
        &format!(
            "[camera]\nfrom = [0, 0, 2]\nto = [0, 0, 0]\nvfov = {}\n[[mesh]]\npath = \"q.obj\"\n[environment]\ncolor = [1, 1, 1]\n",
            2.0 * 0.5f64.atan().to_degrees()
        ),
    );
    let scene = Scene::load(&toml).unwrap();
    assert_eq!(scene.textures[0].levels[0].texels, texels);
    let n = 16;
    let (image, _) = render(&scene, RenderSettings { rr_start_bounce: 100, ..settings(n, 4, 1, Integrator::Bsdf) });
    for j in 0..4u32 {
        for i in 0..4u32 {
            let t = cells[(j * 4 + i) as usize];
            let expected: Vec<f32> =
                [0.5f32, 1.0, 0.8].iter().zip(t).map(|(kd, c)| kd * srgb_to_linear(c as f32 / 255.0)).collect();
            for (x, y) in [(4 * i + 1, 4 * j + 1), (4 * i + 2, 4 * j + 2)] {
                let p = image.pixels[(y * n + x) as usize];
                for c in 0..3 {
                    assert!(
                        close(p[c], expected[c], 2e-3),
                        "texel ({i}, {j}), pixel ({x}, {y}): {p:?} vs {expected:?}"
                    );
                }
            }
        }
    }
    // JPEG: the same loader, the image crate's decoder.
    image::DynamicImage::ImageRgba8(
        image::RgbaImage::from_raw(8, 8, texels.iter().flatten().copied().collect()).unwrap(),
    )
    .to_rgb8()
    .save(dir.path().join("t.jpg"))
    .unwrap();
    let decoded: Vec<[u8; 4]> =
        image::open(dir.path().join("t.jpg")).unwrap().to_rgba8().pixels().map(|p| p.0).collect();
    write(dir.path(), "q.mtl", "newmtl tex\nKd 0.5 1 0.8\nmap_Kd t.jpg\n");
    let scene = Scene::load(&toml).unwrap();
    assert_eq!(scene.textures[0].levels[0].texels, decoded);
    let (image, totals) = render(&scene, settings(8, 1, 1, Integrator::Bsdf));
    assert_eq!(totals.nonfinite_samples, 0);
    assert!(image.pixels.iter().all(|p| p.iter().all(|c| *c > 0.0)));
}

/// A glTF metallic-roughness texture renders exactly like the factors it stands for: its
/// left half (G 255, B 0) gives roughness 0.5 × 1 and metallic 1 × 0, its right half (G 255,
/// B 255) roughness 0.5 and metallic 1; each half of the image equals, bit for bit, the render
/// of an untextured material with those factors (same seed, so the same paths).
#[test]
fn metallic_roughness_texels_equal_their_factors() {
    let dir = tempfile::tempdir().unwrap();
    write_png(dir.path(), "mr.png", 2, 1, &[[0, 255, 0, 255], [0, 255, 255, 255]]);
    let toml_extra = "[environment]\ncolor = [0.8, 0.9, 1.0]\n[[light]]\ntype = \"directional\"\ndirection = [-0.3, -0.2, -1]\nirradiance = [3, 3, 3]\n";
    let base = |extra: serde_json::Value| {
        let mut m = json!({"pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.6, 0.3, 1], "metallicFactor": 1.0, "roughnessFactor": 0.5}});
        for (k, v) in extra.as_object().unwrap() {
            m["pbrMetallicRoughness"][k] = v.clone();
        }
        m
    };
    let n = 16u32;
    let s = settings(n, 16, 2, Integrator::Mis);
    let textured = {
        let material = base(json!({"metallicRoughnessTexture": {"index": 0}}));
        let extra = json!({"textures": [{"source": 0, "sampler": 0}], "images": [{"uri": "mr.png"}],
                           "samplers": [{"magFilter": 9728, "minFilter": 9728}]});
        let scene = Scene::load(&quad_scene(dir.path(), material, extra, None, toml_extra)).unwrap();
        assert!(ShaderFeatures::of(&scene).textures);
        render(&scene, s.clone()).0
    };
    for (metallic, columns) in [(0.0f32, 0..n / 2), (1.0, n / 2..n)] {
        let material = base(json!({"metallicFactor": metallic}));
        let scene = Scene::load(&quad_scene(dir.path(), material, json!({}), None, toml_extra)).unwrap();
        let (plain, _) = render(&scene, s.clone());
        for y in 0..n {
            for x in columns.clone() {
                let i = (y * n + x) as usize;
                assert_eq!(textured.pixels[i], plain.pixels[i], "metallic {metallic}: pixel ({x}, {y})");
            }
        }
    }
}

/// The shading normal a constant normal-map texel (r, g, b) gives on the quad facing +z with
/// u along +x and v down the image: T = +x, B = cross(n, T)·w = +y (up the image, the map's
/// +Y), mapped = normalize(T x·s + B y·s + N z), x, y, z = 2·texel/255 − 1, s = normal scale.
fn mapped_normal(texel: [u8; 3], scale: f32, w: f32) -> Vec3 {
    let t = texel.map(|c| 2.0 * c as f32 / 255.0 - 1.0);
    Vec3::new(t[0] * scale, t[1] * scale * w, t[2]).normalize()
}

/// Normal maps against the closed form of one directional light (E = 2, arriving along −d)
/// with one bounce into a black sky: an OBJ Lambert quad with `norm` (MikkTSpace tangents)
/// shows ρ/π·E·(n·l) per pixel; a glTF metal/rough quad shows the CPU twin's f·cos·E for
/// the mapped normal, with its TANGENT given (w = +1) and generated by MikkTSpace alike, and
/// with w = −1 the mirror image of the tilt.
#[test]
fn normal_maps_tilt_the_shading_normal_by_the_closed_form() {
    let dir = tempfile::tempdir().unwrap();
    let texel = [191u8, 64, 230];
    write_png(dir.path(), "n.png", 2, 2, &[[texel[0], texel[1], texel[2], 255]; 4]);
    let d = Vec3::new(-0.3, -0.2, -1.0).normalize();
    let l = -d;
    let light =
        format!("[[light]]\ntype = \"directional\"\ndirection = [{}, {}, {}]\nirradiance = [2, 2, 2]\n", d.x, d.y, d.z);
    let n = 16u32;
    let camera = Vec3::new(0.0, 0.0, 2.0);
    let point_of = |x: u32, y: u32| {
        Vec3::new(2.0 * (x as f32 + 0.5) / n as f32 - 1.0, 1.0 - 2.0 * (y as f32 + 0.5) / n as f32, 0.0)
    };
    let check = |image: &neelab::output::Image, expected: &dyn Fn(Vec3) -> Vec3, what: &str, tolerance: f32| {
        for y in 0..n {
            for x in 0..n {
                let e = expected(point_of(x, y));
                let p = image.pixels[(y * n + x) as usize];
                for c in 0..3 {
                    assert!(close(p[c], e[c], tolerance), "{what}: pixel ({x}, {y}) {p:?} vs {e}");
                }
            }
        }
    };
    // OBJ, Lambert, `norm` with -bm 0.5 and 1.
    for bm in [1.0f32, 0.5] {
        let obj = "mtllib q.mtl\nv -1 1 0\nv 1 1 0\nv 1 -1 0\nv -1 -1 0\nvt 0 1\nvt 1 1\nvt 1 0\nvt 0 0\nvn 0 0 1\nusemtl tex\nf 1/1/1 4/4/1 3/3/1 2/2/1\n";
        write(dir.path(), "q.obj", obj);
        write(dir.path(), "q.mtl", &format!("newmtl tex\nKd 0.6 0.6 0.6\nnorm -bm {bm} n.png\n"));
        let toml = write(
            dir.path(),
            "q.toml",
            &format!(
                "[camera]\nfrom = [0, 0, 2]\nto = [0, 0, 0]\nvfov = {}\n[[mesh]]\npath = \"q.obj\"\n{light}",
                2.0 * 0.5f64.atan().to_degrees()
            ),
        );
        let scene = Scene::load(&toml).unwrap();
        assert!(scene.meshes[0].tangents.is_some() && ShaderFeatures::of(&scene).normal_maps);
        let (image, _) = render(&scene, settings(n, 2, 1, Integrator::Mis));
        let ns = mapped_normal(texel, bm, 1.0);
        let value = 0.6 / std::f32::consts::PI * 2.0 * ns.dot(l).max(0.0);
        check(&image, &|_| Vec3::splat(value), &format!("OBJ norm -bm {bm}"), 2e-3);
    }
    // glTF, metal/rough, given and generated tangents.
    let expected = |w: f32| {
        let ns = mapped_normal(texel, 1.0, w);
        move |p: Vec3| {
            let bsdf = Bsdf::MetalRough {
                base_color: Vec3::new(0.9, 0.6, 0.3),
                metallic: 0.3,
                alpha: 0.36,
                transmission: 0.0,
                eta: 1.5,
            };
            let frame = neelab::sampling::frame::Frame::from_normal(ns);
            let wo = (camera - p).normalize();
            bsdf.eval(frame.to_local(wo), frame.to_local(l)) * 2.0
        }
    };
    let material = json!({"pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.6, 0.3, 1], "metallicFactor": 0.3, "roughnessFactor": 0.6},
                          "normalTexture": {"index": 0}});
    let extra = json!({"textures": [{"source": 0}], "images": [{"uri": "n.png"}]});
    for (tangent, w, what) in [
        (Some([1.0, 0.0, 0.0, 1.0]), 1.0, "TANGENT w = +1"),
        (None, 1.0, "MikkTSpace"),
        (Some([1.0, 0.0, 0.0, -1.0]), -1.0, "TANGENT w = −1"),
    ] {
        let scene = Scene::load(&quad_scene(dir.path(), material.clone(), extra.clone(), tangent, &light)).unwrap();
        let (image, _) = render(&scene, settings(n, 4, 1, Integrator::Mis));
        // The pixel's jitter moves wo by up to 2° around the centre's: 1 % covers it.
        check(&image, &expected(w), what, 1e-2);
    }
}

/// The test: a quad light of 4 × 4 cells (two triangles each) whose emissive texture
/// is a checkerboard (NEAREST, one texel per cell) lights a floor. Under `power` selection the
/// black cells' triangles have power 0 and get no NEE samples at all, the white ones their
/// power's share; and the image matches, per 8×8 block, the same quad made of geometry —
/// the white cells untextured emitters of the same radiance, the black cells not emitting.
#[test]
fn a_checkerboard_emitter_is_sampled_only_where_it_emits() {
    let dir = tempfile::tempdir().unwrap();
    // Row-major checkerboard of 4 × 4 texels: white where (i + j) is even.
    let white = |i: usize, j: usize| (i + j).is_multiple_of(2);
    let texels: Vec<[u8; 4]> = (0..16).map(|k| if white(k % 4, k / 4) { [255; 4] } else { [0, 0, 0, 255] }).collect();
    write_png(dir.path(), "checker.png", 4, 4, &texels);
    // The light: x, z ∈ [−0.5, 0.5] at y = 1.5 facing down; u along +x, v along +z.
    let cell = |obj: &mut ObjWriter, i: usize, j: usize| {
        let (x0, z0) = (-0.5 + 0.25 * i as f64, -0.5 + 0.25 * j as f64);
        let p = [[x0, 1.5, z0], [x0 + 0.25, 1.5, z0], [x0 + 0.25, 1.5, z0 + 0.25], [x0, 1.5, z0 + 0.25]];
        obj.quad(p, [0.0, -1.0, 0.0]);
    };
    let mut floor = ObjWriter::default();
    floor.object("floor", "grey");
    floor.quad([[-2.0, 0.0, -2.0], [2.0, 0.0, -2.0], [2.0, 0.0, 2.0], [-2.0, 0.0, 2.0]], [0.0, 1.0, 0.0]);
    write(dir.path(), "floor.obj", &floor.finish("", "floor.mtl"));
    write(dir.path(), "floor.mtl", "newmtl grey\nKd 0.7 0.7 0.7\n");
    // Geometry version: white cells emit 5, black cells are black and do not emit.
    let mut geo = ObjWriter::default();
    for j in 0..4 {
        for i in 0..4 {
            geo.object(&format!("c{i}{j}"), if white(i, j) { "lamp" } else { "dark" });
            cell(&mut geo, i, j);
        }
    }
    write(dir.path(), "geo.obj", &geo.finish("", "geo.mtl"));
    write(dir.path(), "geo.mtl", "newmtl lamp\nKd 0 0 0\nKe 5 5 5\nnewmtl dark\nKd 0 0 0\n");
    // Texture version: the same 16 cells (32 triangles) as one glTF emitter of strength 5 ×
    // the checker, NEAREST (what a checkerboard means), v down the texture = +z here.
    let (mut positions, mut uvs, mut indices) = (Vec::<f32>::new(), Vec::<f32>::new(), Vec::<u16>::new());
    for j in 0..4 {
        for i in 0..4 {
            let (x0, z0) = (-0.5 + 0.25 * i as f32, -0.5 + 0.25 * j as f32);
            let base = (positions.len() / 3) as u16;
            for (dx, dz) in [(0.0, 0.0), (0.25, 0.0), (0.25, 0.25), (0.0, 0.25)] {
                positions.extend([x0 + dx, 1.5, z0 + dz]);
                uvs.extend([0.25 * i as f32 + dx, 0.25 * j as f32 + dz]);
            }
            // Counter-clockwise seen from below (front facing −y).
            indices.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
        }
    }
    let mut bin: Vec<u8> = positions.iter().flat_map(|f| f.to_le_bytes()).collect();
    bin.extend(uvs.iter().flat_map(|f| f.to_le_bytes()));
    bin.extend(indices.iter().flat_map(|i| i.to_le_bytes()));
    std::fs::write(dir.path().join("tex.bin"), &bin).unwrap();
    let (np, nu) = (positions.len() * 4, uvs.len() * 4);
    let gltf = json!({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "extensionsUsed": ["KHR_materials_emissive_strength"],
        "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1], "metallicFactor": 0},
                       "emissiveFactor": [1, 1, 1], "emissiveTexture": {"index": 0},
                       "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 5}}}],
        "textures": [{"source": 0, "sampler": 0}], "images": [{"uri": "checker.png"}],
        "samplers": [{"magFilter": 9728, "minFilter": 9728}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": positions.len() / 3, "type": "VEC3", "min": [-0.5, 1.5, -0.5], "max": [0.5, 1.5, 0.5]},
            {"bufferView": 1, "componentType": 5126, "count": uvs.len() / 2, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5123, "count": indices.len(), "type": "SCALAR"}],
        "bufferViews": [{"buffer": 0, "byteLength": np}, {"buffer": 0, "byteOffset": np, "byteLength": nu},
                        {"buffer": 0, "byteOffset": np + nu, "byteLength": indices.len() * 2}],
        "buffers": [{"byteLength": bin.len(), "uri": "tex.bin"}]
    });
    write(dir.path(), "tex.gltf", &gltf.to_string());
    let toml = |light: &str| {
        write(
            dir.path(),
            &format!("{light}.toml"),
            &format!("[camera]\nfrom = [0, 3, 3]\nto = [0, 0, 0]\nvfov = 50\n[[mesh]]\npath = \"floor.obj\"\n[[mesh]]\npath = \"{light}\"\n"),
        )
    };
    let textured = Scene::load(&toml("tex.gltf")).unwrap();
    let geometry = Scene::load(&toml("geo.obj")).unwrap();
    assert!(ShaderFeatures::of(&textured).emissive_textures);
    // Light powers: the CPU integration over each triangle's footprint.
    let lights = LightList::build(&textured);
    assert_eq!(lights.lights.len(), 32, "every triangle of the emissive material is a light");
    let powers = lights.powers.clone();
    let (zero, positive): (Vec<_>, Vec<_>) = (0..32).partition(|&i| powers[i] == 0.0);
    assert_eq!((zero.len(), positive.len()), (16, 16), "{powers:?}");
    let expected_power = 5.0 * 0.25 * 0.25 / 2.0 * std::f64::consts::PI;
    assert!(positive.iter().all(|&i| (powers[i] - expected_power).abs() < 1e-6 * expected_power), "{powers:?}");

    let device = device();
    let s = RenderSettings { light_stats: true, ..settings(32, 64, 1, Integrator::Mis) };
    let mut r = Renderer::new(&device, &textured, s.clone(), ShaderSources::default()).unwrap();
    while !r.is_complete() {
        r.render_pass().unwrap();
    }
    let stats = r.light_stats().unwrap();
    let tex_image = render_with_variance(&textured, RenderSettings { seed: 1, ..s.clone() });
    for &i in &zero {
        assert_eq!(stats[i].selections, 0, "black light {i} was sampled");
    }
    let white_selections: u32 = positive.iter().map(|&i| stats[i].selections).sum();
    assert!(white_selections > 1000);
    let geo_image = render_with_variance(&geometry, RenderSettings { seed: 2, ..s });
    let t = block_z_test(&tex_image.estimate(), &geo_image.estimate(), 8, 0.01);
    assert!(t.passed(), "textured vs geometric checkerboard: max |z| {:.2} ≥ {:.2}", t.max_abs_z(), t.threshold);
    assert!(tex_image.mean.mean().iter().all(|m| *m > 0.01), "the floor is lit");
}

/// An emissive texture that varies inside each triangle (a 4 × 4 bilinear texture on a quad
/// light of two triangles): NEE evaluates it at its sampled points, so `nee` (NEE alone) and
/// `bsdf` (emission found by BSDF rays alone) agree per block on the floor it lights, and
/// `mis` with them. A sampler that read the texel at the triangle's centroid, or none, fails.
#[test]
fn nee_evaluates_emissive_textures_where_it_samples() {
    let dir = tempfile::tempdir().unwrap();
    let texels: Vec<[u8; 4]> =
        (0..16u32).map(|k| [(k * 16) as u8, (255 - k * 16) as u8, if k % 3 == 0 { 255 } else { 20 }, 255]).collect();
    write_png(dir.path(), "glow.png", 4, 4, &texels);
    let mut floor = ObjWriter::default();
    floor.object("floor", "grey");
    floor.quad([[-2.0, 0.0, -2.0], [2.0, 0.0, -2.0], [2.0, 0.0, 2.0], [-2.0, 0.0, 2.0]], [0.0, 1.0, 0.0]);
    write(dir.path(), "floor.obj", &floor.finish("", "floor.mtl"));
    write(dir.path(), "floor.mtl", "newmtl grey\nKd 0.7 0.7 0.7\n");
    // The light: a 1.6 × 1.6 quad at y = 0.6 facing down, uv over its whole extent.
    let obj = "mtllib l.mtl\nv -0.8 0.6 -0.8\nv 0.8 0.6 -0.8\nv 0.8 0.6 0.8\nv -0.8 0.6 0.8\nvt 0 1\nvt 1 1\nvt 1 0\nvt 0 0\nusemtl glow\nf 1/1 2/2 3/3 4/4\n";
    write(dir.path(), "l.obj", obj);
    write(dir.path(), "l.mtl", "newmtl glow\nKd 0 0 0\nKe 4 4 4\nmap_Ke glow.png\n");
    let toml = write(
        dir.path(),
        "s.toml",
        "[camera]\nfrom = [0, 2.5, 2.5]\nto = [0, 0, 0]\nvfov = 55\n[[mesh]]\npath = \"floor.obj\"\n[[mesh]]\npath = \"l.obj\"\n",
    );
    let scene = Scene::load(&toml).unwrap();
    assert_eq!(LightList::build(&scene).lights.len(), 2);
    let s = |integrator, spp, seed| RenderSettings { seed, ..settings(32, spp, 1, integrator) };
    let bsdf = render_with_variance(&scene, s(Integrator::Bsdf, 1024, 1));
    for integrator in [Integrator::Nee, Integrator::Mis] {
        let other = render_with_variance(&scene, s(integrator, 256, 2));
        let t = block_z_test(&bsdf.estimate(), &other.estimate(), 8, 0.01);
        assert!(t.passed(), "{} vs bsdf: max |z| {:.2} ≥ {:.2}", integrator.name(), t.max_abs_z(), t.threshold);
    }
}

/// Ray-cone LOD: a 256² one-texel checkerboard (`map_Kd`) filling a 16² image in a white
/// furnace. Seen (almost) whole, a pixel's cone covers 14 texels: LOD 3.85, whose mips are uniform grey, so
/// every sample is the same (no variance) and the mean is the mip's grey. Zoomed in 64×, a
/// pixel covers ¼ texel: LOD 0, bilinear, and the image keeps the checker's contrast.
#[test]
fn ray_cones_pick_coarse_mips_far_away_and_texels_close_up() {
    let dir = tempfile::tempdir().unwrap();
    let texels: Vec<[u8; 4]> =
        (0..256 * 256).map(|k| if (k % 256 + k / 256) % 2 == 0 { [255; 4] } else { [0, 0, 0, 255] }).collect();
    write_png(dir.path(), "fine.png", 256, 256, &texels);
    let obj = "mtllib q.mtl\nv -1 1 0\nv 1 1 0\nv 1 -1 0\nv -1 -1 0\nvt 0 1\nvt 1 1\nvt 1 0\nvt 0 0\nusemtl tex\nf 1/1 4/4 3/3 2/2\n";
    write(dir.path(), "q.obj", obj);
    write(dir.path(), "q.mtl", "newmtl tex\nKd 1 1 1\nmap_Kd fine.png\n");
    let scene_at = |vfov: f64| {
        let toml = write(
            dir.path(),
            "q.toml",
            &format!("[camera]\nfrom = [0.003, 0.005, 2]\nto = [0.003, 0.005, 0]\nvfov = {vfov}\n[[mesh]]\npath = \"q.obj\"\n[environment]\ncolor = [1, 1, 1]\n"),
        );
        Scene::load(&toml).unwrap()
    };
    let s = RenderSettings { rr_start_bounce: 100, ..settings(16, 16, 1, Integrator::Bsdf) };
    // 90 % of the quad in view (the camera is off-centre by a few thousandths: no pixel may
    // see past its edge): 14.4 texels per pixel, LOD 3.85.
    let far = render_with_variance(&scene_at(2.0 * (0.5f64 * 0.9).atan().to_degrees()), s.clone());
    let grey = srgb_to_linear(188.0 / 255.0); // the box filter's mean of black and white, in sRGB 8-bit
    for (m, v) in far.mean.pixels.iter().zip(&far.variance.pixels) {
        assert!((m[0] - grey).abs() < 2e-3, "far: pixel {m:?}, mip grey {grey}");
        assert!(v[0] < 1e-6, "far: per-sample variance {} (LOD 0 would give 0.25)", v[0]);
    }
    // 64× closer in angle: 16 pixels span 4 texels.
    let near = render_with_variance(&scene_at(2.0 * (0.5f64 / 64.0).atan().to_degrees()), s);
    // Bilinear magnification of level 0: the checker's full contrast (a coarser level would be
    // uniform grey), 3/8 texel around each texel centre within ⅛ of black or white.
    let (lo, hi) = near.mean.pixels.iter().fold((1f32, 0f32), |(lo, hi), p| (lo.min(p[0]), hi.max(p[0])));
    assert!(lo < 0.25 && hi > 0.75, "near: pixels span only [{lo}, {hi}]");
}

/// Embedded images (a data URI, a GLB buffer view) load like external files; a missing
/// texture, a corrupt one and one whose header claims 100000² texels are errors that name the
/// file and the material, before anything is rendered.
#[test]
fn embedded_images_load_and_bad_textures_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let texels = distinct_texels();
    write_png(dir.path(), "t.png", 4, 4, &texels);
    let png = std::fs::read(dir.path().join("t.png")).unwrap();
    let material = json!({"name": "glow", "emissiveFactor": [1, 1, 1], "emissiveTexture": {"index": 0}});
    let data_uri = {
        // Standard base64 of the PNG.
        const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        let mut out = String::new();
        for c in png.chunks(3) {
            let n = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
            for k in 0..4 {
                out.push(if k <= c.len() { A[(n >> (18 - 6 * k) & 63) as usize] as char } else { '=' });
            }
        }
        format!("data:image/png;base64,{out}")
    };
    let toml = quad_scene(
        dir.path(),
        material.clone(),
        json!({"textures": [{"source": 0}], "images": [{"uri": data_uri}]}),
        None,
        "",
    );
    let scene = Scene::load(&toml).unwrap();
    assert_eq!(scene.textures[0].levels[0].texels, texels, "data URI");
    // GLB: the quad's own buffer, then the PNG in a buffer view of the BIN chunk.
    let gltf: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("quad.gltf")).unwrap()).unwrap();
    let mut bin = std::fs::read(dir.path().join("quad.bin")).unwrap();
    bin.resize(bin.len().next_multiple_of(4), 0);
    let offset = bin.len();
    bin.extend(&png);
    let mut glb_json = gltf.clone();
    glb_json["buffers"] = json!([{"byteLength": bin.len()}]);
    glb_json["bufferViews"]
        .as_array_mut()
        .unwrap()
        .push(json!({"buffer": 0, "byteOffset": offset, "byteLength": png.len()}));
    let view = glb_json["bufferViews"].as_array().unwrap().len() - 1;
    glb_json["images"] = json!([{"bufferView": view, "mimeType": "image/png"}]);
    std::fs::write(dir.path().join("quad.glb"), glb(&glb_json, &bin)).unwrap();
    let scene = Scene::load(&dir.path().join("quad.glb")).unwrap();
    assert_eq!(scene.textures[0].levels[0].texels, texels, "GLB buffer view");
    let (image, _) = render(&scene, settings(4, 1, 0, Integrator::Mis));
    assert!(image.pixels.iter().all(|p| p.iter().any(|c| *c > 0.0)));

    // Bad textures, glTF and OBJ.
    std::fs::write(dir.path().join("corrupt.png"), &png[..png.len() / 2]).unwrap();
    let mut huge = png.clone();
    huge[16..20].copy_from_slice(&100_000u32.to_be_bytes());
    huge[20..24].copy_from_slice(&100_000u32.to_be_bytes());
    std::fs::write(dir.path().join("huge.png"), &huge).unwrap();
    for (file, says) in [("missing.png", "cannot read"), ("corrupt.png", "cannot decode"), ("huge.png", "")] {
        let toml = quad_scene(
            dir.path(),
            material.clone(),
            json!({"textures": [{"source": 0}], "images": [{"uri": file}]}),
            None,
            "",
        );
        let e = Scene::load(&toml).unwrap_err().to_string();
        assert!(e.contains(file) && e.contains("glow") && e.contains(says), "glTF {file}: {e}");
        write(dir.path(), "q.obj", "mtllib q.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nusemtl m\nf 1/1 2/1 3/1\n");
        write(dir.path(), "q.mtl", &format!("newmtl m\nmap_Kd {file}\n"));
        let e = Scene::load(&dir.path().join("q.obj")).unwrap_err().to_string();
        assert!(e.contains(file) && e.contains("'m'") && e.contains("q.mtl") && e.contains(says), "OBJ {file}: {e}");
    }
}

/// ReSTIR shades its reservoirs with the textured BSDF of their own surface (stored at the
/// initial pass): on a floor with a base-colour texture, unbiased ReSTIR without reuse
/// (resampled candidates only, so pixels stay independent) agrees with `mis` + `power` per
/// block; a reservoir that shaded with the material's untextured factor would not.
#[test]
fn restir_shades_with_the_textured_surface() {
    use neelab::lights::LightSamplerKind;
    use neelab::render::RestirSettings;
    let dir = tempfile::tempdir().unwrap();
    let texels: Vec<[u8; 4]> =
        (0..64u32).map(|k| if (k % 8 + k / 8) % 2 == 0 { [240, 200, 40, 255] } else { [20, 40, 230, 255] }).collect();
    write_png(dir.path(), "floor.png", 8, 8, &texels);
    let obj = "mtllib f.mtl\nv -2 0 -2\nv 2 0 -2\nv 2 0 2\nv -2 0 2\nvt 0 1\nvt 1 1\nvt 1 0\nvt 0 0\nusemtl floor\nf 1/1 4/4 3/3 2/2\n\
               v -0.3 1.2 -0.3\nv 0.3 1.2 -0.3\nv 0.3 1.2 0.3\nv -0.3 1.2 0.3\nusemtl lamp\nf 5 6 7 8\n";
    write(dir.path(), "f.obj", obj);
    // Kd 1: the albedo is the texture's alone (an untextured shading would see white).
    write(dir.path(), "f.mtl", "newmtl floor\nKd 1 1 1\nmap_Kd floor.png\nnewmtl lamp\nKd 0 0 0\nKe 8 8 8\n");
    let toml = write(
        dir.path(),
        "s.toml",
        "[camera]\nfrom = [0, 2, 3]\nto = [0, 0, 0]\nvfov = 60\n[[mesh]]\npath = \"f.obj\"\n",
    );
    let scene = Scene::load(&toml).unwrap();
    let s = |light_sampler, spp, seed| RenderSettings {
        light_sampler,
        restir: RestirSettings { neighbours: 0, history: 0, ..RestirSettings::default() },
        seed,
        ..settings(32, spp, 1, Integrator::Mis)
    };
    let mis = render_with_variance(&scene, s(LightSamplerKind::Power, 64, 1));
    let restir = render_with_variance(&scene, s(LightSamplerKind::Restir, 64, 2));
    let t = block_z_test(&restir.estimate(), &mis.estimate(), 8, 0.01);
    assert!(t.passed(), "restir vs mis: max |z| {:.2} ≥ {:.2}", t.max_abs_z(), t.threshold);
}

/// Light power of textured emitters against a brute-force integral (the emission at LOD 0 on
/// a 512 × 512 barycentric grid per triangle): on small footprints (≤ 16 texels along the
/// longest side: level 0, two points per texel) within 1 %, on large ones (read on a coarser
/// mip) within 3 %, a texture repeated 25 times over a triangle (its 1 × 1 level: the
/// texture's mean) within 2 %. (The cost bound is `tests/hostile_textures.rs`'s: panels of
/// thousands of triangles load within its time limit.)
#[test]
fn textured_emitter_power_matches_a_brute_force_integral() {
    let dir = tempfile::tempdir().unwrap();
    // A smooth-ish but varied texture: sRGB ramps and stripes.
    let texel =
        |i: u32, j: u32| [((i * 37 + j * 11) % 256) as u8, ((i * 5) % 256) as u8, ((j * 9 + 40) % 256) as u8, 255];
    for (size, uv_scale, tolerance) in
        [(8u32, 1.0f64, 0.01), (16, 0.7, 0.01), (16, 1.0, 0.03), (256, 1.0, 0.03), (4, 25.0, 0.02)]
    {
        let texels: Vec<[u8; 4]> = (0..size * size).map(|k| texel(k % size, k / size)).collect();
        write_png(dir.path(), "e.png", size, size, &texels);
        // Two triangles of other shapes: a quad split on its diagonal and a sliver.
        let s = uv_scale;
        let obj = format!(
            "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 3 0.2 0\nv 2.1 1 0\n\
             vt 0 0\nvt {s} 0\nvt {s} {s}\nvt 0 {s}\nvt 0.1 0.05\nvt {} 0.3\nvt 0.2 {}\nusemtl e\nf 1/1 2/2 3/3 4/4\nf 5/5 6/6 7/7\n",
            0.9 * s,
            0.8 * s
        );
        write(dir.path(), "t.obj", &obj);
        write(dir.path(), "m.mtl", "newmtl e\nKd 0 0 0\nKe 1 1 1\nmap_Ke e.png\n");
        let scene = Scene::load(&dir.path().join("t.obj")).unwrap();
        let lights = LightList::build(&scene);
        let texture = &scene.textures[0];
        let mesh = &scene.meshes[0];
        let uvs = mesh.uvs.as_ref().unwrap();
        for (t, tri) in mesh.indices.iter().enumerate() {
            let uv = tri.map(|i| uvs[i as usize]);
            let exact = neelab::lights::mean_over_triangle(uv, 512, |p| texture.eval_level0(p).truncate());
            let neelab::lights::Light::Triangle { area, .. } = lights.lights[t] else { unreachable!() };
            let power = lights.powers[t];
            let mean = power / (area as f64 * std::f64::consts::PI);
            let lum = neelab::lights::luminance_f64(exact);
            assert!(
                (mean / lum - 1.0).abs() < tolerance,
                "{size}² texture ×{uv_scale}, triangle {t}: power mean {mean} vs brute force {lum} ({:+.2e})",
                mean / lum - 1.0
            );
        }
    }
}
