//! The GLSL sampling library run on the device (through the twin-test raygen entry point)
//! against its CPU twins, which the unit tests check against their pdfs by chi-square.
mod common;

use common::*;
use glam::Vec3;
use neelab::lights::{Light, LightList, LightSamplerKind, LightSelection, ShadingContext};
use neelab::render::{RenderSettings, Renderer, TriangleSampling};
use neelab::sampling::mis::MisHeuristic;
use neelab::sampling::rng::Rng;
use neelab::sampling::spherical_triangle::{sample_spherical_triangle, spherical_triangle_solid_angle};
use neelab::sampling::warp::{pdf_cosine_hemisphere_solid_angle, sample_cosine_hemisphere, sample_triangle_area};
use neelab::scene::{bvh::TriangleBvh, EnvironmentMap, Scene};
use neelab::shaders::ShaderSources;
use std::path::Path;

const COUNT: u32 = 4096;
const SEED: u32 = 17;
const TWIN_POINT: Vec3 = Vec3::new(0.1, 0.2, 0.3);

fn twin_wo() -> Vec3 {
    Vec3::new(0.4, -0.2, 0.8) / 0.84f32.sqrt()
}

/// The random numbers launch i of the twin raygen uses.
fn inputs(i: u32) -> ([f32; 2], f32) {
    let mut rng = Rng::new(i, 0, SEED);
    let u = rng.next_2d();
    (u, rng.next_f32())
}

/// Equal up to a relative tolerance, plus 1e-6 absolute for values that come out of
/// cancellation (cos θ near the horizon, pdfs near 0): GPU and CPU transcendentals differ by ulps.
fn close(a: f32, b: f32, rel: f32) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()) + 1e-6
}

fn vclose(a: Vec3, b: Vec3, tol: f32) -> bool {
    (a - b).abs().max_element() <= tol
}

