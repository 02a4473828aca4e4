//! AOVs: both decompositions reconstruct beauty for every integrator, the MIS audit is zero
//! (and catches a planted pdf bug), `nee+bsdf` layers equal their unweighted twins, and the
//! EXR holds every layer under its name.
mod common;

use common::*;
use neelab::render::{Aov, AovLayer, Integrator, OffsetMode, RenderSettings, Renderer, ShadowEnd, TriangleSampling};
use neelab::scene::Scene;
use neelab::shaders::ShaderSources;

fn render_aovs(scene: &Scene, settings: RenderSettings) -> Vec<AovLayer> {
    let device = device();
    let mut r =
        Renderer::new(&device, scene, RenderSettings { aovs: Aov::ALL.to_vec(), ..settings }, ShaderSources::default())
            .unwrap();
    while !r.is_complete() {
        r.render_pass().unwrap();
    }
    assert_eq!(r.totals().nonfinite_samples, 0);
    assert_eq!(device.validation_error_count(), 0, "{:?}", device.validation().map(|v| v.messages()));
    r.aov_layers().unwrap()
}

fn layer(layers: &[AovLayer], aov: Aov) -> &AovLayer {
    layers.iter().find(|l| l.aov == aov).unwrap_or_else(|| panic!("no {} layer", aov.name()))
}

/// |a − Σ parts| within f32 rounding of the sums (beauty is a Welford mean, parts are sums / n).
fn assert_sum(layers: &[AovLayer], total: Aov, parts: &[Aov], what: &str) {
    let t = layer(layers, total);
    for (i, p) in t.pixels.iter().enumerate() {
        for (c, &total) in p.iter().enumerate().take(3) {
            let sum: f32 = parts.iter().map(|a| layer(layers, *a).pixels[i][c]).sum();
            let scale = total
                .abs()
                .max(parts.iter().map(|a| layer(layers, *a).pixels[i][c].abs()).fold(0.0, f32::max))
                .max(1e-3);
            assert!((total - sum).abs() <= 1e-4 * scale, "{what}: pixel {i} channel {c}: {total} vs Σ {sum}");
        }
    }
}

#[test]
fn decompositions_reconstruct_beauty_and_the_audit_is_zero() {
    // Area lights, a mirror, and an environment map with a sun (escaped paths).
    for scene in [Scene::load_default().unwrap(), suite_scene("mirror"), suite_scene("sun")] {
        for integrator in Integrator::ALL {
            for triangle_sampling in [TriangleSampling::Area, TriangleSampling::SolidAngle] {
                let s = RenderSettings {
                    width: 20,
                    height: 20,
                    spp: 6,
                    max_bounces: 5,
                    integrator,
                    triangle_sampling,
                    ..Default::default()
                };
                let layers = render_aovs(&scene, s);
                let what = format!("{} {triangle_sampling:?} {}", integrator.name(), scene.name);
                assert_sum(
                    &layers,
                    Aov::Beauty,
                    &[Aov::Emission, Aov::Nee, Aov::BsdfHit],
                    &format!("{what}: emission + nee + bsdf_hit"),
                );
                assert_sum(
                    &layers,
                    Aov::Beauty,
                    &[Aov::Emission, Aov::Direct, Aov::Indirect],
                    &format!("{what}: emission + direct + indirect"),
                );
                assert_sum(
                    &layers,
                    Aov::Beauty,
                    &[Aov::Emission, Aov::Bounce1, Aov::Bounce2, Aov::Bounce3Plus],
                    &format!("{what}: emission + bounce1 + bounce2 + bounce3plus"),
                );
                let audit = layer(&layers, Aov::MisAudit);
                let worst = audit.pixels.iter().map(|p| p[1]).fold(0.0f32, f32::max);
                assert!(worst < 1e-5, "{what}: MIS audit max {worst}");
                if integrator == Integrator::NeeBsdf {
                    assert_eq!(layer(&layers, Aov::Nee).pixels, layer(&layers, Aov::NeeUnweighted).pixels, "{what}");
                    assert_eq!(
                        layer(&layers, Aov::BsdfHit).pixels,
                        layer(&layers, Aov::BsdfHitUnweighted).pixels,
                        "{what}"
                    );
                }
                if integrator == Integrator::Bsdf {
                    assert!(
                        layer(&layers, Aov::Nee).pixels.iter().all(|p| *p == [0.0; 4]),
                        "bsdf makes no NEE contributions"
                    );
                }
                assert!(layer(&layers, Aov::NanInf).pixels.iter().all(|p| p[0] == 0.0));
                assert!(layer(&layers, Aov::Spp).pixels.iter().all(|p| p[0] == 6.0));
            }
        }
    }
}

