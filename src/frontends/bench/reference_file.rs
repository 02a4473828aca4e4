//! References rendered elsewhere (`cargo xtask bench --reference-dir DIR`; docs/cluster.md):
//! `DIR/<scene>.exr`, the ranges of a render merged by `neelab merge` (or a single range), read
//! only after its header says it is a reference for this scene and these settings. A bench
//! reference has to be a render of the same image (scene content, size, camera, bounces), by
//! an unbiased estimator, with independent samples — the bench subtracts the reference's own
//! error, estimated as its per-pixel variance / spp, which only independent samples make
//! right (docs/benchmarks.md, "Benchmarks": the measurement).
use crate::output::merge;
use crate::output::Image;
use crate::render::RenderSettings;
use crate::scene::{Camera, Scene};
use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::path::Path;

/// The settings keys that decide the image a render converges to (not how fast).
const IMAGE_KEYS: &[&str] = &["width", "height", "max_bounces", "camera_from", "camera_to", "camera_up", "vfov"];

/// A reference read from a file: its mean, the variance of that mean per pixel, the samples
/// it holds and the seconds its ranges took.
pub struct FileReference {
    pub mean: Image,
    pub error: Image,
    pub samples: String,
    pub min_spp: f32,
    pub seconds: f64,
}

fn settings_map(text: &str) -> BTreeMap<&str, &str> {
    text.lines().filter_map(|l| l.split_once(" = ")).map(|(k, v)| (k.trim(), v.trim())).collect()
}

