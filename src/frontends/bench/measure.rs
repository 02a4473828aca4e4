//! The bench's measurements: a reference (rendered and cached, or read from a merged file),
//! and one configuration's progressive render snapshotted at every power of two against it —
//! each optionally within a wall-clock allowance (`--budget`).
use super::analysis::{reference_noise, Point};
use super::reference_file;
use crate::hash::Fnv1a;
use crate::lights::LightSamplerKind;
use crate::output::{exr_channels_writer, read_exr_with_header, Image};
use crate::render::{Integrator, RenderSettings, Renderer, RestirSettings, TriangleSampling};
use crate::sampling::sobol::SamplerKind;
use crate::scene::Scene;
use crate::shaders::ShaderSources;
use crate::stats::{flip, ratio_with_error, rel_mse};
use crate::vk::Device;
use anyhow::Result;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// A reference: mean and per-pixel variance of the mean, and where it came from.
pub struct Reference {
    pub mean: Image,
    pub error: Image,
    /// Seconds it took to render (0 when read from the cache).
    pub seconds: f64,
    /// What the report says about it (JSON: spp, the estimator or the file, whether cached).
    pub about: Value,
}

/// One scene on the device for a bench: uploaded once (its acceleration structures built
/// once), with every shader variant its renders will use compiled — in parallel, one thread
/// per core — and run once before any of them is timed, so a budget pays for rendering, not
/// for compiling.
/// Every render of the scene is a renderer sharing it (`Renderer::sharing`).
pub struct BenchScene {
    prototype: Renderer,
    /// Seconds the upload and the compiles took (the budget's accounting reports them).
    pub setup_seconds: f64,
    pub variants: usize,
}

impl BenchScene {
    /// `scene` with the variants of every settings in `renders` compiled.
    pub fn new(
        device: &Arc<Device>,
        scene: &Scene,
        base: &RenderSettings,
        renders: &[RenderSettings],
    ) -> Result<BenchScene> {
        let start = Instant::now();
        let small = RenderSettings { width: 1, height: 1, aovs: Vec::new(), ..base.clone() };
        let mut prototype = Renderer::new(device, scene, small, ShaderSources::default())?;
        let mut builds = Vec::new();
        for settings in renders {
            if let Some(build) = prototype.pipeline_build(settings) {
                if !builds.iter().any(|b: &crate::render::PipelineBuild| b.key() == build.key()) {
                    builds.push(build);
                }
            }
        }
        let variants = builds.len();
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).max(1);
        let mut built = Vec::new();
        while !builds.is_empty() {
            let batch: Vec<_> = builds.drain(..threads.min(builds.len())).collect();
            let handles: Vec<_> = batch.into_iter().map(|b| std::thread::spawn(move || b.run())).collect();
            for h in handles {
                built.push(h.join().map_err(|_| anyhow::anyhow!("a shader build thread panicked"))??);
            }
        }
        for b in built {
            prototype.install_pipeline(b)?;
        }
        // lavapipe compiles a pipeline's machine code at its first dispatch, on its queue
        // thread (LLVM; seen taking 38 s for ReSTIR's kernels, less when Mesa's disk cache
        // has them): one pass of a 1×1 image per render takes that here, not inside a timed
        // series. The series share these pipeline objects, so the code is compiled once.
        for settings in renders {
            let tiny = RenderSettings { width: 1, height: 1, spp: 1, aovs: Vec::new(), ..settings.clone() };
            prototype.sharing(tiny)?.render_pass()?;
        }
        Ok(BenchScene { prototype, setup_seconds: start.elapsed().as_secs_f64(), variants })
    }

    /// A renderer of the scene with `settings` (its variant compiled already, if it was among
    /// the renders given to `new`).
    pub fn renderer(&self, settings: RenderSettings) -> Result<Renderer> {
        Ok(self.prototype.sharing(settings)?)
    }
}

