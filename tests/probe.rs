//! The path probe (`Renderer::probe`): it records exactly the samples the next pass takes,
//! leaves accumulation alone, and its events obey the MIS bookkeeping of each integrator —
//! the two weights of one direction add to 1 under `mis` and `nee`, to 2 under `nee+bsdf`
//! (double counting), and a planted light-pdf bug breaks the pair.
mod common;

use common::*;
use neelab::render::{Integrator, Probe, ProbeRequest, RenderSettings, Renderer};
use neelab::scene::Scene;
use neelab::shaders::ShaderSources;

const SIZE: u32 = 32;

fn settings(integrator: Integrator) -> RenderSettings {
    RenderSettings { width: SIZE, height: SIZE, spp: 4, max_bounces: 5, integrator, ..Default::default() }
}

/// A pixel of the default box whose camera ray hits the floor (y = 0), searched up the
/// centre column from the bottom row.
fn floor_pixel(r: &mut Renderer) -> (u32, u32) {
    for y in (0..SIZE).rev() {
        let p = r.probe(&ProbeRequest { x: SIZE / 2, y, detail_samples: 1, stat_samples: 1 }).unwrap();
        if let Some(pos) = p.samples[0].vertices.first().and_then(|v| v.position) {
            if pos[1].abs() < 1e-3 {
                return (SIZE / 2, y);
            }
        }
    }
    panic!("no floor pixel in the centre column");
}

fn probe_floor(integrator: Integrator, debug_light_pdf_scale: f32) -> Probe {
    let device = device();
    let scene = Scene::load_default().unwrap();
    let s = RenderSettings { debug_light_pdf_scale, ..settings(integrator) };
    let mut r = Renderer::new(&device, &scene, s, ShaderSources::default()).unwrap();
    let (x, y) = floor_pixel(&mut r);
    let p = r.probe(&ProbeRequest { x, y, detail_samples: 64, stat_samples: 256 }).unwrap();
    assert_eq!(device.validation_error_count(), 0, "{:?}", device.validation().map(|v| v.messages()));
    p
}

fn nee_events(p: &Probe) -> Vec<neelab::render::probe::NeeEvent> {
    p.samples.iter().flat_map(|s| s.vertices.iter().filter_map(|v| v.nee)).collect()
}

#[test]
fn mis_weights_of_one_direction_add_to_one() {
    let p = probe_floor(Integrator::Mis, 1.0);
    let events = nee_events(&p);
    assert!(events.len() >= 64, "every floor sample makes at least one NEE event, got {}", events.len());
    assert!(events.iter().any(|e| e.visible) && events.iter().any(|e| e.weight < 0.999), "real MIS weights");
    assert_eq!(p.weight_pair_violations(1e-4), Vec::new());
    // The camera hit the floor: its first vertex has a NEE event on the ceiling light (index
    // of one of the light's two triangles) with a positive pmf and pdfs.
    let first = p.samples[0].vertices[0].nee.expect("NEE at the floor");
    assert!(first.pmf > 0.0 && first.pdf_light_solid_angle > 0.0 && first.pdf_bsdf_solid_angle > 0.0);
    // The per-light totals saw every NEE selection of the 256 samples and the light's energy.
    let selections: u32 = p.lights.iter().map(|l| l.nee_selections).sum();
    assert!(selections >= 256, "{selections} selections");
    assert!(p.lights.iter().map(|l| l.contribution()).sum::<f32>() > 0.0);
}

#[test]
fn nee_alone_gives_the_bsdf_side_weight_zero() {
    let p = probe_floor(Integrator::Nee, 1.0);
    let events = nee_events(&p);
    assert!(!events.is_empty() && events.iter().all(|e| e.weight == 1.0 && e.weight_bsdf_side == 0.0));
    // Emitters found by BSDF rays after the camera vertex are counted with weight 0.
    let hits: Vec<_> = p.samples.iter().flat_map(|s| s.vertices.iter().skip(1).filter_map(|v| v.emitter_hit)).collect();
    assert!(hits.iter().all(|h| h.weight == 0.0 && h.contribution == [0.0; 3]));
}

#[test]
fn double_counting_shows_as_two_weights_of_one() {
    let p = probe_floor(Integrator::NeeBsdf, 1.0);
    let events = nee_events(&p);
    assert!(!events.is_empty() && events.iter().all(|e| e.weight == 1.0 && e.weight_bsdf_side == 1.0));
    assert_eq!(p.weight_pair_violations(1e-4).len(), events.len(), "every pair sums to 2");
    // ...and the light is also counted when a BSDF ray finds it, with weight 1.
    let hits: Vec<_> = p
        .samples
        .iter()
        .flat_map(|s| s.vertices.iter().skip(1).filter_map(|v| v.emitter_hit))
        .filter(|h| h.light.is_some() && h.contribution.iter().any(|&c| c > 0.0))
        .collect();
    assert!(!hits.is_empty(), "some BSDF ray of 64 samples finds the light");
    assert!(hits.iter().all(|h| h.weight == 1.0));
}

#[test]
fn a_planted_light_pdf_bug_breaks_the_pair() {
    let p = probe_floor(Integrator::Mis, 2.0);
    let bad = p.weight_pair_violations(1e-4);
    assert!(bad.len() * 2 > nee_events(&p).len(), "most pairs are off: {} of {}", bad.len(), nee_events(&p).len());
}

/// The probe shows the samples the next pass takes — the same random numbers, so the same
/// radiance — and does not disturb accumulation.
#[test]
fn the_probe_sees_the_next_samples_and_leaves_accumulation_alone() {
    let device = device();
    let scene = Scene::load_default().unwrap();
    // One sample per pass: the probe's samples are the next pass's.
    let one_per_pass = RenderSettings { samples_per_pass: Some(1), ..settings(Integrator::Mis) };
    let mut r = Renderer::new(&device, &scene, one_per_pass, ShaderSources::default()).unwrap();
    r.render_pass().unwrap();
    let before = r.image().unwrap();
    let (x, y) = (SIZE / 2, SIZE - 4);
    let p = r.probe(&ProbeRequest { x, y, detail_samples: 1, stat_samples: 1 }).unwrap();
    assert_eq!(p.first_sample, 1);
    assert_eq!(r.image().unwrap(), before, "probing changed the accumulation");
    r.render_pass().unwrap();
    let after = r.image().unwrap();
    // mean after 2 samples = (sample0 + sample1) / 2, so sample1 = 2·after − before.
    let taken = after.pixel(x, y);
    let first = before.pixel(x, y);
    for c in 0..3 {
        let sample1 = 2.0 * taken[c] - first[c];
        let probed = p.samples[0].radiance[c];
        assert!(
            (sample1 - probed).abs() <= 1e-4 * probed.abs().max(1e-2),
            "channel {c}: probe {probed} vs accumulated {sample1}"
        );
    }
    // A band sweep in progress: rows above the cursor have taken one more sample.
    r.render_rows(4, 1).unwrap();
    assert_eq!(r.next_sample_index(0, 0), 3);
    assert_eq!(r.next_sample_index(0, 10), 2);
    assert!(r.probe(&ProbeRequest::at(SIZE, 0)).is_err(), "outside the image");
    assert_eq!(device.validation_error_count(), 0);
}