/// Two emissive triangles, three point lights, an OBJ glass triangle, glTF metal/rough and
/// transmissive metal/rough triangles, and an environment map.
fn twin_scene(dir: &Path) -> Scene {
    let mut obj = neelab::scene::ObjWriter::default();
    obj.object("light_a", "lamp_a");
    obj.triangle([[-1.0, 2.0, -1.0], [1.0, 2.2, -1.0], [0.2, 2.0, 1.0]]);
    obj.object("light_b", "lamp_b");
    obj.triangle([[2.0, 0.0, 0.0], [2.0, 0.5, 0.0], [2.0, 0.0, 0.5]]);
    obj.object("glass", "glass");
    obj.triangle([[-3.0, 0.0, 0.0], [-3.0, 0.5, 0.0], [-3.0, 0.0, 0.5]]);
    write(dir, "lights.obj", &obj.finish("", "lights.mtl"));
    write(
        dir,
        "lights.mtl",
        "newmtl lamp_a\nKd 0 0 0\nKe 5 4 3\nnewmtl lamp_b\nKd 0 0 0\nKe 50 50 50\n\
         newmtl glass\nKs 0.9 0.8 0.7\nTf 0.5 0.6 0.7\nNi 1.7\nillum 7\n",
    );
    let quad = r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0,1]}],
      "nodes":[{"mesh":0,"translation":[0,-3,0]},{"mesh":1,"translation":[0,-5,0]}],
      "materials":[{"pbrMetallicRoughness":{"baseColorFactor":[0.9,0.6,0.3,1],"metallicFactor":0.3,"roughnessFactor":0.6,
          "baseColorTexture":{"index":0}}},
        {"pbrMetallicRoughness":{"baseColorFactor":[0.8,0.9,0.5,1],"metallicFactor":0.2,"roughnessFactor":0.4,
          "metallicRoughnessTexture":{"index":1}},
         "extensions":{"KHR_materials_transmission":{"transmissionFactor":0.6},"KHR_materials_ior":{"ior":1.4}}}],
      "textures":[{"source":0},{"source":1,"sampler":0}],"images":[{"uri":"srgb.png"},{"uri":"data.png"}],
      "samplers":[{"magFilter":9728,"minFilter":9728,"wrapS":33648,"wrapT":33071}],
      "extensionsUsed":["KHR_materials_transmission","KHR_materials_ior"],
      "meshes":[{"primitives":[{"attributes":{"POSITION":0},"material":0}]},{"primitives":[{"attributes":{"POSITION":0},"material":1}]}],
      "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,0,1]}],
      "bufferViews":[{"buffer":0,"byteLength":36}],
      "buffers":[{"byteLength":36,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAAAAAAIA/"}]}"#;
    // A 5 × 3 sRGB texture (bilinear, repeat) and a 3 × 4 linear one (nearest; mirrored
    // repeat in u, clamp in v): the texture twin's inputs.
    let texels = |w: u32, h: u32, seed: u32| -> Vec<u8> {
        (0..w * h * 4).map(|k| (neelab::sampling::rng::pcg_hash(k ^ seed) >> 24) as u8).collect()
    };
    image::RgbaImage::from_raw(5, 3, texels(5, 3, 7)).unwrap().save(dir.join("srgb.png")).unwrap();
    image::RgbaImage::from_raw(3, 4, texels(3, 4, 9)).unwrap().save(dir.join("data.png")).unwrap();
    write(dir, "metal.gltf", quad);
    exr::prelude::write_rgb_file(dir.join("env.exr"), 16, 8, |i, j| {
        let v = if (i, j) == (5, 2) {
            100.0
        } else if i == 9 {
            0.0
        } else {
            0.1 + (i * j) as f32 * 0.05
        };
        (v, v * 0.5, 1.0)
    })
    .unwrap();
    let toml = write(
        dir,
        "twins.toml",
        "[[mesh]]\npath = \"lights.obj\"\n[[mesh]]\npath = \"metal.gltf\"\n\
         [[light]]\ntype = \"point\"\nposition = [0, 1, 0]\nintensity = [1, 1, 1]\n\
         [[light]]\ntype = \"point\"\nposition = [0, 1, 1]\nintensity = [20, 2, 2]\n\
         [[light]]\ntype = \"point\"\nposition = [1, 1, 0]\nintensity = [0.01, 0.01, 0.01]\n\
         [environment]\npath = \"env.exr\"\nscale = 3\n",
    );
    Scene::load(&toml).unwrap()
}

struct Fixture {
    scene: Scene,
    lights: LightList,
    renderer: Renderer,
    device: std::sync::Arc<neelab::vk::Device>,
}

fn fixture(dir: &Path) -> Fixture {
    let scene = twin_scene(dir);
    let lights = LightList::build(&scene);
    let device = device();
    let settings = RenderSettings { seed: SEED, ..RenderSettings::default() };
    let renderer = Renderer::new(&device, &scene, settings, ShaderSources::default()).unwrap();
    Fixture { scene, lights, renderer, device }
}

impl Drop for Fixture {
    fn drop(&mut self) {
        assert_eq!(self.device.validation_error_count(), 0, "validation messages");
    }
}

fn triangle(lights: &LightList, k: usize) -> (Vec3, Vec3, Vec3) {
    match lights.lights[k] {
        Light::Triangle { v0, v1, v2, .. } => (v0, v1, v2),
        ref other => panic!("light {k} is {other:?}"),
    }
}

#[test]
fn warps_match_their_cpu_twins() {
    let dir = tempfile::tempdir().unwrap();
    let mut f = fixture(dir.path());
    let out = f.renderer.run_shader_twin("COSINE", 0, COUNT).unwrap();
    for (i, o) in out.iter().enumerate() {
        let (u, _) = inputs(i as u32);
        let (w, pdf) = sample_cosine_hemisphere(u);
        assert!(
            vclose(Vec3::new(o[0], o[1], o[2]), w, 1e-5) && close(o[3], pdf, 1e-5),
            "cosine {i}: {o:?} vs {w} {pdf}"
        );
        assert!(close(o[4], pdf_cosine_hemisphere_solid_angle(w), 1e-5));
    }
    let (v0, v1, v2) = triangle(&f.lights, 0);
    let out = f.renderer.run_shader_twin("TRIANGLE_AREA", 0, COUNT).unwrap();
    for (i, o) in out.iter().enumerate() {
        let (y, b, pdf) = sample_triangle_area(inputs(i as u32).0, v0, v1, v2);
        assert!(vclose(Vec3::new(o[0], o[1], o[2]), y, 1e-5) && close(o[3], pdf, 1e-5), "triangle {i}");
        assert!((o[4] - b[0]).abs() < 1e-6 && (o[5] - b[1]).abs() < 1e-6 && close(o[6], pdf, 1e-6));
    }
    let out = f.renderer.run_shader_twin("SPHERICAL_TRIANGLE", 0, COUNT).unwrap();
    let omega = spherical_triangle_solid_angle(TWIN_POINT, v0, v1, v2);
    for (i, o) in out.iter().enumerate() {
        let (w, pdf) = sample_spherical_triangle(inputs(i as u32).0, TWIN_POINT, v0, v1, v2).unwrap();
        assert_eq!(o[4], 1.0, "GPU sampler failed at {i}");
        // Arvo's construction is ill-conditioned in f32 where the chosen sub-triangle is tiny
        // (u0 → 0): against an f64 evaluation both twins are off by up to ~2e-4 there.
        assert!(vclose(Vec3::new(o[0], o[1], o[2]), w, 5e-4), "spherical {i}: {o:?} vs {w}");
        assert!(close(o[3], pdf, 1e-4) && close(o[5], omega, 1e-4), "spherical pdf {i}");
    }
}

/// The device's samples themselves, not just their agreement with the twin: a chi-square test
/// of GPU spherical-triangle and environment samples against the pdfs.
#[test]
fn device_samples_pass_chi_square() {
    use neelab::sampling::chi2::chi2_test_sphere;
    let dir = tempfile::tempdir().unwrap();
    let mut f = fixture(dir.path());
    let n = 200_000;
    let (v0, v1, v2) = triangle(&f.lights, 0);
    let omega = spherical_triangle_solid_angle(TWIN_POINT, v0, v1, v2) as f64;
    let dirs: Vec<Vec3> = f
        .renderer
        .run_shader_twin("SPHERICAL_TRIANGLE", 0, n)
        .unwrap()
        .iter()
        .map(|o| Vec3::new(o[0], o[1], o[2]))
        .collect();
    let inside = |w: Vec3| {
        // Where the ray from TWIN_POINT along w meets the triangle's plane, inside the triangle.
        let n = (v1 - v0).cross(v2 - v0);
        let t = (v0 - TWIN_POINT).dot(n) / w.dot(n);
        let p = TWIN_POINT + w * t - v0;
        let (d00, d01, d11) = ((v1 - v0).dot(v1 - v0), (v1 - v0).dot(v2 - v0), (v2 - v0).dot(v2 - v0));
        let (d20, d21) = (p.dot(v1 - v0), p.dot(v2 - v0));
        let den = d00 * d11 - d01 * d01;
        let (b1, b2) = ((d11 * d20 - d01 * d21) / den, (d00 * d21 - d01 * d20) / den);
        t > 0.0 && b1 >= -1e-4 && b2 >= -1e-4 && b1 + b2 <= 1.0 + 1e-4
    };
    chi2_test_sphere(&dirs, |w| if inside(w) { 1.0 / omega } else { 0.0 }, 64, 128)
        .assert_passes("GPU spherical triangle");
    let env = f.lights.environment.clone().unwrap();
    let dirs: Vec<Vec3> =
        f.renderer.run_shader_twin("ENVIRONMENT", 0, n).unwrap().iter().map(|o| Vec3::new(o[0], o[1], o[2])).collect();
    // Directions on a texel edge may round into a black neighbour: the support is judged
    // within 1e-4 in (u, v).
    let support = |w: Vec3| {
        let (u, v) = EnvironmentMap::direction_to_uv(w);
        [(0.0, 0.0), (1e-4, 0.0), (-1e-4, 0.0), (0.0, 1e-4), (0.0, -1e-4)]
            .iter()
            .map(|(du, dv)| {
                env.pdf_solid_angle(neelab::lights::uv_to_direction((u + du).rem_euclid(1.0), (v + dv).clamp(0.0, 1.0)))
            })
            .fold(0.0f32, f32::max) as f64
    };
    chi2_test_sphere(
        &dirs,
        |w| if env.pdf_solid_angle(w) > 0.0 { env.pdf_solid_angle(w) as f64 } else { support(w).min(1e-30) },
        32,
        64,
    )
    .assert_passes("GPU environment");
}

/// Metal/rough, glass and transmissive metal/rough, each seen from the front and the back.
#[test]
fn bsdf_sampling_matches_its_cpu_twin() {
    use neelab::materials::MaterialKind;
    let dir = tempfile::tempdir().unwrap();
    let mut f = fixture(dir.path());
    let materials: Vec<usize> = (0..f.scene.materials.len())
        .filter(|&k| matches!(f.scene.materials[k].kind, MaterialKind::MetalRough | MaterialKind::Dielectric))
        .collect();
    assert_eq!(materials.len(), 3, "{:?}", f.scene.materials);
    assert!(f.scene.materials.iter().any(|m| m.transmission == 0.6 && m.ior == 1.4));
    for k in materials {
        for from_front in [true, false] {
            let what = format!("{} ({})", f.scene.materials[k].name, if from_front { "front" } else { "back" });
            let bsdf = f.scene.materials[k].bsdf(from_front);
            // The parameter: the material index, bit 31 set for the back side.
            let out = f.renderer.run_shader_twin("BSDF", k as u32 | (u32::from(!from_front) << 31), COUNT).unwrap();
            let (mut compared, mut transmitted) = (0, 0);
            for (i, o) in out.iter().enumerate() {
                let (u, u3) = inputs(i as u32);
                match bsdf.sample(twin_wo(), [u[0], u[1], u3]) {
                    Some(s) => {
                        assert!(vclose(Vec3::new(o[0], o[1], o[2]), s.wi, 2e-4), "{what} {i}: {o:?} vs {s:?}");
                        let pdf = if s.is_delta { s.pdf_solid_angle } else { bsdf.pdf_solid_angle(twin_wo(), s.wi) };
                        assert!(close(o[3], s.pdf_solid_angle, 1e-3) && close(o[7], pdf, 1e-3), "{what} pdf {i}");
                        assert!(
                            vclose(Vec3::new(o[4], o[5], o[6]), s.weight, 1e-3 * s.weight.max_element().max(1.0)),
                            "{what} weight {i}"
                        );
                        compared += 1;
                        transmitted += usize::from(s.wi.z < 0.0);
                    }
                    None => assert_eq!(o[3], -1.0, "{what}: CPU absorbed sample {i}, GPU did not: {o:?}"),
                }
            }
            assert!(compared > COUNT as usize * 9 / 10, "{what}");
            let transmissive = f.scene.materials[k].is_delta() || f.scene.materials[k].transmission > 0.0;
            assert_eq!(transmitted > 0, transmissive, "{what}: {transmitted} transmitted");
        }
    }
}

/// textureLod(…, 0) on the device against Texture::eval_level0 (what light power is
/// integrated with), for a bilinear sRGB texture (uploaded as linear half floats) and a
/// nearest linear one, over every wrap mode: within the device's filtering precision — 2^-8
/// of the texels' range for bilinear weights (8 fractional bits on lavapipe and most GPUs),
/// plus half-float rounding.
#[test]
fn texture_lookups_match_their_cpu_twin() {
    let dir = tempfile::tempdir().unwrap();
    let mut f = fixture(dir.path());
    assert_eq!(f.scene.textures.len(), 2);
    for (k, texture) in f.scene.textures.clone().iter().enumerate() {
        let out = f.renderer.run_shader_twin("TEXTURE", k as u32, COUNT).unwrap();
        for (i, o) in out.iter().enumerate() {
            let (u, _) = inputs(i as u32);
            let uv = glam::Vec2::new(3.0 * u[0] - 1.0, 3.0 * u[1] - 1.0);
            assert!((glam::Vec2::new(o[4], o[5]) - uv).length() < 1e-6);
            let cpu = texture.eval_level0(uv);
            let tolerance = if texture.sampler.nearest { 1e-3 } else { 1.0 / 256.0 + 1e-3 };
            for c in 0..4 {
                assert!((o[c] - cpu[c]).abs() <= tolerance, "texture {k}, sample {i} at {uv}: {o:?} vs {cpu}");
            }
        }
    }
}

#[test]
fn environment_sampling_matches_its_cpu_twin() {
    let dir = tempfile::tempdir().unwrap();
    let mut f = fixture(dir.path());
    let env = f.lights.environment.clone().unwrap();
    let (w, h) = (16.0f32, 8.0f32);
    let out = f.renderer.run_shader_twin("ENVIRONMENT", 0, COUNT).unwrap();
    for (i, o) in out.iter().enumerate() {
        let (d, pdf) = env.sample(inputs(i as u32).0).unwrap();
        let gd = Vec3::new(o[0], o[1], o[2]);
        assert!(vclose(gd, d, 2e-4), "env {i}: {gd} vs {d}");
        assert!(close(o[3], pdf, 1e-3) && close(o[4], env.pdf_solid_angle(d), 1e-3), "env pdf {i}: {o:?} vs {pdf}");
        // Radiance by texel lookup: exact unless the direction sits on a texel edge.
        let (uu, vv) = EnvironmentMap::direction_to_uv(d);
        let near_edge = |x: f32, n: f32| ((x * n) - (x * n).round()).abs() < 1e-3;
        if !near_edge(uu, w) && !near_edge(vv, h) {
            assert_eq!(o[5], env.radiance(d).x, "env radiance {i}");
        }
    }
}

/// Runs the LIGHT_SELECTION twin with light sampler `kind` and checks every draw against the
/// CPU's: the same light and pmf, and NEE's pmf bit-equal to the MIS side's on the device.
/// Returns how many walks of the tree turned another way than the CPU's.
fn check_light_selection(renderer: &mut Renderer, selection: &LightSelection, kind: LightSamplerKind) -> usize {
    let s = RenderSettings { light_sampler: kind, ..renderer.settings().clone() };
    renderer.set_settings(s).unwrap();
    let out = renderer.run_shader_twin("LIGHT_SELECTION", 0, COUNT).unwrap();
    let mut mismatched = 0;
    for (i, o) in out.iter().enumerate() {
        // The shading point and normal the routine draws, then its selection word.
        let mut rng = Rng::new(i as u32, 0, SEED);
        let (u, u3) = (rng.next_2d(), rng.next_f32());
        let position = TWIN_POINT + 4.0 * Vec3::new(u[0], u[1], u3) - 2.0;
        let normal = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5).normalize();
        let ctx = ShadingContext { position, normal };
        let x = rng.next_u32();
        let (k, pmf) = match selection.sample(kind, &ctx, x, || rng.next_u32()) {
            Some((k, pmf)) => (Some(k), pmf),
            None => (None, 0.0),
        };
        // The device's NO_LIGHT (a dead end of the tree) comes back as the float 2³², not as
        // an index.
        let device_light = (o[0] < u32::MAX as f32).then_some(o[0] as usize);
        // NEE's pmf and the MIS side's are the same number on the device, always.
        assert_eq!(o[1].to_bits(), o[2].to_bits(), "{kind:?} {i}: NEE pmf {} but MIS pmf {}", o[1], o[2]);
        if kind == LightSamplerKind::Tree {
            // GPU and CPU square roots may differ by an ulp, so a child probability can
            // round to the neighbouring tick and a walk can, very rarely, turn the other way.
            if device_light != k {
                mismatched += 1;
                continue;
            }
            assert!(close(o[1], pmf, 1e-5), "tree {i}: pmf {} on the device, {pmf} on the CPU", o[1]);
        } else {
            assert_eq!((device_light, o[1], o[2]), (k, pmf, pmf), "{kind:?} selection {i}");
        }
    }
    assert!(mismatched <= COUNT as usize / 1000, "{kind:?}: {mismatched} of {COUNT} walks differ from the CPU's");
    mismatched
}