impl Reference {
    /// The relMSE a perfect image would show against it (`analysis::reference_noise`).
    pub fn noise(&self) -> f64 {
        reference_noise(&self.mean, &self.error)
    }
}

/// The estimator a bench reference is rendered with, for `base`'s image: `mis` (unbiased, and
/// fine with small lights and glossy surfaces alike) with the light tree — with 100k lights a
/// `power` reference came out 22 % dark on many_rooms_100k, missing most of the light of the
/// lights nearest each point (the tree and ReSTIR were then flagged "biased" against it); the
/// tree gives every light that can reach a point a share — and the independent sampler: the
/// reference's own error is then its per-pixel variance / spp, which the bench subtracts
/// (with Sobol that estimate would be too large, and subtracting it would flatter every
/// configuration). `triangle_sampling` is the one choice left (`pick_reference_estimator`).
pub fn reference_settings(base: &RenderSettings, spp: u32, triangle_sampling: TriangleSampling) -> RenderSettings {
    RenderSettings {
        spp,
        seed: 4242,
        samples_per_pass: Some(16),
        integrator: Integrator::Mis,
        sampler: SamplerKind::Independent,
        light_sampler: LightSamplerKind::Tree,
        triangle_sampling,
        // (not ReSTIR: its settings are left out of the cache key)
        restir: RestirSettings::default(),
        error_estimate: false,
        aovs: Vec::new(),
        ..base.clone()
    }
}

/// Which triangle sampling renders the reference best: each candidate (`mis` · tree ·
/// independent, by area and by solid angle) rendered for `seconds` with the error estimate,
/// ranked by estimated relMSE × seconds (Veach's inverse efficiency). The estimate cannot see
/// samples not drawn, so the candidates are only those whose light selection starves no light
/// (the tree): what is left to choose is how points on a light are drawn, where the estimate is
/// reliable. Returns the winner and what the pilot measured.
pub fn pick_reference_estimator(
    scene: &BenchScene,
    base: &RenderSettings,
    seconds: f64,
) -> Result<(TriangleSampling, Value)> {
    let mut best: Option<(TriangleSampling, f64)> = None;
    let mut measured = Vec::new();
    for ts in [TriangleSampling::Area, TriangleSampling::SolidAngle] {
        let mut r = scene.renderer(pilot_settings(base, ts))?;
        let start = Instant::now();
        while r.totals().spp < 8 || start.elapsed().as_secs_f64() < seconds {
            let next = r.totals().spp.max(1);
            r.render_rows(r.settings().height, next)?;
        }
        let t = r.totals();
        let estimate = r.error_estimate()?.map(|e| e.rel_mse).unwrap_or(f64::INFINITY);
        let render_seconds = t.render_time.as_secs_f64();
        let inverse_efficiency = estimate * render_seconds;
        measured.push(json!({
            "triangle_sampling": crate::cli::keys::value_name(ts),
            "spp": t.spp,
            "seconds": render_seconds,
            "estimated_rel_mse": estimate,
            "estimated_rel_mse_seconds": inverse_efficiency,
        }));
        if best.is_none_or(|(_, b)| inverse_efficiency < b) {
            best = Some((ts, inverse_efficiency));
        }
    }
    let (winner, _) = best.expect("two candidates");
    Ok((winner, json!({ "candidates": measured, "picked": crate::cli::keys::value_name(winner) })))
}

/// What the pilot renders for one candidate.
pub fn pilot_settings(base: &RenderSettings, triangle_sampling: TriangleSampling) -> RenderSettings {
    RenderSettings {
        error_estimate: true,
        samples_per_pass: Some(1),
        ..reference_settings(base, 1 << 20, triangle_sampling)
    }
}

/// A rendered reference has at least this many spp (or its target, if lower), whatever the
/// budget: below it, its own noise — and the fireflies its variance estimate has not seen yet
/// — would be the measurement.
pub const REFERENCE_MIN_SPP: u32 = 256;

