//! Scene loading: OBJ + MTL, glTF 2.0 and the TOML scene file (no device needed, except the
//! glTF transform render at the end).
mod common;

use neelab::render::ShaderFeatures;

use common::*;
use glam::Vec3;
use neelab::materials::MaterialKind;
use neelab::render::RenderSettings;
use neelab::scene::{Environment, Scene};
use std::path::{Path, PathBuf};

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).abs().max_element() < 1e-4
}

#[test]
fn obj_objects_materials_normals_and_mirror() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "two.mtl",
        "newmtl red\nKd 0.8 0.1 0.1\nKe 0 0 0\nillum 2\nnewmtl glass\nKs 0.9 0.9 0.9\nillum 5\nnewmtl lamp\nKd 0.5 0.5 0.5\nKe 4 3 2\n",
    );
    write(
        dir.path(),
        "two.obj",
        "mtllib two.mtl\no a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nusemtl red\nf 1//1 2//1 3//1 4//1\n\
         o b\nv 0 0 1\nv 1 0 1\nv 0 1 1\nusemtl glass\nf 5 6 7\no c\nusemtl lamp\nf 5 7 6\n",
    );
    let scene = Scene::load(&dir.path().join("two.obj")).unwrap();
    // One mesh (one BLAS) for the file, with per-triangle materials.
    assert_eq!((scene.meshes.len(), scene.instances.len()), (1, 1));
    assert_eq!(scene.triangle_count(), 4, "the quad is triangulated");
    let mesh = &scene.meshes[0];
    let normals = mesh.normals.as_ref().expect("object a has normals");
    assert!(close(normals[0], Vec3::Z), "a's normals kept");
    assert!(normals[4..].iter().all(|n| *n == Vec3::ZERO), "b and c have none: zero normals shade flat");
    let mat = |triangle: usize| &scene.materials[mesh.material_ids[triangle] as usize];
    assert_eq!(mat(0).kind, MaterialKind::Lambert);
    assert!(close(mat(0).base_color, Vec3::new(0.8, 0.1, 0.1)));
    assert_eq!(mat(2).kind, MaterialKind::Mirror);
    assert!(close(mat(2).specular, Vec3::splat(0.9)));
    assert!(close(mat(3).emission, Vec3::new(4.0, 3.0, 2.0)));
    assert_eq!(scene.emissive_triangle_count(), 1);
    let f = ShaderFeatures::of(&scene);
    assert!(f.mirror && f.vertex_normals && f.emissive_triangles && !f.metal_rough && !f.environment_map);
}

#[test]
fn toml_overrides_lights_environment_and_defaults() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "t.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    let toml = write(
        dir.path(),
        "s.toml",
        "[camera]\nfrom = [0, 0, 5]\nto = [0, 0, 0]\nvfov = 30\n\n[render]\nwidth = 40\nspp = 3\n\n\
         [[mesh]]\npath = \"t.obj\"\nemission = [1, 2, 3]\nmirror = [0.5, 0.5, 0.5]\n\n\
         [[mesh]]\npath = \"t.obj\"\nalbedo = [0.2, 0.3, 0.4]\n\n\
         [[light]]\ntype = \"point\"\nposition = [0, 3, 0]\nintensity = [10, 10, 10]\n\n\
         [environment]\ncolor = [0.5, 0.25, 1.0]\nscale = 2\n",
    );
    let scene = Scene::load(&toml).unwrap();
    let cam = scene.camera.clone().unwrap();
    assert_eq!((cam.up, cam.vfov), (Vec3::Y, 30.0), "up defaults to +Y");
    assert_eq!((scene.render.width, scene.render.height, scene.render.spp), (Some(40), None, Some(3)));
    let m0 = &scene.materials[scene.meshes[0].material_ids[0] as usize];
    let m1 = &scene.materials[scene.meshes[1].material_ids[0] as usize];
    assert_eq!(m0.kind, MaterialKind::Mirror);
    assert!(close(m0.emission, Vec3::new(1.0, 2.0, 3.0)) && close(m0.specular, Vec3::splat(0.5)));
    assert_eq!(m1.kind, MaterialKind::Lambert);
    assert!(close(m1.base_color, Vec3::new(0.2, 0.3, 0.4)) && m1.emission == Vec3::ZERO, "overrides stay per mesh");
    assert_eq!(scene.point_lights.len(), 1);
    assert!(close(scene.point_lights[0].intensity, Vec3::splat(10.0)));
    assert_eq!(scene.environment, Environment::Color(Vec3::new(1.0, 0.5, 2.0)));
    let s = RenderSettings::from_scene_file(&scene.render);
    assert_eq!(
        (s.width, s.height, s.spp, s.max_bounces),
        (40, RenderSettings::DEFAULT_HEIGHT, 3, RenderSettings::DEFAULT_MAX_BOUNCES)
    );

    write(dir.path(), "both.toml", "[[mesh]]\npath = \"t.obj\"\nalbedo = [1, 1, 1]\nmirror = [1, 1, 1]\n");
    let e = Scene::load(&dir.path().join("both.toml")).unwrap_err().to_string();
    assert!(e.contains("both.toml") && e.contains("exclude"), "{e}");
    write(dir.path(), "neg.toml", "[[mesh]]\npath = \"t.obj\"\nemission = [-1, 0, 0]\n");
    assert!(Scene::load(&dir.path().join("neg.toml")).unwrap_err().to_string().contains("negative"));
}