/// The light tree over 400 triangle lights of every orientation, size and power (six decades)
/// around the twin's shading points: interior nodes with wide and narrow normal cones and
/// bounds that hold some shading points, which the six lights of the main fixture do not give
/// (their cones are all points or the whole sphere). The device's walks must be the CPU's.
#[test]
fn the_light_tree_on_the_device_walks_as_the_cpu_over_many_oriented_lights() {
    let dir = tempfile::tempdir().unwrap();
    let mut obj = neelab::scene::ObjWriter::default();
    let mut mtl = String::new();
    let mut rng = Rng::new(7, 0, 99);
    for k in 0..400 {
        let centre = TWIN_POINT + 6.0 * Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 3.0;
        let size = 0.02 + 0.5 * rng.next_f32();
        let corner = |rng: &mut Rng| centre + size * (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5);
        let (a, b, c) = (corner(&mut rng), corner(&mut rng), corner(&mut rng));
        let power = 10f32.powf(6.0 * rng.next_f32() - 3.0);
        obj.object(&format!("light{k}"), &format!("lamp{k}"));
        obj.triangle([a.as_dvec3().to_array(), b.as_dvec3().to_array(), c.as_dvec3().to_array()]);
        mtl.push_str(&format!("newmtl lamp{k}\nKd 0 0 0\nKe {power} {power} {power}\n"));
    }
    write(dir.path(), "lights.obj", &obj.finish("", "lights.mtl"));
    write(dir.path(), "lights.mtl", &mtl);
    let toml = write(dir.path(), "many.toml", "[[mesh]]\npath = \"lights.obj\"\n");
    let scene = Scene::load(&toml).unwrap();
    let lights = LightList::build(&scene);
    assert!(lights.lights.len() > 350, "{} lights (degenerate triangles are dropped)", lights.lights.len());
    let device = device();
    let settings = RenderSettings { seed: SEED, ..RenderSettings::default() };
    let mut renderer = Renderer::new(&device, &scene, settings, ShaderSources::default()).unwrap();
    let mismatched = check_light_selection(&mut renderer, &lights.selection(), LightSamplerKind::Tree);
    eprintln!("{mismatched} of {COUNT} walks turned another way than the CPU's");
    assert_eq!(device.validation_error_count(), 0, "validation messages");
}

