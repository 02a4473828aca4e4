//! A render's estimate of its own error (issue 23): `error_estimate` splits the samples into
//! two independent halves (seeds; whole ReSTIR chains), and the halves' difference estimates
//! the variance of the mean without trusting per-sample independence. Checked against the true
//! relMSE (against a 4096-spp reference, its own noise subtracted) over scenes × integrators ×
//! samplers × ReSTIR: within `HONESTY_FACTOR`, measured; a planted correlation (the same seed in
//! both halves) fails that check. `--target-error` stops where it says: the true relMSE reached
//! is at most 1.5 × the target.
mod common;

use common::*;
use neelab::lights::LightSamplerKind;
use neelab::output::Image;
use neelab::render::stop::{render_until, StopReason, StopRule};
use neelab::render::{Integrator, RenderSettings, Renderer};
use neelab::sampling::sobol::SamplerKind;
use neelab::scene::Scene;
use neelab::shaders::ShaderSources;
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

/// The largest factor between estimated and true relMSE this test accepts. Measured over the
/// configurations below (32², 256 spp; bsdf 1024): 0.74–0.98 (printed by the test; the
/// assertion lists each). At 64 spp the glossy scene's estimates were 0.43–0.61 of the truth: half of its
/// error there sits in 1 % of the pixels, rare bright paths (a shiny surface reflecting the
/// small light) that most renders of 64 samples have not drawn, and an estimate from the
/// samples cannot see samples not drawn (docs/next-event-estimation.md, "Samplers").
const HONESTY_FACTOR: f64 = 1.5;
const SIZE: u32 = 32;

/// A reference per scene (mis, power, independent, 4096 spp, its own seed) with its per-pixel
/// variance of the mean, computed once per test binary.
fn reference(name: &str) -> (Image, Image) {
    static CACHE: OnceLock<Mutex<HashMap<String, (Image, Image)>>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(r) = cache.lock().unwrap().get(name) {
        return r.clone();
    }
    let s = RenderSettings {
        width: SIZE,
        height: SIZE,
        spp: 4096,
        seed: 9_999,
        samples_per_pass: Some(64),
        sampler: SamplerKind::Independent,
        ..RenderSettings::default()
    };
    let r = render_with_variance(&suite_scene(name), s);
    let n = r.totals.spp as f32;
    let variance_of_mean =
        Image { width: SIZE, height: SIZE, pixels: r.variance.pixels.iter().map(|v| v.map(|x| x / n)).collect() };
    let out = (r.mean, variance_of_mean);
    cache.lock().unwrap().insert(name.to_string(), out.clone());
    out
}

/// relMSE of `image` against the reference, less the reference's own expected share.
fn true_rel_mse(image: &Image, reference: &(Image, Image)) -> f64 {
    let (mean, var) = reference;
    let raw = neelab::stats::rel_mse(image, mean);
    let mut noise = 0.0;
    for (m, v) in mean.pixels.iter().zip(&var.pixels) {
        for c in 0..3 {
            noise += v[c] as f64 / ((m[c] as f64).powi(2) + 0.01);
        }
    }
    raw - noise / (3 * mean.pixels.len()) as f64
}

/// Renders `settings` (with `error_estimate`) and returns (estimated, true) relMSE.
fn estimate_and_truth(scene: &Scene, name: &str, settings: RenderSettings, shaders: &ShaderSources) -> (f64, f64) {
    let device = device();
    let s = RenderSettings { error_estimate: true, ..settings };
    let mut r = Renderer::new(&device, scene, s, shaders.clone()).unwrap();
    while !r.is_complete() {
        r.render_pass().unwrap();
    }
    let estimate = r.error_estimate().unwrap().expect("every pixel has both halves").rel_mse;
    let image = r.image().unwrap();
    assert_eq!(device.validation_error_count(), 0);
    (estimate, true_rel_mse(&image, &reference(name)))
}

fn configurations() -> Vec<(&'static str, RenderSettings)> {
    let base = RenderSettings { width: SIZE, height: SIZE, spp: 256, seed: 1, ..RenderSettings::default() };
    vec![
        ("mis · sobol", base.clone()),
        ("mis · independent", RenderSettings { sampler: SamplerKind::Independent, ..base.clone() }),
        ("nee", RenderSettings { integrator: Integrator::Nee, ..base.clone() }),
        ("bsdf", RenderSettings { integrator: Integrator::Bsdf, spp: 1024, ..base.clone() }),
        ("mis · tree", RenderSettings { light_sampler: LightSamplerKind::Tree, ..base.clone() }),
        ("mis · restir", RenderSettings { light_sampler: LightSamplerKind::Restir, ..base.clone() }),
    ]
}