/// A glTF with a node hierarchy, a camera, punctual lights and an emissive material with
/// KHR_materials_emissive_strength. `quad_scale_x` scales the quad's node (−1 mirrors it).
fn write_gltf(dir: &Path, quad_scale_x: f32) -> PathBuf {
    // A unit quad in the z = 0 plane facing +z (counter-clockwise seen from +z).
    let positions: [f32; 12] = [-0.5, -0.5, 0.0, 0.5, -0.5, 0.0, 0.5, 0.5, 0.0, -0.5, 0.5, 0.0];
    let indices: [u16; 6] = [0, 1, 2, 0, 2, 3];
    let mut bin: Vec<u8> = positions.iter().flat_map(|f| f.to_le_bytes()).collect();
    bin.extend(indices.iter().flat_map(|i| i.to_le_bytes()));
    std::fs::write(dir.join("quad.bin"), &bin).unwrap();
    let json = format!(
        r#"{{
  "asset": {{"version": "2.0"}},
  "extensionsUsed": ["KHR_lights_punctual", "KHR_materials_emissive_strength"],
  "extensions": {{"KHR_lights_punctual": {{"lights": [
     {{"type": "point", "color": [1, 0.5, 0.25], "intensity": 8}},
     {{"type": "spot", "intensity": 2, "spot": {{"innerConeAngle": 0.2, "outerConeAngle": 0.5}}}},
     {{"type": "directional", "intensity": 3}}]}}}},
  "scene": 0,
  "scenes": [{{"nodes": [0, 2, 3]}}],
  "nodes": [
    {{"name": "parent", "translation": [0, 0, -3], "children": [1]}},
    {{"name": "quad", "mesh": 0, "scale": [{quad_scale_x}, 1, 1]}},
    {{"name": "cam", "camera": 0, "translation": [0, 0, 1]}},
    {{"name": "lamp", "translation": [1, 2, 3], "extensions": {{"KHR_lights_punctual": {{"light": 0}}}},
      "children": [4, 5]}},
    {{"name": "spot", "extensions": {{"KHR_lights_punctual": {{"light": 1}}}}}},
    {{"name": "sun", "extensions": {{"KHR_lights_punctual": {{"light": 2}}}}}}
  ],
  "cameras": [{{"type": "perspective", "perspective": {{"yfov": 0.6, "znear": 0.01}}}}],
  "materials": [{{"name": "glow", "emissiveFactor": [1, 0.5, 0.25],
     "extensions": {{"KHR_materials_emissive_strength": {{"emissiveStrength": 4}}}},
     "pbrMetallicRoughness": {{"baseColorFactor": [0.5, 0.6, 0.7, 1], "metallicFactor": 0.25, "roughnessFactor": 0.5}}}}],
  "meshes": [{{"name": "quad", "primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 1, "material": 0}}]}}],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-0.5, -0.5, 0], "max": [0.5, 0.5, 0]}},
    {{"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}}],
  "bufferViews": [{{"buffer": 0, "byteLength": 48}}, {{"buffer": 0, "byteOffset": 48, "byteLength": 12}}],
  "buffers": [{{"uri": "quad.bin", "byteLength": 60}}]
}}"#
    );
    write(dir, "scene.gltf", &json)
}

#[test]
fn gltf_hierarchy_camera_lights_and_materials() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::load(&write_gltf(dir.path(), 2.0)).unwrap();
    assert_eq!((scene.meshes.len(), scene.instances.len(), scene.triangle_count()), (1, 1, 2));
    let (lo, hi) = scene.bounds();
    assert!(close(lo, Vec3::new(-1.0, -0.5, -3.0)) && close(hi, Vec3::new(1.0, 0.5, -3.0)), "{lo} {hi}");
    let m = &scene.materials[0];
    assert_eq!(m.kind, MaterialKind::MetalRough);
    assert!(close(m.emission, Vec3::new(4.0, 2.0, 1.0)), "emissive × strength: {}", m.emission);
    assert!(close(m.base_color, Vec3::new(0.5, 0.6, 0.7)) && m.metallic == 0.25 && m.roughness == 0.5);
    assert!((m.alpha() - 0.25).abs() < 1e-6, "α = roughness²");
    let cam = scene.camera.clone().unwrap();
    assert!(close(cam.from, Vec3::new(0.0, 0.0, 1.0)) && close((cam.to - cam.from).normalize(), -Vec3::Z));
    assert!((cam.vfov - 0.6f32.to_degrees()).abs() < 1e-4);
    assert_eq!(scene.point_lights.len(), 1);
    assert!(close(scene.point_lights[0].position, Vec3::new(1.0, 2.0, 3.0)));
    assert!(close(scene.point_lights[0].intensity, Vec3::new(8.0, 4.0, 2.0)));
    assert_eq!(scene.spot_lights.len(), 1);
    let spot = &scene.spot_lights[0];
    assert!(close(spot.position, Vec3::new(1.0, 2.0, 3.0)) && close(spot.direction, -Vec3::Z));
    assert!((spot.inner_cone_angle - 0.2).abs() < 1e-6 && (spot.outer_cone_angle - 0.5).abs() < 1e-6);
    assert_eq!(scene.directional_lights.len(), 1);
    assert!(ShaderFeatures::of(&scene).metal_rough && ShaderFeatures::of(&scene).point_lights);
}

/// Node transforms reach the TLAS, and a mirroring transform keeps the glTF front side: the
/// quad is seen lit (max_bounces 0 shows exactly its emission) with scale x = 1 and x = −1.
#[test]
fn gltf_transforms_render_and_mirroring_keeps_the_front_side() {
    for scale_x in [1.0f32, -1.0] {
        let dir = tempfile::tempdir().unwrap();
        let scene = Scene::load(&write_gltf(dir.path(), scale_x)).unwrap();
        let (image, _) =
            render(&scene, RenderSettings { width: 9, height: 9, spp: 1, max_bounces: 0, ..Default::default() });
        let center = image.pixel(4, 4);
        assert!(close(Vec3::from_array(center), Vec3::new(4.0, 2.0, 1.0)), "scale {scale_x}: centre {center:?}");
        assert_eq!(image.pixel(0, 0), [0.0; 3], "outside the quad: black");
    }
}

#[test]
fn gltf_uses_the_first_camera_in_document_order() {
    let dir = tempfile::tempdir().unwrap();
    let json = r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0,1]}],
      "nodes":[{"name":"a","children":[2]},{"name":"b","camera":1,"translation":[0,0,9]},{"name":"a-child","camera":0,"translation":[1,2,3]}],
      "cameras":[{"type":"perspective","perspective":{"yfov":0.5,"znear":0.1}},{"type":"perspective","perspective":{"yfov":1.0,"znear":0.1}}]}"#;
    write(dir.path(), "cams.gltf", json);
    // Cameras alone are nothing to render: a sky makes it a scene.
    let toml = write(dir.path(), "cams.toml", "[[mesh]]\npath = \"cams.gltf\"\n[environment]\ncolor = [1, 1, 1]\n");
    let scene = Scene::load(&toml).unwrap();
    assert_eq!(scene.cameras.len(), 2, "every camera is listed");
    let cam = scene.camera.unwrap();
    assert!(close(cam.from, Vec3::new(1.0, 2.0, 3.0)), "the camera under the first root node wins: {:?}", cam.from);
    assert!((cam.vfov - 0.5f32.to_degrees()).abs() < 1e-4);
}