/// Every table of structs the shaders read through a generated word loader
/// (`GlslStruct::glsl_word_loader`) holds, element by element, what the same table read as
/// an array of the struct holds: the loaders' word arithmetic against glslang's own layout.
#[test]
fn word_loaders_read_what_the_tables_hold() {
    let dir = tempfile::tempdir().unwrap();
    let mut f = fixture(dir.path());
    let bvh = TriangleBvh::build(&f.scene);
    let selection = f.lights.selection();
    let tree_nodes = selection.tree.as_ref().expect("the selection builds the tree").nodes.len();
    let tables = [
        ("software BVH nodes", 0, bvh.nodes.len()),
        ("software BVH triangles", 1, bvh.triangles.len()),
        ("instances", 2, f.scene.instances.len()),
        ("materials", 3, f.scene.materials.len()),
        ("lights", 4, f.lights.lights.len()),
        ("light alias table", 5, selection.table.len()),
        ("light tree nodes", 6, tree_nodes),
        ("instance transforms", 7, f.scene.instances.len()),
    ];
    for (name, table, len) in tables {
        assert!(len > 1, "{name}: {len} elements, too few to test");
        let out = f.renderer.run_shader_twin("WORD_LOADERS", table, len as u32).unwrap();
        let differ: Vec<usize> = (0..len).filter(|&i| out[i][0] != 1.0).collect();
        assert!(differ.is_empty(), "{name}: the word loader differs from the struct at elements {differ:?} of {len}");
    }
}

