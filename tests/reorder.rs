//! The ray-reordering measurement (`Renderer::reorder_benchmark`, the bench's ceiling): the
//! sorted wave is the same rays as the integrator-ordered one — same count, same hits — and
//! a sort that loses rays is caught. Timings are the bench's business, not a test's.
mod common;

use common::*;
use neelab::render::{CoherenceKey, RenderSettings, Renderer};
use neelab::scene::Scene;
use neelab::shaders::ShaderSources;

fn measure(
    scene: &Scene,
    shaders: ShaderSources,
    key: CoherenceKey,
    key_bits: u32,
    samples: u32,
) -> Result<(u64, u64), String> {
    let device = device();
    if !device.info.ray_query {
        eprintln!("skipped: no VK_KHR_ray_query");
        return Ok((0, 0));
    }
    let settings = RenderSettings { width: 24, height: 20, spp: 4, ..Default::default() };
    let mut r = Renderer::new(&device, scene, settings, shaders).unwrap();
    let m = r.reorder_benchmark(key, key_bits, samples, scene.bounds(), 2).map_err(|e| e.to_string())?;
    assert_eq!(device.validation_error_count(), 0, "validation: {:?}", device.validation().map(|v| v.messages()));
    assert!(m.ordered_rays_per_second() > 0.0 && m.sorted_rays_per_second() > 0.0 && m.net_rays_per_second() > 0.0);
    assert!(m.net_rays_per_second() <= m.sorted_rays_per_second());
    Ok((m.wave, m.rays))
}

#[test]
fn the_sorted_wave_traces_the_same_rays() {
    // A closed box: every camera ray hits, so every one of the wave's rays is traced.
    let dir = tempfile::tempdir().unwrap();
    let closed = Scene::load(&closed_box_scene(dir.path(), 0.5, 1.0)).unwrap();
    for key in CoherenceKey::ALL {
        for (key_bits, samples) in [(16, 1), (10, 3)] {
            let (wave, rays) = measure(&closed, ShaderSources::default(), key, key_bits, samples).unwrap();
            if wave > 0 {
                assert_eq!(wave, 24 * 20 * samples as u64, "{}", key.name());
                assert_eq!(rays, wave, "{}: every camera ray of the closed box hits", key.name());
            }
        }
    }
    // The default Cornell box is open to the camera: the rays that escape queue no bounce.
    let open = Scene::load_default().unwrap();
    let (wave, rays) = measure(&open, ShaderSources::default(), CoherenceKey::OriginFirst, 12, 2).unwrap();
    assert!(wave == 0 || (rays > 0 && rays < wave), "{rays} of {wave}");
}

/// A scatter that sends two rays of a key to one slot (a lost ray and a stale one) must fail
/// the measurement's own check.
#[test]
fn a_planted_broken_sort_is_caught() {
    let dir = tempfile::tempdir().unwrap();
    plant_in_shader_copy(
        dir.path(),
        "reorder_bench.comp.glsl",
        "sorted.v[atomicAdd(bins.v[keys.v[i]], 1u)] = rays.v[i];",
        "sorted.v[bins.v[keys.v[i]]] = rays.v[i];",
    );
    let shaders = ShaderSources::from_dir(dir.path()).unwrap();
    match measure(&Scene::load_default().unwrap(), shaders, CoherenceKey::DirectionFirst, 16, 2) {
        Ok((0, 0)) => {} // no ray queries on this device
        Ok(m) => panic!("a broken sort went unnoticed: {m:?}"),
        Err(e) => assert!(e.contains("lost or repeated"), "{e}"),
    }
}
