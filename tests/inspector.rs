//! The inspector's logic without a window (`view::inspector::Inspector`): a settings change
//! compiles its variant in the background while the old one keeps rendering; a variant that
//! does not compile is reported and the last good pipeline goes on; an edited shader folder is
//! reloaded live; compare mode's A/B ratio is 1 within its standard error for two unbiased
//! configurations and far from it for double counting; the probe follows configuration
//! changes; relMSE curves are recorded per configuration against a reference.
mod common;

use common::*;
use neelab::render::{Aov, Integrator, RenderSettings, Renderer};
use neelab::scene::Scene;
use neelab::shaders::ShaderSources;
use neelab::view::inspector::{CompareMode, Inspector, ViewSettings};
use std::path::Path;
use std::time::{Duration, Instant};

const BUDGET: Duration = Duration::from_millis(40);

fn inspector(settings: RenderSettings, sources: ShaderSources, shader_dir: Option<&Path>) -> Inspector {
    let device = device();
    let scene = Scene::load_default().unwrap();
    let view = ViewSettings { record_all_aovs: false, ..Default::default() };
    let renderer = Renderer::new(&device, &scene, settings.clone(), sources).unwrap();
    let mut i = Inspector::new(renderer, scene, view, None, shader_dir.map(Path::to_path_buf), std::env::temp_dir());
    i.fixed_size = Some((settings.width, settings.height));
    i
}

fn settings(spp: u32) -> RenderSettings {
    RenderSettings { width: 24, height: 24, spp, max_bounces: 4, ..Default::default() }
}