#[test]
fn light_selection_and_mis_match_their_cpu_twins() {
    let dir = tempfile::tempdir().unwrap();
    let mut f = fixture(dir.path());
    let selection: LightSelection = f.lights.selection();
    assert_eq!(f.lights.lights.len(), 6, "2 triangles, 3 points, 1 environment");
    for kind in [LightSamplerKind::Uniform, LightSamplerKind::Power, LightSamplerKind::Tree] {
        check_light_selection(&mut f.renderer, &selection, kind);
    }
    for h in [MisHeuristic::Power, MisHeuristic::Balance] {
        let s = RenderSettings { mis_heuristic: h, ..f.renderer.settings().clone() };
        f.renderer.set_settings(s).unwrap();
        for o in f.renderer.run_shader_twin("MIS", 0, 256).unwrap() {
            assert!((o[0] + o[1] - 1.0).abs() < 1e-6, "{h:?}: weights {o:?} do not sum to 1");
            assert!(close(o[0], h.weight(o[2], o[3]), 1e-6));
        }
    }
    // Solid-angle mode changes nothing in the sampler routines, only in the integrator.
    let s = RenderSettings { triangle_sampling: TriangleSampling::SolidAngle, ..f.renderer.settings().clone() };
    f.renderer.set_settings(s).unwrap();
}