/// A file of many objects is one mesh and one instance; a scene with nothing to render is
/// refused; a scene far from the world origin is rebased (in f64) on its centre.
#[test]
fn one_mesh_per_file_empty_scenes_refused_and_far_scenes_rebased() {
    let dir = tempfile::tempdir().unwrap();
    let mut obj = String::new();
    for i in 0..1000 {
        let x = i as f64;
        obj.push_str(&format!("o t{i}\nv {x} 0 0\nv {} 0 0\nv {x} 1 0\nf -3 -2 -1\n", x + 0.5));
    }
    let scene = Scene::load(&write(dir.path(), "many.obj", &obj)).unwrap();
    assert_eq!((scene.meshes.len(), scene.instances.len(), scene.triangle_count()), (1, 1, 1000));
    let e = Scene::load(&write(dir.path(), "empty.obj", "# nothing\n")).unwrap_err().to_string();
    assert!(e.contains("empty.obj") && e.contains("nothing to render"), "{e}");
    // 1e7 away, 1 unit wide: rebased, and the vertices keep their f64 detail.
    let far = "v 10000000.25 0 0\nv 10000001.25 0 0\nv 10000000.25 1 0\nf 1 2 3\n";
    let toml = write(
        dir.path(),
        "far.toml",
        "[camera]\nfrom = [10000000.5, 0.5, 3.0]\nto = [10000000.5, 0.5, 0.0]\nvfov = 40\n[[mesh]]\npath = \"far.obj\"\n\
         [[light]]\ntype = \"point\"\nposition = [10000000.75, 0.5, 1.0]\nintensity = [1, 1, 1]\n",
    );
    write(dir.path(), "far.obj", far);
    let scene = Scene::load(&toml).unwrap();
    assert!((scene.origin.x - 10000000.75).abs() < 1e-9, "origin {:?}", scene.origin);
    let p = &scene.meshes[0].positions;
    assert_eq!((p[0].x, p[1].x), (-0.5, 0.5), "f64 detail kept: {p:?}");
    let cam = scene.camera.as_ref().unwrap();
    assert_eq!((cam.from.x, cam.to.x), (-0.25, -0.25));
    assert_eq!(scene.point_lights[0].position.x, 0.0);
    // Near the origin nothing moves.
    let near = Scene::load(&write(dir.path(), "near.obj", "v 3 0 0\nv 4 0 0\nv 3 1 0\nf 1 2 3\n")).unwrap();
    assert_eq!(near.origin, glam::DVec3::ZERO);
    assert_eq!(near.meshes[0].positions[0].x, 3.0);
}