#[test]
fn the_mis_audit_catches_an_inconsistent_light_pdf() {
    let scene = Scene::load_default().unwrap();
    let s = RenderSettings {
        width: 16,
        height: 16,
        spp: 4,
        max_bounces: 2,
        debug_light_pdf_scale: 1.01,
        ..Default::default()
    };
    let layers = render_aovs(&scene, s);
    let worst = layer(&layers, Aov::MisAudit).pixels.iter().map(|p| p[1]).fold(0.0f32, f32::max);
    assert!(worst > 1e-4, "a 1% wrong light pdf on the BSDF side must show in the audit: {worst}");
}

#[test]
fn nee_integrator_discards_bsdf_hits_but_reports_them_unweighted() {
    let scene = Scene::load_default().unwrap();
    let layers = render_aovs(
        &scene,
        RenderSettings { width: 16, height: 16, spp: 4, integrator: Integrator::Nee, ..Default::default() },
    );
    assert!(layer(&layers, Aov::BsdfHit).pixels.iter().all(|p| p[..3] == [0.0; 3]));
    assert!(
        layer(&layers, Aov::BsdfHitUnweighted).pixels.iter().any(|p| p[0] > 0.0),
        "the discarded energy is visible"
    );
}

#[test]
fn exr_holds_every_layer_by_name_and_pngs_are_written() {
    let dir = tempfile::tempdir().unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_neelab"))
        .current_dir(dir.path())
        .args([
            "render",
            "--spp",
            "2",
            "--width",
            "12",
            "--height",
            "10",
            "--aov",
            "all",
            "--aov-png",
            "pngs",
            "-o",
            "a.exr",
            "-q",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (w, h, channels) = neelab::output::read_exr_channels(&dir.path().join("a.exr")).unwrap();
    assert_eq!((w, h), (12, 10));
    let names: Vec<&str> = channels.iter().map(|c| c.0.as_str()).collect();
    for n in ["R", "G", "B"] {
        assert!(names.contains(&n), "beauty channel {n}");
    }
    let mut expected = 3;
    for aov in Aov::ALL.iter().filter(|a| **a != Aov::Beauty) {
        for suffix in ["R", "G", "B", "A"].iter().take(aov.channels()) {
            let name = format!("{}.{suffix}", aov.name());
            assert!(names.contains(&name.as_str()), "missing channel {name}");
            expected += 1;
        }
    }
    assert_eq!(channels.len(), expected, "{names:?}");
    for aov in Aov::ALL {
        let png = dir.path().join("pngs").join(format!("{}.png", aov.name()));
        assert!(png.exists(), "{}", png.display());
    }
    // An unknown AOV is a clear error.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_neelab"))
        .current_dir(dir.path())
        .args(["render", "--aov", "nee,beuty", "--spp", "1", "--width", "4", "--height", "4"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("beuty"));
}

#[test]
fn aovs_do_not_change_beauty() {
    let scene = Scene::load_default().unwrap();
    let s = RenderSettings { width: 16, height: 16, spp: 4, ..Default::default() };
    let (plain, _) = render(&scene, s.clone());
    let with = render_aovs(&scene, s);
    for (a, b) in plain.pixels.iter().zip(&layer(&with, Aov::Beauty).pixels) {
        for c in 0..3 {
            assert!((a[c] - b[c]).abs() <= 1e-5 * a[c].abs().max(1.0), "{a:?} vs {b:?}");
        }
    }
}

/// Per-light statistics add up to the `nee` layer, and selection frequencies follow the pmf.
#[test]
fn light_statistics_match_the_nee_layer_and_the_pmf() {
    use neelab::lights::{LightList, LightSamplerKind, ShadingContext};
    let scene = suite_scene("mirror");
    let device = device();
    assert!(device.info.float_atomic_add, "lavapipe and current GPUs have float atomics");
    let (w, h, spp) = (24u32, 24u32, 16u32);
    let s = RenderSettings {
        width: w,
        height: h,
        spp,
        max_bounces: 3,
        light_stats: true,
        aovs: vec![Aov::Nee],
        ..Default::default()
    };
    let mut r = Renderer::new(&device, &scene, s, ShaderSources::default()).unwrap();
    while !r.is_complete() {
        r.render_pass().unwrap();
    }
    let stats = r.light_stats().unwrap();
    let nee = layer(&r.aov_layers().unwrap(), Aov::Nee).rgb();
    let lum = |p: &[f32; 3]| 0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64;
    let layer_total: f64 = nee.pixels.iter().map(lum).sum::<f64>() * spp as f64;
    let stats_total: f64 = stats.iter().map(|s| s.contribution as f64).sum();
    assert!(
        (layer_total - stats_total).abs() <= 1e-3 * layer_total,
        "Σ per-light {stats_total} vs nee layer {layer_total}"
    );
    let lights = LightList::build(&scene);
    let selection = lights.selection();
    let selections: f64 = stats.iter().map(|s| s.selections as f64).sum();
    for (i, st) in stats.iter().enumerate() {
        let p = selection.pmf(LightSamplerKind::Power, &ShadingContext::default(), i) as f64;
        let expected = selections * p;
        assert!(
            (st.selections as f64 - expected).abs() < 5.0 * expected.sqrt().max(1.0),
            "light {i}: {} vs {expected}",
            st.selections
        );
        assert!(st.unoccluded <= st.selections);
    }
    assert_eq!(device.validation_error_count(), 0);
}

/// `shadow_class` makes the classic shadow-ray mistakes visible: with the relative end and
/// t_max ε = 0 shadow rays run into the light's own triangle, and with a fixed offset of 0 they
/// hit the shading point's own triangle; with the defaults (error-bound origins, exact ends)
/// neither happens.
#[test]
fn shadow_class_shows_self_intersection_and_tmax_overshoot() {
    let scene = Scene::load_default().unwrap();
    let fraction = |s: RenderSettings, class: usize| {
        let layers = render_aovs(&scene, RenderSettings { width: 24, height: 24, spp: 4, max_bounces: 1, ..s });
        let l = layer(&layers, Aov::ShadowClass);
        l.pixels.iter().map(|p| p[class] as f64).sum::<f64>() / l.pixels.len() as f64
    };
    let defaults = RenderSettings::default();
    assert_eq!(fraction(defaults.clone(), 0), 0.0, "no self-intersection with the default offset");
    assert_eq!(fraction(defaults.clone(), 1), 0.0, "no t_max overshoot with the default ε");
    let relative = RenderSettings { shadow_end: ShadowEnd::Relative, tmax_epsilon: 0.0, ..defaults.clone() };
    let overshoot = fraction(relative, 1);
    assert!(overshoot > 0.05, "t_max = distance: shadow rays hit the light itself ({overshoot})");
    let self_hits = fraction(RenderSettings { offset_mode: OffsetMode::Fixed, ray_offset: 0.0, ..defaults }, 0);
    assert!(self_hits > 0.01, "no offset: shadow rays hit their own triangle ({self_hits})");
}

/// NEE splitting (`light_samples` N, `light_samples_depth` D): the techniques still sum to
/// beauty, the MIS audit (the N-sample light density on both sides) stays 0, and a planted
/// 10 % light-pdf error on the BSDF-hit side still shows in it. Seeds 1 and 2 at N = 1 found
/// environment samples at a texel's edge whose pdf was the sampled texel's while the direction
/// landed in the (dark) neighbour: audit 0.9 before `sample_environment` took the density
/// where the direction lands.
#[test]
fn nee_splitting_keeps_the_decompositions_and_a_zero_audit() {
    for scene in [Scene::load_default().unwrap(), suite_scene("sun")] {
        for (light_samples, light_samples_depth, seed) in [(1, 0, 1), (1, 0, 2), (3, 0, 0), (4, 1, 0)] {
            let what = format!("{} N={light_samples} D={light_samples_depth} seed {seed}", scene.source.display());
            let s = RenderSettings {
                width: 16,
                height: 16,
                spp: 4,
                max_bounces: 4,
                light_samples,
                light_samples_depth,
                seed,
                ..Default::default()
            };
            let layers = render_aovs(&scene, s.clone());
            assert_sum(&layers, Aov::Beauty, &[Aov::Emission, Aov::Nee, Aov::BsdfHit], &what);
            let worst = layer(&layers, Aov::MisAudit).pixels.iter().map(|p| p[1]).fold(0.0f32, f32::max);
            assert!(worst < 1e-5, "{what}: MIS audit max {worst}");
            let planted = render_aovs(&scene, RenderSettings { debug_light_pdf_scale: 1.1, ..s });
            let worst = layer(&planted, Aov::MisAudit).pixels.iter().map(|p| p[1]).fold(0.0f32, f32::max);
            assert!(worst > 1e-4, "{what}: the planted error must show: {worst}");
        }
    }
}