/// The path sampler on the device draws exactly what its CPU twin draws, for both samplers,
/// several pixels and the first 512 samples.
#[test]
fn the_path_sampler_matches_its_cpu_twin() {
    use neelab::sampling::sobol::{PathSampler, SamplerKind, Slot};
    let dir = tempfile::tempdir().unwrap();
    let mut f = fixture(dir.path());
    for kind in [SamplerKind::Independent, SamplerKind::Sobol] {
        let s = RenderSettings { sampler: kind, ..f.renderer.settings().clone() };
        f.renderer.set_settings(s).unwrap();
        for pixel in [0u32, 5, 4097] {
            let draws = f.renderer.run_shader_twin("SAMPLER", pixel, 512).unwrap();
            let directions = f.renderer.run_shader_twin("SAMPLER_DIRECTION", pixel, 512).unwrap();
            for (i, (o, d)) in draws.iter().zip(&directions).enumerate() {
                let mut p = PathSampler::new(kind, pixel, i as u32, SEED);
                let jitter = p.camera();
                p.start_bounce(3);
                let bits = p.bits(Slot::LightSelect);
                let light = p.uniform_2d(Slot::LightPoint);
                let lobe = p.uniform_1d(Slot::Lobe);
                let direction = p.uniform_2d(Slot::Direction);
                let rr = p.uniform_1d(Slot::Roulette);
                let expected =
                    [jitter[0], jitter[1], (bits >> 16) as f32, (bits & 0xffff) as f32, light[0], light[1], lobe, rr];
                assert_eq!(*o, expected, "{kind:?} pixel {pixel} sample {i}");
                assert_eq!([d[0], d[1]], direction, "{kind:?} pixel {pixel} sample {i}: direction");
            }
        }
    }
}