/// OBJ `illum 7` is a smooth dielectric: `Ni` inside (1.5 when absent), `Ks` and `Tf` tint
/// reflection and transmission (1 when absent); other illumination models stay opaque.
#[test]
fn obj_illum_7_is_glass_with_documented_defaults() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "g.mtl",
        "newmtl full\nKs 0.3 0.4 0.5\nTf 0.1 0.2 0.3\nNi 2.5\nillum 7\nnewmtl bare\nillum 7\nnewmtl opaque\nNi 1.7\nillum 2\n",
    );
    write(
        dir.path(),
        "g.obj",
        "mtllib g.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl full\nf 1 2 3\nusemtl bare\nf 1 3 2\nusemtl opaque\nf 2 3 1\n",
    );
    let scene = Scene::load(&dir.path().join("g.obj")).unwrap();
    let by_name = |n: &str| scene.materials.iter().find(|m| m.name == n).unwrap();
    let full = by_name("full");
    assert_eq!((full.kind, full.ior), (MaterialKind::Dielectric, 2.5));
    assert!(close(full.specular, Vec3::new(0.3, 0.4, 0.5)) && close(full.transmittance, Vec3::new(0.1, 0.2, 0.3)));
    let bare = by_name("bare");
    assert_eq!(
        (bare.kind, bare.ior, bare.specular, bare.transmittance),
        (MaterialKind::Dielectric, 1.5, Vec3::ONE, Vec3::ONE)
    );
    assert!(bare.is_delta());
    assert_eq!(by_name("opaque").kind, MaterialKind::Lambert);
    assert!(ShaderFeatures::of(&scene).dielectric);
}