/// The cache key of a rendered reference: what the image depends on — the scene's content,
/// the reference settings (its spp included), the shaders, the version.
pub fn cache_key(scene: &Scene, settings: &RenderSettings) -> u64 {
    let mut h = Fnv1a::default();
    h.eat(env!("CARGO_PKG_VERSION").as_bytes());
    h.eat(&scene.content_hash().to_le_bytes());
    h.eat(&ShaderSources::default().content_hash().to_le_bytes());
    h.eat(format!("{settings:?}").as_bytes());
    h.finish()
}

const REFERENCE_SPP_ATTRIBUTE: &str = "neelab_reference_spp";

/// The cached reference at `path`, if there is a readable one: (mean, error, spp).
fn read_cached(path: &Path) -> Option<(Image, Image, u32)> {
    let ((width, height, channels), header) = read_exr_with_header(path).ok()?;
    let get = |layer: &str| -> Option<Image> {
        let c = |ch: &str| channels.iter().find(|(n, _)| *n == format!("{layer}{ch}")).map(|(_, v)| v);
        let (r, g, b) = (c("R")?, c("G")?, c("B")?);
        Some(Image { width, height, pixels: r.iter().zip(g).zip(b).map(|((r, g), b)| [*r, *g, *b]).collect() })
    };
    let spp = header.iter().find(|(k, _)| k == REFERENCE_SPP_ATTRIBUTE)?.1.parse().ok()?;
    Some((get("")?, get("error.")?, spp))
}

fn write_cached(path: &Path, mean: &Image, error: &Image, spp: u32) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let channel = |img: &Image, c: usize| img.pixels.iter().map(|p| p[c]).collect::<Vec<f32>>();
    let mut channels = Vec::new();
    for (c, name) in ["R", "G", "B"].iter().enumerate() {
        channels.push((name.to_string(), channel(mean, c)));
        channels.push((format!("error.{name}"), channel(error, c)));
    }
    let header = vec![(REFERENCE_SPP_ATTRIBUTE.to_string(), spp.to_string())];
    crate::output::write_atomically(path, exr_channels_writer(mean.width, mean.height, channels, header))?;
    Ok(())
}

/// A reference rendered with `settings` (`reference_settings`), read from `cache` when it is
/// there. `seconds`: stop after that much wall-clock time instead of at `settings.spp` (the
/// budget's share; the cached file then holds what was reached, and says how many samples).
pub fn rendered_reference(
    bench_scene: &BenchScene,
    cache: &Path,
    name: &str,
    scene: &Scene,
    settings: RenderSettings,
    seconds: Option<f64>,
    expected_spp: Option<f64>,
) -> Result<Reference> {
    let key = cache_key(scene, &settings);
    let budget_tag = if seconds.is_some() { "-budget" } else { "" };
    let path: PathBuf = cache
        .join(format!("{name}-{}x{}-{}spp{budget_tag}-{key:016x}.exr", settings.width, settings.height, settings.spp));
    let estimator = json!({
        "integrator": "mis",
        "light_sampler": "tree",
        "triangle_sampling": crate::cli::keys::value_name(settings.triangle_sampling),
        "sampler": "independent",
    });
    // A budget's reference holds what its run reached: a later run takes it only if it has at
    // least half the samples this run's share would reach (`expected_spp`, from the pilot's
    // rate), so a short run's reference does not stand in for a long run's.
    let enough = |spp: u32| spp >= settings.spp || expected_spp.is_none_or(|e| spp as f64 >= 0.5 * e);
    if let Some((mean, error, spp)) = read_cached(&path).filter(|c| enough(c.2)) {
        eprintln!("  reference from cache: {} ({spp} spp)", path.display());
        let about = json!({ "spp": spp, "estimator": estimator, "cached": path.display().to_string() });
        return Ok(Reference { mean, error, seconds: 0.0, about });
    }
    let start = Instant::now();
    let mut r = bench_scene.renderer(settings)?;
    let floor = REFERENCE_MIN_SPP.min(r.settings().spp);
    while !r.is_complete() && seconds.is_none_or(|s| r.totals().spp < floor || start.elapsed().as_secs_f64() < s) {
        r.render_pass()?;
    }
    let (mean, error) = r.mean_and_error()?;
    let spp = r.totals().spp;
    write_cached(&path, &mean, &error, spp)?;
    let elapsed = start.elapsed().as_secs_f64();
    let about = json!({ "spp": spp, "estimator": estimator, "cached": Value::Null });
    Ok(Reference { mean, error, seconds: elapsed, about })
}

