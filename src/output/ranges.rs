//! The EXR of one sample range of a render (`neelab render --samples A..B`, `--shard K/N`):
//! every layer as a merge needs it (`output::merge`; docs/cluster.md).
use super::merge;
use crate::render::aov::{Aov, Normalization};
use crate::render::{RenderError, Renderer};
use crate::scene::Scene;

/// The header of a range's EXR (`output::merge`'s attributes): what identifies the render it
/// belongs to (version, scene content, settings with the camera, seed) and the samples it
/// holds — those rendered, `first_sample .. first_sample + spp taken`, so a range stopped
/// early (`--time-limit`) says so and a merge reports the gap.
pub fn range_header(scene: &Scene, renderer: &Renderer, device: &str) -> Vec<(String, String)> {
    let s = renderer.settings();
    let totals = renderer.totals();
    let (a, b) = (s.first_sample, s.first_sample + totals.spp);
    vec![
        (merge::VERSION.to_string(), env!("CARGO_PKG_VERSION").to_string()),
        (merge::SCENE_HASH.to_string(), format!("{:016x}", scene.content_hash())),
        (merge::SETTINGS.to_string(), crate::render::keys::range_settings_text(s, renderer.camera())),
        (merge::SAMPLES.to_string(), format!("{a}..{b}")),
        (merge::SEED.to_string(), s.seed.to_string()),
        (merge::DEVICE.to_string(), device.to_string()),
        (merge::RENDER_SECONDS.to_string(), format!("{}", totals.render_time.as_secs_f64())),
    ]
}

/// Every channel of the range's EXR: beauty `R`, `G`, `B`; each AOV layer as `<name>.R/G/B(/A)`
/// — the first-hit layers only where the range holds sample 0, which writes them; for each
/// layer that is a mean over its own events or a fraction of its own total, that count as
/// `<name>.N`; with `error_estimate`, half 0's mean and count as `half0.R/G/B/A`. The settings
/// must include `Aov::Spp` and `Aov::Variance` (what the merge weights and combines by).
pub fn range_channels(renderer: &Renderer) -> Result<Vec<(String, Vec<f32>)>, RenderError> {
    let image = renderer.image()?;
    let holds_sample_0 = renderer.settings().first_sample == 0;
    let mut out: Vec<(String, Vec<f32>)> =
        (0..3).map(|c| (["R", "G", "B"][c].to_string(), image.pixels.iter().map(|p| p[c]).collect())).collect();
    for layer in renderer.aov_layers()? {
        if layer.aov == Aov::Beauty || (layer.aov.normalization() == Normalization::FirstSample && !holds_sample_0) {
            continue;
        }
        for (c, suffix) in ["R", "G", "B", "A"].iter().enumerate().take(layer.aov.channels()) {
            out.push((format!("{}.{suffix}", layer.aov.name()), layer.pixels.iter().map(|p| p[c]).collect()));
        }
    }
    let crate::render::MergeData { counts, half } = renderer.merge_data()?;
    for (aov, n) in counts {
        out.push((format!("{}.N", aov.name()), n));
    }
    if let Some(half) = half {
        for (c, suffix) in ["R", "G", "B", "A"].iter().enumerate() {
            out.push((format!("half0.{suffix}"), half.iter().map(|p| p[c]).collect()));
        }
    }
    Ok(out)
}