/// Steps until `done` or a timeout.
fn step_until(i: &mut Inspector, what: &str, mut done: impl FnMut(&Inspector) -> bool) {
    let start = Instant::now();
    while !done(i) {
        assert!(start.elapsed() < Duration::from_secs(120), "timed out waiting for {what}");
        i.step(BUDGET).unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn variants_compile_in_the_background_and_failures_keep_the_last_good_pipeline() {
    let dir = tempfile::tempdir().unwrap();
    copy_shader_folder(dir.path());
    // Planted in the integrator's one source, which both backends compile.
    let integrator = dir.path().join("lib/integrator.glsl");
    let text =
        format!("#ifdef INTEGRATOR_NEE\n#error planted\n#endif\n{}", std::fs::read_to_string(&integrator).unwrap());
    std::fs::write(&integrator, text).unwrap();
    let mut i = inspector(settings(1 << 20), ShaderSources::from_dir(dir.path()).unwrap(), None);
    i.step(BUDGET).unwrap();
    assert!(i.a.totals().pixel_samples > 0);
    // bsdf: not compiled yet. The first step only starts the build; mis keeps rendering.
    i.wanted_a.integrator = Integrator::Bsdf;
    i.step(BUDGET).unwrap();
    assert_eq!(i.a.settings().integrator, Integrator::Mis, "applied only once compiled");
    assert!(!i.compiling().is_empty());
    step_until(&mut i, "bsdf", |i| i.a.settings().integrator == Integrator::Bsdf);
    assert!(i.error.is_none());
    // nee does not compile: reported, and bsdf goes on rendering.
    i.wanted_a.integrator = Integrator::Nee;
    step_until(&mut i, "the compile error", |i| i.error.is_some());
    assert!(i.error.as_ref().unwrap().contains("planted"), "{:?}", i.error);
    let before = i.a.totals().pixel_samples;
    i.step(BUDGET).unwrap();
    assert_eq!(i.a.settings().integrator, Integrator::Bsdf);
    assert!(i.a.totals().pixel_samples > before, "the last good pipeline keeps running");
    assert!(i.compiling().is_empty(), "a failed variant is not rebuilt every frame");
    assert_eq!(i.a.device().validation_error_count(), 0);
}

#[test]
fn an_edited_shader_folder_is_reloaded_live() {
    let dir = tempfile::tempdir().unwrap();
    copy_shader_folder(dir.path());
    let mut i = inspector(settings(1 << 20), ShaderSources::from_dir(dir.path()).unwrap(), Some(dir.path()));
    i.view.layer = Aov::Beauty;
    step_until(&mut i, "a sample of every pixel", |i| i.a.totals().spp >= 1);
    let lit = i.a.image().unwrap().mean();
    assert!(lit[1] > 0.01);
    // Edit the integrator: every path's radiance is multiplied by 0, so the box goes dark.
    let integrator = dir.path().join("lib/integrator.glsl");
    let original = std::fs::read_to_string(&integrator).unwrap();
    let text = original.replace("vec3 l = trace_path(", "vec3 l = 0.0 * trace_path(");
    assert_ne!(text, original, "the edit applies");
    // The watch compares modification times: make sure this edit gets a new one.
    std::thread::sleep(Duration::from_millis(20));
    std::fs::write(&integrator, text).unwrap();
    step_until(&mut i, "the reload", |i| i.message.as_deref() == Some("shaders reloaded"));
    step_until(&mut i, "a sample of every pixel with the new shaders", |i| i.a.totals().spp >= 1);
    assert_eq!(i.a.image().unwrap().mean(), [0.0; 3], "the edited shader renders black");
    // A broken edit keeps the last good shaders.
    std::thread::sleep(Duration::from_millis(20));
    std::fs::write(&integrator, "broken\n").unwrap();
    step_until(&mut i, "the reload error", |i| i.error.is_some());
    let before = i.a.totals().pixel_samples;
    i.step(BUDGET).unwrap();
    assert!(i.a.totals().pixel_samples > before);
    assert_eq!(i.a.device().validation_error_count(), 0);
}

#[test]
fn compare_mode_ratio_and_the_probe_follow_the_settings() {
    let mut i = inspector(settings(24), ShaderSources::default(), None);
    i.view.compare = CompareMode::Split;
    // B: the same estimator with its own seed → A/B = 1 within the standard error.
    step_until(&mut i, "both complete", |i| i.a.is_complete() && i.b.as_ref().is_some_and(|b| b.is_complete()));
    i.update_stats().unwrap();
    let (r, se) = i.ratio.expect("a ratio");
    assert!(se > 0.0 && ((r - 1.0) / se).abs() < 4.0, "unbiased pair: A/B = {r} ± {se}");
    // B double counts: the ratio is far from 1 in units of its error.
    i.wanted_b.integrator = Integrator::NeeBsdf;
    step_until(&mut i, "B recompiled and complete", |i| {
        i.b.as_ref().is_some_and(|b| b.settings().integrator == Integrator::NeeBsdf && b.is_complete())
    });
    i.update_stats().unwrap();
    let (r, se) = i.ratio.unwrap();
    assert!((1.0 - r) / se > 6.0, "mis / nee+bsdf = {r} ± {se} must be well below 1");
    // The probe refreshes when the configuration changes.
    i.set_probe(Some((12, 20)));
    step_until(&mut i, "the probe", |i| i.probe.is_some());
    let mis_events = i.probe.as_ref().unwrap().weight_pair_violations(1e-4).len();
    assert_eq!(mis_events, 0);
    i.wanted_a.integrator = Integrator::NeeBsdf;
    step_until(&mut i, "A as nee+bsdf", |i| i.a.settings().integrator == Integrator::NeeBsdf);
    step_until(&mut i, "a new probe", |i| i.probe.as_ref().is_some_and(|p| !p.weight_pair_violations(1e-4).is_empty()));
    // Compare off drops B.
    i.view.compare = CompareMode::Off;
    i.step(BUDGET).unwrap();
    assert!(i.b.is_none() && i.ratio.is_none());
    assert_eq!(i.a.device().validation_error_count(), 0);
}

#[test]
fn relmse_curves_per_configuration() {
    // A reference of the same settings (seed 7, more samples).
    let scene = Scene::load_default().unwrap();
    let (reference, _) = render(&scene, RenderSettings { spp: 64, seed: 7, ..settings(64) });
    let mut i = inspector(settings(16), ShaderSources::default(), None);
    i.reference = Some(("reference.exr".into(), reference));
    step_until(&mut i, "complete", |i| i.a.is_complete());
    i.update_stats().unwrap();
    let first = i.rel_mse.expect("relMSE against the reference");
    assert!(first > 0.0 && first < 1.0);
    assert_eq!(i.curves.len(), 1);
    i.wanted_a.integrator = Integrator::Bsdf;
    step_until(&mut i, "bsdf complete", |i| i.a.settings().integrator == Integrator::Bsdf && i.a.is_complete());
    i.update_stats().unwrap();
    assert_eq!(i.curves.len(), 2, "a new curve for a new configuration");
    assert!(i.curves[1].label.starts_with("bsdf"), "{}", i.curves[1].label);
    assert!(i.rel_mse.unwrap() > first, "bsdf is noisier than mis at equal spp");
    // A moved camera is not compared with the reference's view.
    i.camera.orbit(40.0, 0.0);
    i.step(BUDGET).unwrap();
    i.update_stats().unwrap();
    assert!(i.rel_mse.is_none());
}

/// The race (docs/inspector.md, "Race"): its configurations start together and render in
/// turn, instead of A, at equal device time (within one pass); against the reference where the view is the
/// reference's, the unbiased `mis` leads and the double-counting `nee+bsdf` does not; a moved
/// camera starts every curve again on the renders' own estimate; "use the winner" makes the
/// leader A's configuration.
#[test]
fn a_race_renders_at_equal_device_time_and_names_its_leader() {
    let scene = Scene::load_default().unwrap();
    let (reference, _) = render(&scene, RenderSettings { spp: 1024, seed: 7, ..settings(1024) });
    let mut i =
        inspector(RenderSettings { integrator: Integrator::Bsdf, ..settings(1 << 20) }, ShaderSources::default(), None);
    i.reference = Some(("reference.exr".into(), reference));
    let labels = ["bsdf", "mis · power · area · power", "nee+bsdf · power · area"];
    for label in labels {
        let c = neelab::bench::config::resolve(label).unwrap();
        let settings = c.settings(&i.wanted_a);
        i.add_racer(c.label(), settings);
    }
    i.start_race().unwrap();
    let spent = |i: &Inspector| i.race.racers.iter().map(|r| r.device_seconds()).collect::<Vec<_>>();
    let spp =
        |i: &Inspector| i.race.racers.iter().map(|r| r.renderer.as_ref().map_or(0, |r| r.totals().spp)).min().unwrap();
    let mut longest_pass: f64 = 0.0;
    let start = Instant::now();
    while spp(&i) < 64 {
        assert!(start.elapsed() < Duration::from_secs(120), "timed out: {:?}", spent(&i));
        let before = spent(&i);
        i.step(BUDGET).unwrap();
        let after = spent(&i);
        longest_pass = before.iter().zip(&after).map(|(b, a)| a - b).fold(longest_pass, f64::max);
    }
    // A renders only while the racers' variants compile: all start together.
    let a_samples = i.a.totals().pixel_samples;
    let before = spent(&i);
    i.step(BUDGET).unwrap();
    assert_eq!(i.a.totals().pixel_samples, a_samples, "the racers render instead of A");
    let seconds = spent(&i);
    // That step's passes count too: the spread is bounded by the longest pass taken.
    longest_pass = before.iter().zip(&seconds).map(|(b, a)| a - b).fold(longest_pass, f64::max);
    let (lo, hi) = seconds.iter().fold((f64::MAX, 0.0f64), |(lo, hi), &s| (lo.min(s), hi.max(s)));
    assert!(hi - lo <= longest_pass + 1e-9, "equal device time within one pass ({longest_pass} s): {seconds:?}");
    i.update_stats().unwrap();
    assert_eq!(i.race.source, Some(neelab::view::race::ErrorSource::Reference));
    let leader = i.race.leader.clone().expect("a leader");
    assert_eq!(i.race.racers[leader.index].label, labels[1], "{}", i.race.summary());
    assert!(leader.factor > 1.0 && i.race.summary().contains("lower relMSE than"), "{}", i.race.summary());
    // Another view: no reference for it, every curve from the start, on the estimate.
    i.camera.orbit(40.0, 0.0);
    i.step(BUDGET).unwrap();
    assert!(i.race.racers.iter().all(|r| r.curve.points.is_empty()), "the curves start again");
    let start = Instant::now();
    while spp(&i) < 8 {
        assert!(start.elapsed() < Duration::from_secs(120), "timed out after the camera moved");
        i.step(BUDGET).unwrap();
    }
    i.update_stats().unwrap();
    assert_eq!(i.race.source, Some(neelab::view::race::ErrorSource::Estimate));
    assert!(i.race.racers.iter().all(|r| !r.curve.points.is_empty()));
    // The winner becomes A's configuration.
    let winner = i.use_race_winner().expect("a leader to use");
    assert!(!i.race.running);
    let wanted = neelab::bench::config::resolve(&winner).unwrap().settings(&i.wanted_a);
    assert_eq!(i.wanted_a, wanted);
    step_until(&mut i, "A renders the winner", |i| {
        i.a.settings().integrator == wanted.integrator && i.a.totals().pixel_samples > 0
    });
    assert_eq!(i.a.device().validation_error_count(), 0);
}

/// A new view shows the whole image at once (docs/inspector.md, "First full frame"): while A's
/// first sample goes band by band, a 1/8-size preview has a whole sample after one frame;
/// once A's sample is complete, A is shown again; a moved camera brings the preview back.
#[test]
fn a_new_view_is_shown_whole_by_the_preview() {
    let mut i =
        inspector(RenderSettings { width: 512, height: 512, ..settings(1 << 20) }, ShaderSources::default(), None);
    i.step(Duration::from_millis(1)).unwrap();
    assert_eq!(i.a.totals().spp, 0, "A's first sample takes many frames at this budget");
    let preview = i.preview().expect("the preview after one frame");
    assert_eq!((preview.settings().width, preview.settings().height), (64, 64));
    assert_eq!(preview.totals().pixel_samples, 64 * 64 * preview.totals().spp as u64, "whole samples only");
    assert!(preview.image().unwrap().mean()[0] > 0.0);
    assert_eq!(i.displayed().settings().width, 64);
    assert!(i.first_full_frame.is_some());
    step_until(&mut i, "A's first sample", |i| i.a.totals().spp > 0);
    assert!(i.preview().is_none());
    assert_eq!(i.displayed().settings().width, 512);
    i.camera.orbit(30.0, 0.0);
    i.step(Duration::from_millis(1)).unwrap();
    assert_eq!(i.a.totals().spp, 0);
    assert!(i.preview().is_some(), "a new view: the preview again");
    assert_eq!(i.a.device().validation_error_count(), 0);
}