/// A reference read from a file (`neelab merge`'s output), checked against the scene and the
/// bench's settings by `reference_file::load`.
pub fn file_reference(path: &Path, scene: &Scene, base: &RenderSettings) -> Result<Reference> {
    let f = reference_file::load(path, scene, base, &scene.camera_or_default())?;
    eprintln!("  reference from {}: samples {} (at least {} per pixel)", path.display(), f.samples, f.min_spp);
    let about = json!({ "file": path.display().to_string(), "samples": f.samples, "min_spp": f.min_spp });
    Ok(Reference { mean: f.mean, error: f.error, seconds: f.seconds, about })
}

/// What a series renders for `settings` (one sample per launch; passes double the count).
pub fn series_settings(settings: RenderSettings) -> RenderSettings {
    RenderSettings { samples_per_pass: Some(1), ..settings }
}

/// One configuration's progressive render, snapshotted at 1, 2, 4, … spp up to
/// `settings.spp`: each snapshot's device time and its errors against `reference`. With
/// `seconds`, the series also stops before a doubling that would take it past that much wall
/// clock (renderer creation and warm-up included) — but not before 8 spp, the least the
/// slope fit needs. Returns the snapshots and the rays per second.
pub fn series(
    scene: &BenchScene,
    settings: RenderSettings,
    reference: &Reference,
    seconds: Option<f64>,
) -> Result<(Vec<Point>, f64)> {
    let start = Instant::now();
    let max_spp = settings.spp;
    let mut r = scene.renderer(series_settings(settings))?;
    // Warm up (the first launch may pay for code the driver compiles lazily), then start over.
    r.render_pass()?;
    r.reset()?;
    let mut points = Vec::new();
    let height = r.settings().height;
    let noise = reference.noise();
    while !r.is_complete() {
        // Passes double the sample count: snapshots at 1, 2, 4, … spp, few launches.
        let next = r.totals().spp.max(1).min(max_spp - r.totals().spp);
        if let Some(limit) = seconds {
            // The next pass takes about as long as every pass so far (it doubles the samples).
            let predicted = r.totals().render_time.as_secs_f64() * next as f64 / r.totals().spp.max(1) as f64;
            if r.totals().spp >= 8 && start.elapsed().as_secs_f64() + predicted > limit {
                break;
            }
        }
        r.render_rows(height, next)?;
        let t = r.totals();
        let (mean, error) = r.mean_and_error()?;
        let (ratio, ratio_se) =
            ratio_with_error(&mean, &error, &reference.mean, &reference.error).unwrap_or((f64::NAN, f64::NAN));
        let gpu = t.gpu_time.as_secs_f64();
        let raw = rel_mse(&mean, &reference.mean);
        points.push(Point {
            spp: t.spp,
            seconds: if gpu > 0.0 { gpu } else { t.render_time.as_secs_f64() },
            wall_seconds: t.render_time.as_secs_f64(),
            // At least 1 % of the raw value: the correction must not make it vanish.
            rel_mse: (raw - noise).max(0.01 * raw),
            rel_mse_raw: raw,
            flip: flip(&mean, &reference.mean),
            ratio,
            ratio_se,
        });
    }
    let rays_per_second = r.totals().rays_traced as f64 / points.last().map_or(1.0, |p| p.seconds).max(1e-12);
    Ok((points, rays_per_second))
}
