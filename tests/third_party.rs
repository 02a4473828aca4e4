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