/// Reads `path` as the reference of `scene` rendered with `base` from `camera`, or says why it
/// is not one (naming the file and the field).
pub fn load(path: &Path, scene: &Scene, base: &RenderSettings, camera: &Camera) -> Result<FileReference> {
    let at = || format!("{}", path.display());
    let ((width, height, channels), header) = crate::output::read_exr_with_header(path)?;
    let header: BTreeMap<String, String> = header.into_iter().collect();
    let field = |key: &str| {
        header.get(key).map(String::as_str).with_context(|| {
            format!("{}: no {key} in its header: not a render of neelab's sample ranges (neelab render --shard, neelab merge)", at())
        })
    };
    let hash = format!("{:016x}", scene.content_hash());
    if field(merge::SCENE_HASH)? != hash {
        bail!(
            "{}: {} is {}, the bench scene's is {hash}: a reference of another scene (or of other files)",
            at(),
            merge::SCENE_HASH,
            field(merge::SCENE_HASH)?
        );
    }
    let theirs = field(merge::SETTINGS)?;
    let ours_text = crate::cli::keys::range_settings_text(base, camera);
    let (theirs, ours) = (settings_map(theirs), settings_map(&ours_text));
    for key in IMAGE_KEYS {
        if theirs.get(key) != ours.get(key) {
            bail!(
                "{}: {} has {key} = {}, the bench renders {key} = {}: a reference of another image",
                at(),
                merge::SETTINGS,
                theirs.get(key).unwrap_or(&"(none)"),
                ours.get(key).unwrap_or(&"(none)")
            );
        }
    }
    let integrator = theirs.get("integrator").copied().unwrap_or("");
    if !matches!(integrator, "\"mis\"" | "\"bsdf\"") {
        bail!(
            "{}: rendered with integrator = {integrator}: a reference needs an unbiased estimator (mis or bsdf)",
            at()
        );
    }
    if theirs.get("light_sampler") == Some(&"\"restir\"") && theirs.get("restir_mode") == Some(&"\"biased\"") {
        bail!("{}: rendered with biased ReSTIR: a reference needs an unbiased estimator", at());
    }
    if theirs.get("sampler") != Some(&"\"independent\"") {
        bail!(
            "{}: rendered with sampler = {}: the bench estimates a reference's own error as variance / spp, \
             which holds for independent samples only (render it with --sampler independent)",
            at(),
            theirs.get("sampler").unwrap_or(&"(none)")
        );
    }
    if (width, height) != (base.width, base.height) {
        bail!("{}: {width}×{height} pixels, the bench renders {}×{}", at(), base.width, base.height);
    }
    let get = |name: &str| {
        channels
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
            .with_context(|| format!("{}: no channel {name}", at()))
    };
    let (r, g, b) = (get("R")?, get("G")?, get("B")?);
    let spp = get("spp.R")?;
    let variance = [get("variance.R")?, get("variance.G")?, get("variance.B")?];
    let pixels = (width * height) as usize;
    let mean = Image { width, height, pixels: (0..pixels).map(|p| [r[p], g[p], b[p]]).collect() };
    let error = Image {
        width,
        height,
        pixels: (0..pixels)
            .map(|p| {
                let n = spp[p];
                if n > 0.0 {
                    [0, 1, 2].map(|c| variance[c][p] / n)
                } else {
                    [0.0; 3]
                }
            })
            .collect(),
    };
    Ok(FileReference {
        mean,
        error,
        samples: field(merge::SAMPLES)?.to_string(),
        min_spp: spp.iter().copied().fold(f32::INFINITY, f32::min),
        seconds: header.get(merge::RENDER_SECONDS).and_then(|s| s.parse().ok()).unwrap_or(0.0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::ranges::{range_channels, range_header};
    use crate::render::{Integrator, Renderer};
    use crate::sampling::sobol::SamplerKind;
    use crate::shaders::ShaderSources;
    use crate::vk::{Device, DeviceOptions};
    use std::path::PathBuf;

    /// Ranges 0..2 and 2..4 of `settings` rendered, merged by `neelab merge`'s code, written.
    fn merged_reference(dir: &Path, scene: &Scene, settings: &RenderSettings, name: &str) -> PathBuf {
        let mut options = DeviceOptions::from_env(None);
        options.validation = true;
        let device = Device::new(&options).unwrap();
        let mut paths = Vec::new();
        for (a, b) in [(0, 2), (2, 4)] {
            let s = RenderSettings {
                first_sample: a,
                spp: b - a,
                aovs: vec![crate::render::aov::Aov::Spp, crate::render::aov::Aov::Variance],
                ..settings.clone()
            };
            let mut r = Renderer::new(&device, scene, s, ShaderSources::default()).unwrap();
            while !r.is_complete() {
                r.render_pass().unwrap();
            }
            let path = dir.join(format!("{name}-{a}.exr"));
            let write = crate::output::exr_channels_writer(
                settings.width,
                settings.height,
                range_channels(&r).unwrap(),
                range_header(scene, &r, &device.info.name),
            );
            write(&path).unwrap();
            paths.push(path);
        }
        assert_eq!(device.validation_error_count(), 0);
        let merged = merge::merge(&paths).unwrap();
        let path = dir.join(format!("{name}.exr"));
        (crate::output::exr_channels_writer(settings.width, settings.height, merged.channels, merged.header))(&path)
            .unwrap();
        path
    }

    #[test]
    fn merged_references_are_read_and_mismatches_refused() {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        let scene = Scene::load(&root.join("assets/scenes/cornell/cornell.toml")).unwrap();
        let camera = scene.camera_or_default();
        let base = RenderSettings {
            width: 12,
            height: 12,
            integrator: Integrator::Mis,
            sampler: SamplerKind::Independent,
            ..RenderSettings::default()
        };
        let dir = tempfile::tempdir().unwrap();
        let good = merged_reference(dir.path(), &scene, &base, "good");
        let r = load(&good, &scene, &base, &camera).unwrap();
        assert_eq!(r.samples, "0..4");
        assert_eq!(r.min_spp, 4.0);
        assert!(r.mean.pixels.iter().any(|p| p[1] > 0.0) && r.error.pixels.iter().any(|p| p[1] > 0.0));

        let refused = |path: &Path, base: &RenderSettings, scene: &Scene, needle: &str| {
            let e = load(path, scene, base, &camera).err().expect("refused").to_string();
            assert!(e.contains(needle) && e.contains(path.file_name().unwrap().to_str().unwrap()), "{e}");
        };
        refused(&good, &RenderSettings { width: 16, ..base.clone() }, &scene, "width");
        refused(&good, &RenderSettings { max_bounces: 3, ..base.clone() }, &scene, "max_bounces");
        let mut other = scene.clone();
        other.materials[0].base_color *= 0.5;
        refused(&good, &base, &other, merge::SCENE_HASH);
        let sobol = merged_reference(
            dir.path(),
            &scene,
            &RenderSettings { sampler: SamplerKind::Sobol, ..base.clone() },
            "sobol",
        );
        refused(&sobol, &base, &scene, "independent");
        let nee = merged_reference(
            dir.path(),
            &scene,
            &RenderSettings { integrator: Integrator::Nee, ..base.clone() },
            "nee",
        );
        refused(&nee, &base, &scene, "unbiased");
        let plain = dir.path().join("plain.exr");
        (crate::output::exr_writer(&r.mean))(&plain).unwrap();
        refused(&plain, &base, &scene, "not a render of neelab's sample ranges");
    }
}