/// glTF KHR_materials_transmission: all of it on a non-metal is a dielectric tinted by the
/// base colour in transmission; a share of it stays metal/rough with that transmission; ior
/// below 1 and transmission outside [0, 1] are refused with the material named.
#[test]
fn gltf_transmission_and_ior() {
    let dir = tempfile::tempdir().unwrap();
    let gltf = |materials: &str| {
        format!(
            r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
          "extensionsUsed":["KHR_materials_transmission","KHR_materials_ior"],
          "materials":[{materials}],
          "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"material":0}}]}}],
          "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,0,1]}}],
          "bufferViews":[{{"buffer":0,"byteLength":36}}],
          "buffers":[{{"byteLength":36,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAAAAAAIA/"}}]}}"#
        )
    };
    let clear = r#"{"name":"clear","pbrMetallicRoughness":{"baseColorFactor":[0.9,0.8,0.7,1],"metallicFactor":0},
        "extensions":{"KHR_materials_transmission":{"transmissionFactor":1},"KHR_materials_ior":{"ior":1.33}}}"#;
    let scene = Scene::load(&write(dir.path(), "clear.gltf", &gltf(clear))).unwrap();
    let m = &scene.materials[0];
    assert_eq!((m.kind, m.ior, m.specular), (MaterialKind::Dielectric, 1.33, Vec3::ONE));
    assert!(close(m.transmittance, Vec3::new(0.9, 0.8, 0.7)));
    let partial = r#"{"name":"partial","pbrMetallicRoughness":{"metallicFactor":0.5,"roughnessFactor":0.3},
        "extensions":{"KHR_materials_transmission":{"transmissionFactor":0.4}}}"#;
    let scene = Scene::load(&write(dir.path(), "partial.gltf", &gltf(partial))).unwrap();
    let m = &scene.materials[0];
    assert_eq!((m.kind, m.transmission, m.ior), (MaterialKind::MetalRough, 0.4, 1.5));
    assert!(!m.is_delta() && ShaderFeatures::of(&scene).dielectric);
    assert!(scene.stats.warnings.iter().any(|w| w.contains("smooth glass")), "{:?}", scene.stats.warnings);
    for (bad, says) in [
        (r#"{"name":"thin","extensions":{"KHR_materials_ior":{"ior":0.5}}}"#, "ior must be finite and >= 1"),
        (
            r#"{"name":"over","extensions":{"KHR_materials_transmission":{"transmissionFactor":1.5}}}"#,
            "transmissionFactor",
        ),
    ] {
        let path = write(dir.path(), "bad.gltf", &gltf(bad));
        let e = Scene::load(&path).unwrap_err().to_string();
        assert!(e.contains("bad.gltf") && e.contains(says) && e.contains("material 0"), "{e}");
    }
}

/// Instancing: a glTF mesh used by three nodes is one mesh, one BLAS and three TLAS
/// instances — the same BLAS memory as one node's — and each instance renders where its node
/// puts it (three emissive squares side by side, exactly Le, black between them).
#[test]
fn gltf_nodes_instance_one_blas() {
    use neelab::render::Renderer;
    use neelab::shaders::ShaderSources;
    let dir = tempfile::tempdir().unwrap();
    // A unit square in z = 0 facing +z.
    let positions: [f32; 18] =
        [-0.5, -0.5, 0.0, 0.5, -0.5, 0.0, 0.5, 0.5, 0.0, -0.5, -0.5, 0.0, 0.5, 0.5, 0.0, -0.5, 0.5, 0.0];
    let bin: Vec<u8> = positions.iter().flat_map(|f| f.to_le_bytes()).collect();
    std::fs::write(dir.path().join("sq.bin"), &bin).unwrap();
    let gltf = |xs: &[f32]| {
        let nodes: Vec<String> = xs.iter().map(|x| format!("{{\"mesh\":0,\"translation\":[{x},0,0]}}")).collect();
        let roots: Vec<String> = (0..xs.len()).map(|i| i.to_string()).collect();
        format!(
            r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[{}]}}],"nodes":[{}],
              "materials":[{{"emissiveFactor":[1,0.5,0.25],"pbrMetallicRoughness":{{"baseColorFactor":[0,0,0,1]}}}}],
              "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"material":0}}]}}],
              "accessors":[{{"bufferView":0,"componentType":5126,"count":6,"type":"VEC3","min":[-0.5,-0.5,0],"max":[0.5,0.5,0]}}],
              "bufferViews":[{{"buffer":0,"byteLength":72}}],"buffers":[{{"byteLength":72,"uri":"sq.bin"}}]}}"#,
            roots.join(","),
            nodes.join(",")
        )
    };
    write(dir.path(), "three.gltf", &gltf(&[-1.5, 0.0, 1.5]));
    write(dir.path(), "one.gltf", &gltf(&[0.0]));
    // 3 wide, 1 high: the camera at z = 2 sees x ∈ [−2.25, 2.25] over 36 pixels.
    let toml = |name: &str| {
        write(
            dir.path(),
            &format!("{name}.toml"),
            &format!(
                "[camera]\nfrom = [0, 0, 2]\nto = [0, 0, 0]\nvfov = {}\n[[mesh]]\npath = \"{name}.gltf\"\n",
                2.0 * (0.75f64 / 2.0).atan().to_degrees()
            ),
        )
    };
    let three = Scene::load(&toml("three")).unwrap();
    let one = Scene::load(&toml("one")).unwrap();
    assert_eq!((three.meshes.len(), three.instances.len()), (1, 3));
    let device = device();
    let settings = RenderSettings { width: 36, height: 12, spp: 4, max_bounces: 0, ..RenderSettings::default() };
    let memory =
        |s: &Scene| Renderer::new(&device, s, settings.clone(), ShaderSources::default()).unwrap().scene_memory();
    assert_eq!(memory(&three).blas_bytes, memory(&one).blas_bytes, "one BLAS for three instances");
    let (image, _) = render(&three, settings);
    // Pixel columns: x = −2.25 + 4.5 (c + ½)/36; squares span [x0 − ½, x0 + ½].
    for c in 0..36u32 {
        let x = -2.25 + 4.5 * (c as f32 + 0.5) / 36.0;
        let inside = [-1.5f32, 0.0, 1.5].iter().any(|x0| (x - x0).abs() < 0.5 - 0.07);
        let outside = [-1.5f32, 0.0, 1.5].iter().all(|x0| (x - x0).abs() > 0.5 + 0.07);
        let p = image.pixels[(6 * 36 + c) as usize];
        if inside {
            assert_eq!(p, [1.0, 0.5, 0.25], "column {c} (x = {x}) is on a square");
        } else if outside {
            assert_eq!(p, [0.0; 3], "column {c} (x = {x}) is between squares");
        }
    }
}