/// (label, estimated, true) of every configuration on every scene of the check.
fn honesty_table(shaders: &ShaderSources) -> Vec<(String, f64, f64)> {
    let mut out = Vec::new();
    for name in ["cornell", "glossy"] {
        let scene = suite_scene(name);
        for (label, s) in configurations() {
            // `nee` is biased on glossy (it never counts the emission BSDF rays find, and the
            // shiny surfaces reflect the light that way): no estimate of noise can see a bias.
            if name == "glossy" && label == "nee" {
                continue;
            }
            let (e, t) = estimate_and_truth(&scene, name, s, shaders);
            out.push((format!("{name} · {label}"), e, t));
        }
    }
    out
}

/// The rows whose estimate is off by more than `HONESTY_FACTOR` either way.
fn dishonest(table: &[(String, f64, f64)]) -> Vec<String> {
    table
        .iter()
        .filter(|(_, e, t)| !(e / t <= HONESTY_FACTOR && t / e <= HONESTY_FACTOR))
        .map(|(l, e, t)| format!("{l}: estimated {e:.3e}, true {t:.3e} (× {:.2})", e / t))
        .collect()
}

#[test]
fn the_estimate_is_within_its_factor_of_the_true_error() {
    let table = honesty_table(&ShaderSources::default());
    let all: Vec<String> = table.iter().map(|(l, e, t)| format!("{l}: × {:.2}", e / t)).collect();
    let bad = dishonest(&table);
    println!("estimated / true relMSE: {all:?}");
    assert!(bad.is_empty(), "estimates off by more than {HONESTY_FACTOR}×:\n  {}\n(all: {all:?})", bad.join("\n  "));
}

/// Both halves under the same seed: they are the same samples, their difference is 0, and
/// the estimate says the render is exact. The check must catch it.
#[test]
fn a_planted_correlation_between_the_halves_fails_the_check() {
    let dir = tempfile::tempdir().unwrap();
    plant_in_shader_copy(
        dir.path(),
        "lib/sampler.glsl",
        "if ((c & 1u) != 0u) seed = pcg_hash(seed ^ 0x68bc21ebu);",
        "",
    );
    let shaders = ShaderSources::from_dir(dir.path()).unwrap();
    let scene = suite_scene("cornell");
    let (label, s) = configurations().remove(1);
    let (e, t) = estimate_and_truth(&scene, "cornell", s, &shaders);
    let bad = dishonest(&[(label.to_string(), e, t)]);
    assert_eq!(bad.len(), 1, "the planted correlation went unnoticed: estimated {e:.3e}, true {t:.3e}");
}

/// `--target-error E`: the render stops on the estimate, and the true relMSE it reached is at
/// most 1.5 E (for Sobol and for independent samples).
#[test]
fn a_target_error_stops_where_it_says() {
    let scene = suite_scene("cornell");
    for sampler in [SamplerKind::Sobol, SamplerKind::Independent] {
        let target = 4e-3;
        let device = device();
        let s = RenderSettings {
            width: SIZE,
            height: SIZE,
            spp: 4096,
            seed: 3,
            sampler,
            error_estimate: true,
            ..RenderSettings::default()
        };
        let mut r = Renderer::new(&device, &scene, s, ShaderSources::default()).unwrap();
        let rule = StopRule { target_error: Some(target), time_limit: None };
        let (reason, estimate) = render_until(&mut r, &rule, |_, _| {}).unwrap();
        assert_eq!(reason, StopReason::TargetError, "{sampler:?}: stopped by {reason:?} at {} spp", r.totals().spp);
        let estimate = estimate.unwrap().rel_mse;
        assert!(estimate <= target);
        let truth = true_rel_mse(&r.image().unwrap(), &reference("cornell"));
        assert!(
            truth <= 1.5 * target,
            "{sampler:?}: stopped at {} spp with the estimate at {estimate:.3e}, the true relMSE at {truth:.3e} (target {target:e})",
            r.totals().spp
        );
        assert_eq!(device.validation_error_count(), 0);
    }
}
