//! Cross-technique agreement per 8×8 block (Z-test with a Šidák-corrected level, per-pixel
//! variances from the renders): unbiased integrators agree, the biased ones are caught.
mod common;

use neelab::render::ShaderFeatures;

use common::*;
use neelab::render::{Integrator, RenderSettings};
use neelab::scene::Scene;
use neelab::stats::block_z_test;

const ALPHA: f64 = 0.01;
const BLOCK: u32 = 8;

fn settings(integrator: Integrator, spp: u32, seed: u32) -> RenderSettings {
    RenderSettings { width: 48, height: 48, spp, max_bounces: 4, integrator, seed, ..RenderSettings::default() }
}

#[test]
fn bsdf_and_mis_agree_on_the_default_scene_and_nee_bsdf_does_not() {
    let scene = Scene::load_default().unwrap();
    let reference = render_with_variance(&scene, settings(Integrator::Mis, 128, 1));
    let bsdf = render_with_variance(&scene, settings(Integrator::Bsdf, 512, 2));
    let t = block_z_test(&bsdf.estimate(), &reference.estimate(), BLOCK, ALPHA);
    assert!(t.passed(), "bsdf vs mis: max |z| {:.2} ≥ {:.2}", t.max_abs_z(), t.threshold);
    // Diffuse scene: NEE alone is unbiased too.
    let nee = render_with_variance(&scene, settings(Integrator::Nee, 128, 3));
    let t = block_z_test(&nee.estimate(), &reference.estimate(), BLOCK, ALPHA);
    assert!(t.passed(), "nee vs mis on a diffuse scene: max |z| {:.2} ≥ {:.2}", t.max_abs_z(), t.threshold);
    let doubled = render_with_variance(&scene, settings(Integrator::NeeBsdf, 64, 4));
    let t = block_z_test(&doubled.estimate(), &reference.estimate(), BLOCK, ALPHA);
    assert!(!t.passed(), "nee+bsdf double counts and must be caught (max |z| {:.2})", t.max_abs_z());
    let ratio = doubled.mean.mean()[0] / reference.mean.mean()[0];
    assert!(ratio > 1.3, "nee+bsdf adds a second copy of every direct contribution: ratio {ratio:.3}");
}

#[test]
fn mirror_scene_bsdf_and_mis_agree_and_nee_is_biased() {
    let scene = suite_scene("mirror");
    assert!(ShaderFeatures::of(&scene).mirror);
    let reference = render_with_variance(&scene, settings(Integrator::Mis, 128, 1));
    let bsdf = render_with_variance(&scene, settings(Integrator::Bsdf, 512, 2));
    let t = block_z_test(&bsdf.estimate(), &reference.estimate(), BLOCK, ALPHA);
    assert!(t.passed(), "bsdf vs mis with a mirror: max |z| {:.2} ≥ {:.2}", t.max_abs_z(), t.threshold);
    // NEE-only never counts emission reached through the mirror: blocks showing the mirrored
    // light (and its caustic on the floor) come out darker.
    let nee = render_with_variance(&scene, settings(Integrator::Nee, 128, 3));
    let t = block_z_test(&nee.estimate(), &reference.estimate(), BLOCK, ALPHA);
    assert!(!t.passed(), "nee must be caught missing mirror reflections of the light");
    assert!(t.z.iter().fold(0.0f64, |m, z| m.min(*z)) < -t.threshold, "nee is biased low, not high");
}

/// The statistical test must catch a planted bug: MIS whose BSDF side underestimates the light
/// pdf 20× (its weights no longer sum to 1 with NEE's: light found by BSDF rays is counted
/// almost fully on top of NEE) is biased, and the block test sees it.
#[test]
fn a_planted_mis_pdf_bug_fails_the_block_test() {
    let scene = Scene::load_default().unwrap();
    let reference = render_with_variance(&scene, settings(Integrator::Mis, 128, 1));
    let wrong = RenderSettings { debug_light_pdf_scale: 0.05, ..settings(Integrator::Mis, 128, 2) };
    let t = block_z_test(&render_with_variance(&scene, wrong).estimate(), &reference.estimate(), BLOCK, ALPHA);
    assert!(!t.passed(), "a wrong MIS pdf must be detected (max |z| {:.2} < {:.2})", t.max_abs_z(), t.threshold);
    // …while the same settings with the right pdf pass (the test is not just strict).
    let right = render_with_variance(&scene, settings(Integrator::Mis, 128, 2));
    assert!(block_z_test(&right.estimate(), &reference.estimate(), BLOCK, ALPHA).passed());
}

/// The `textured` suite scene (checker floor, normal-mapped wall, emissive-textured light,
/// alpha-masked fence): every texture path (NEE evaluating the light's texture at its points,
/// shadow rays through the fence's holes, shading with mapped normals) agrees between pure
/// BSDF sampling, which needs none of NEE's machinery, and `mis`, per block.
#[test]
fn textured_scene_bsdf_and_mis_agree() {
    let scene = suite_scene("textured");
    let f = ShaderFeatures::of(&scene);
    assert!(f.textures && f.normal_maps && f.emissive_textures && f.alpha_mask);
    let reference = render_with_variance(&scene, settings(Integrator::Mis, 128, 1));
    let bsdf = render_with_variance(&scene, settings(Integrator::Bsdf, 512, 2));
    let t = block_z_test(&bsdf.estimate(), &reference.estimate(), BLOCK, ALPHA);
    assert!(t.passed(), "bsdf vs mis on the textured scene: max |z| {:.2} ≥ {:.2}", t.max_abs_z(), t.threshold);
}
