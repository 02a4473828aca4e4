//! Real third-party scenes (McGuire's Cornell boxes in `../shared/scenes`, read, never copied):
//! they load, render finite, and `bsdf` agrees with `mis` per block. The box with spheres has
//! a mirror sphere and vertex normals. Skipped (with a message) where `../shared` is absent.
mod common;

use common::*;
use neelab::render::{Integrator, RenderSettings};
use neelab::scene::Scene;
use neelab::stats::block_z_test;
use std::path::PathBuf;

fn shared_scene(rel: &str) -> Option<Scene> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/scenes").join(rel);
    if !path.exists() {
        eprintln!("skipped: {} is not there", path.display());
        return None;
    }
    Some(Scene::load(&path).unwrap())
}

#[test]
fn mcguire_cornell_boxes_agree_between_bsdf_and_mis() {
    for rel in ["cornell-original/CornellBox-Original.obj", "cornell-sphere/CornellBox-Sphere.obj"] {
        let Some(scene) = shared_scene(rel) else { continue };
        assert_eq!(scene.stats.dropped_degenerate_triangles, 0, "{rel}");
        let s = |integrator, spp, seed| RenderSettings {
            width: 32,
            height: 32,
            spp,
            max_bounces: 4,
            integrator,
            seed,
            ..Default::default()
        };
        let mis = render_with_variance(&scene, s(Integrator::Mis, 128, 1));
        let bsdf = render_with_variance(&scene, s(Integrator::Bsdf, 512, 2));
        let t = block_z_test(&bsdf.estimate(), &mis.estimate(), 8, 0.01);
        assert!(t.passed(), "{rel}: bsdf vs mis max |z| {:.2} ≥ {:.2}", t.max_abs_z(), t.threshold);
        assert!(mis.mean.mean().iter().all(|m| *m > 0.0), "{rel} is lit");
    }
}

/// McGuire's `CornellBox-Sphere` (read in place): its right sphere (`illum 7`, `Ni 2.5`, `Ks
/// 0.3`, `Tf 0.1`) is a smooth dielectric by the OBJ contract, and renders as one: no NEE at
/// the glass (a delta BSDF: the light-id AOV of its pixels is empty) while it is lit by what
/// it reflects and refracts, where the diffuse walls do choose lights.
#[test]
fn mcguire_sphere_renders_its_glass_sphere_as_glass() {
    use neelab::materials::MaterialKind;
    use neelab::render::{Aov, Renderer};
    let Some(scene) = shared_scene("cornell-sphere/CornellBox-Sphere.obj") else { return };
    let glass = scene.materials.iter().position(|m| m.name == "rightSphere").unwrap();
    let m = &scene.materials[glass];
    assert_eq!(m.kind, MaterialKind::Dielectric);
    assert_eq!((m.ior, m.specular.x, m.transmittance.x), (2.5, 0.3, 0.1));
    let wall = scene.materials.iter().position(|m| m.name == "backWall").unwrap();
    let device = common::device();
    let settings = RenderSettings {
        width: 48,
        height: 48,
        spp: 64,
        max_bounces: 6,
        aovs: vec![Aov::MaterialId, Aov::LightId],
        ..Default::default()
    };
    let mut r = Renderer::new(&device, &scene, settings, neelab::shaders::ShaderSources::default()).unwrap();
    while !r.is_complete() {
        r.render_pass().unwrap();
    }
    let beauty = r.image().unwrap();
    let layers = r.aov_layers().unwrap();
    let layer = |a: Aov| layers.iter().find(|l| l.aov == a).unwrap().pixels.clone();
    let (ids, light_ids) = (layer(Aov::MaterialId), layer(Aov::LightId));
    let pixels_of = |k: usize| (0..ids.len()).filter(|&i| ids[i][0] == k as f32).collect::<Vec<usize>>();
    // The material id is the first sample's: keep pixels whose 8 neighbours are glass too, so
    // that no jittered sample of theirs hits anything else.
    let w = 48i64;
    let is_glass =
        |x: i64, y: i64| (0..w).contains(&x) && (0..w).contains(&y) && ids[(y * w + x) as usize][0] == glass as f32;
    let glass_pixels: Vec<usize> = pixels_of(glass)
        .into_iter()
        .filter(|&i| {
            let (x, y) = (i as i64 % w, i as i64 / w);
            (-1..=1).all(|dy| (-1..=1).all(|dx| is_glass(x + dx, y + dy)))
        })
        .collect();
    assert!(glass_pixels.len() > 50, "the sphere is in view: {} inner pixels", glass_pixels.len());
    for &i in &glass_pixels {
        assert_eq!(light_ids[i][..3], [0.0; 3], "pixel {i}: NEE ran at the glass");
    }
    let lit = glass_pixels.iter().filter(|&&i| beauty.pixels[i].iter().sum::<f32>() > 0.0).count();
    assert!(lit == glass_pixels.len(), "{lit} of {} glass pixels lit", glass_pixels.len());
    let wall_pixels = pixels_of(wall);
    let choosing = wall_pixels.iter().filter(|&&i| light_ids[i][..3] != [0.0; 3]).count();
    assert!(choosing == wall_pixels.len() && choosing > 50, "{choosing} of the back wall's pixels choose lights");
    assert_eq!(device.validation_error_count(), 0);
}
