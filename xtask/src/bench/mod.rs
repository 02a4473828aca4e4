//! `cargo xtask bench [--quick] [--out DIR] [--scenes a,b] [--configs a,b] [--size N] [--max-spp N]
//! [--reference-spp N] [--no-ceiling] [--no-scaling] [--set KEY=VALUE …] [--repeats N]
//! [--baseline LABEL]`: what accuracy costs in time. `--repeats` renders everything N times
//! (seeds 1…N) and adds each configuration's equal-time relMSE with its standard error and
//! its gain over the baseline with a 95 % interval (`repeats.rs`). `--set` takes the settings
//! keys of `neelab render --set` (docs/settings.md) and applies them to every render of
//! the run, references included (a parameter study, e.g. `--set restir_candidates=4`; the
//! report's header lists them).
//!
//! For every scene of the suite and every configuration (integrator × light sampler × triangle
//! sampling × MIS heuristic, where each matters), one progressive render is snapshotted at
//! 1, 2, 4, … spp: GPU time (timestamp queries) and wall clock, and against a cached high-spp
//! `mis` reference its relMSE (mean (x − ref)²/(ref² + 0.01)), FLIP, and the mean ratio with
//! its standard error (bias). Per scene: relMSE at equal time, time to 1e-2 and 1e-3,
//! efficiency against `bsdf`, the fitted slope (≈ −1 unbiased; a biased one is flagged with the
//! floor it stalls at), a sentence naming the winner; what scene specialisation and AOVs cost;
//! the platform's ceiling (trace-only kernels through the pipeline and ray queries, against the
//! full `mis` integrator's rays/s). Then scaling: triangles 1k → 1M and emissive triangles
//! 1 → 100k. Output: `DIR/report.md`, `DIR/report.json` (every number), `DIR/<scene>.png`
//! (log-log relMSE against seconds, a curve per configuration). `--quick` keeps a subset.
mod analysis;
mod plot;
mod reference_file;
mod repeats;
mod textured_lights;

use analysis::{fit_slope, tail_slope, time_to, value_at_equal_time, verdict, Point, TimeTo, Verdict};
use anyhow::{bail, Context, Result};
use neelab::lights::LightSamplerKind;
use neelab::output::{read_exr_channels, write_exr_layers, Image};
use neelab::render::{
    Aov, Backend, Integrator, RenderSettings, Renderer, RestirMode, RestirSettings, TraceBackend, TraceKernel,
    TriangleSampling,
};
use neelab::sampling::mis::MisHeuristic;
use neelab::sampling::sobol::SamplerKind;
use neelab::scene::Scene;
use neelab::shaders::ShaderSources;
use neelab::stats::{ratio_with_error, rel_mse};
use neelab::vk::{Device, DeviceOptions};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

pub struct BenchOptions {
    pub quick: bool,
    pub out: Option<PathBuf>,
    pub scenes: Option<Vec<String>>,
    /// Only the configurations whose label contains one of these (`--configs`).
    pub configs: Option<Vec<String>>,
    pub size: Option<u32>,
    pub max_spp: Option<u32>,
    pub reference_spp: Option<u32>,
    /// `--reference-dir DIR`: references rendered elsewhere, `DIR/<scene>.exr` (merged sample
    /// ranges, `reference_file.rs`), used where present instead of rendering one.
    pub reference_dir: Option<PathBuf>,
    pub ceiling: bool,
    pub scaling: bool,
    /// `--set KEY=VALUE`, in order: settings keys applied to every scene's base settings.
    pub overrides: Vec<(String, String)>,
    /// `--repeats N`: every configuration rendered N times (seeds 1…N); the report adds each
    /// one's equal-time relMSE with its standard error and its gain over `baseline` with a
    /// 95 % interval (`repeats.rs`). The tables, plots and verdicts are the first repeat's.
    pub repeats: u32,
    /// `--baseline LABEL`: the configuration the repeats' gains are relative to.
    pub baseline: String,
}

impl BenchOptions {
    pub fn parse(args: &[String]) -> Result<BenchOptions> {
        let mut o = BenchOptions {
            quick: false,
            out: None,
            scenes: None,
            configs: None,
            size: None,
            max_spp: None,
            reference_spp: None,
            reference_dir: None,
            ceiling: true,
            scaling: true,
            overrides: Vec::new(),
            repeats: 1,
            baseline: DEFAULT_BASELINE.to_string(),
        };
        let mut it = args.iter();
        while let Some(a) = it.next() {
            let mut value = || it.next().with_context(|| format!("{a} needs a value"));
            match a.as_str() {
                "--quick" => o.quick = true,
                "--out" => o.out = Some(PathBuf::from(value()?)),
                "--scenes" => o.scenes = Some(value()?.split(',').map(str::to_string).collect()),
                "--configs" => o.configs = Some(value()?.split(',').map(str::to_string).collect()),
                "--size" => o.size = Some(value()?.parse()?),
                "--max-spp" => o.max_spp = Some(value()?.parse()?),
                "--reference-spp" => o.reference_spp = Some(value()?.parse()?),
                "--reference-dir" => o.reference_dir = Some(PathBuf::from(value()?)),
                "--no-ceiling" => o.ceiling = false,
                "--no-scaling" => o.scaling = false,
                "--repeats" => o.repeats = value()?.parse()?,
                "--baseline" => o.baseline = value()?.clone(),
                "--set" => o.overrides.push(neelab::cli::keys::split_assignment(value()?).map_err(anyhow::Error::msg)?),
                other => bail!(
                    "unknown bench option {other} (--quick --out DIR --scenes a,b --configs a,b --size N --max-spp N --reference-spp N --reference-dir DIR --no-ceiling --no-scaling --set KEY=VALUE --repeats N --baseline LABEL)"
                ),
            }
        }
        if o.repeats == 0 {
            bail!("--repeats must be at least 1");
        }
        // Every key checked before anything renders.
        o.apply_overrides(&mut RenderSettings::default())?;
        if let Some(m) = o.max_spp {
            if !m.is_power_of_two() {
                bail!("--max-spp must be a power of two, got {m}");
            }
        }
        Ok(o)
    }

    /// Applies the `--set` keys. Camera keys are refused: the bench's scenes keep their views.
    fn apply_overrides(&self, settings: &mut RenderSettings) -> Result<()> {
        for (key, value) in &self.overrides {
            let mut camera = neelab::cli::keys::CameraOverride::default();
            let known = neelab::cli::keys::apply_render_key(settings, &mut camera, key, value)
                .map_err(|e| anyhow::anyhow!("--set {key}={value}: {e}"))?;
            if !known || !camera.is_empty() {
                bail!("--set {key}={value}: not a render setting the bench can vary (docs/settings.md; camera keys are not)");
            }
        }
        Ok(())
    }

    fn size(&self) -> u32 {
        self.size.unwrap_or(if self.quick { 48 } else { 64 })
    }

    fn max_spp(&self) -> u32 {
        self.max_spp.unwrap_or(if self.quick { 32 } else { 256 })
    }

    fn reference_spp(&self) -> u32 {
        self.reference_spp.unwrap_or(if self.quick { 1024 } else { 4096 })
    }
}

/// What `--repeats`' gains are relative to: the "power" (NEE by the power sampler, MIS).
pub const DEFAULT_BASELINE: &str = "mis · power · area · power";

/// The bench suite: scenes of `assets/scenes/`, and the many-light rooms made at bench time
/// (`scenes::many_rooms`, written to `<out>/scenes/`).
pub const SCENES: &[&str] = &[
    "cornell",
    "glossy",
    "mirror",
    "glass",
    "textured",
    "sun",
    "grazing",
    "many_lights_1k",
    "touching_light",
    "divider",
    "many_rooms_1k",
    "many_rooms_10k",
    "many_rooms_100k",
];

/// `--quick`'s scenes: the default box, caustics through glass (where `nee` wins), the sky
/// (an environment map) and many lights (the light tree and ReSTIR) — one of each kind of
/// verdict, so that a quick run stays within about 5 minutes on 2 cores (thirteen scenes
/// with the 10k and 100k rooms took 12).
pub const QUICK_SCENES: &[&str] = &["cornell", "glass", "sun", "many_rooms_1k"];

/// The TOML of bench scene `name`: in `assets/scenes/`, or generated into `out/scenes/`
/// (`many_rooms_<N>k`; rewritten only when the generator's output changed).
pub fn scene_path(root: &Path, out: &Path, name: &str) -> Result<PathBuf> {
    // `many_rooms_<N>k`, or `many_rooms_<N>k_direct`: the same with direct light only
    // (max_bounces 1), where ReSTIR — a direct-light estimator — is all there is to compare.
    let (base, direct) = match name.strip_suffix("_direct") {
        Some(base) => (base, true),
        None => (name, false),
    };
    let count = base.strip_prefix("many_rooms_").and_then(|k| k.strip_suffix('k')).and_then(|k| k.parse::<u32>().ok());
    let Some(count) = count else {
        return Ok(root.join("assets/scenes").join(name).join(format!("{name}.toml")));
    };
    let dir = out.join("scenes").join(name);
    std::fs::create_dir_all(&dir)?;
    for (file, mut text) in crate::scenes::many_rooms(count * 1000) {
        // The TOML takes the scene's name; the meshes keep theirs.
        let file = if file.ends_with(".toml") { format!("{name}.toml") } else { file };
        if direct && file.ends_with(".toml") {
            text = text.replace("max_bounces = 6", "max_bounces = 1");
        }
        let path = dir.join(file);
        if std::fs::read(&path).ok().as_deref() != Some(text.as_bytes()) {
            std::fs::write(&path, text)?;
        }
    }
    Ok(dir.join(format!("{name}.toml")))
}

/// One configuration of the estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    pub integrator: Integrator,
    pub light_sampler: LightSamplerKind,
    pub triangle_sampling: TriangleSampling,
    pub mis_heuristic: MisHeuristic,
    pub sampler: SamplerKind,
    /// `light_sampler` restir: its weights (ReSTIR's other parameters at their defaults).
    pub restir: RestirMode,
}

impl Config {
    /// The light sampler's name in labels (`restir` says its mode).
    fn light_sampler_label(&self) -> String {
        use neelab::cli::keys::value_name;
        match self.light_sampler {
            LightSamplerKind::Restir => format!("restir-{}", value_name(self.restir)),
            ls => value_name(ls),
        }
    }

    /// The configuration's name in the report (`· sobol` marks the Sobol sampler).
    pub fn label(&self) -> String {
        use neelab::cli::keys::value_name;
        let estimator: String = match self.integrator {
            Integrator::Bsdf => "bsdf".into(),
            Integrator::Mis => format!(
                "mis · {} · {} · {}",
                self.light_sampler_label(),
                value_name(self.triangle_sampling),
                value_name(self.mis_heuristic)
            ),
            i => format!("{} · {} · {}", i.name(), self.light_sampler_label(), value_name(self.triangle_sampling)),
        };
        match self.sampler {
            SamplerKind::Independent => estimator,
            SamplerKind::Sobol => format!("{estimator} · sobol"),
        }
    }

    fn settings(&self, base: &RenderSettings) -> RenderSettings {
        RenderSettings {
            integrator: self.integrator,
            light_sampler: self.light_sampler,
            triangle_sampling: self.triangle_sampling,
            mis_heuristic: self.mis_heuristic,
            sampler: self.sampler,
            restir: RestirSettings { mode: self.restir, ..base.restir },
            ..base.clone()
        }
    }
}

/// Every configuration where the choice matters (bsdf ignores the light sampler; only mis
/// has a heuristic), each with both samplers; or the quick subset (Sobol for bsdf and the
/// default mis only).
pub fn configs(quick: bool) -> Vec<Config> {
    use LightSamplerKind::{Power, Restir, Tree, Uniform};
    use SamplerKind::{Independent, Sobol};
    use TriangleSampling::{Area, SolidAngle};
    let c = |integrator, light_sampler, triangle_sampling, mis_heuristic, sampler| Config {
        integrator,
        light_sampler,
        triangle_sampling,
        mis_heuristic,
        sampler,
        restir: RestirMode::Unbiased,
    };
    let biased = |config: Config| Config { restir: RestirMode::Biased, ..config };
    if quick {
        return vec![
            c(Integrator::Bsdf, Power, Area, MisHeuristic::Power, Independent),
            c(Integrator::Nee, Power, Area, MisHeuristic::Power, Independent),
            c(Integrator::NeeBsdf, Power, Area, MisHeuristic::Power, Independent),
            c(Integrator::Mis, Power, Area, MisHeuristic::Power, Independent),
            c(Integrator::Mis, Uniform, Area, MisHeuristic::Power, Independent),
            c(Integrator::Mis, Tree, Area, MisHeuristic::Power, Independent),
            c(Integrator::Mis, Restir, Area, MisHeuristic::Power, Independent),
            biased(c(Integrator::Mis, Restir, Area, MisHeuristic::Power, Independent)),
            c(Integrator::Mis, Power, SolidAngle, MisHeuristic::Power, Independent),
            c(Integrator::Bsdf, Power, Area, MisHeuristic::Power, Sobol),
            c(Integrator::Mis, Power, Area, MisHeuristic::Power, Sobol),
        ];
    }
    let mut estimators = vec![(Integrator::Bsdf, Power, Area, MisHeuristic::Power)];
    for integrator in [Integrator::Nee, Integrator::NeeBsdf] {
        // (the double-counting nee+bsdf only needs showing once per light sampler kind)
        let samplers: &[LightSamplerKind] =
            if integrator == Integrator::Nee { &[Uniform, Power, Tree] } else { &[Uniform, Power] };
        for &ls in samplers {
            for ts in [Area, SolidAngle] {
                estimators.push((integrator, ls, ts, MisHeuristic::Power));
            }
        }
    }
    for ls in [Uniform, Power, Tree] {
        for ts in [Area, SolidAngle] {
            for h in [MisHeuristic::Power, MisHeuristic::Balance] {
                estimators.push((Integrator::Mis, ls, ts, h));
            }
        }
    }
    let mut all: Vec<Config> = [Independent, Sobol]
        .into_iter()
        .flat_map(|sampler| estimators.iter().map(move |&(i, ls, ts, h)| c(i, ls, ts, h, sampler)))
        .collect();
    // ReSTIR (its candidates and triangle points are its own, so one triangle-sampling mode).
    for sampler in [Independent, Sobol] {
        let unbiased = c(Integrator::Mis, Restir, Area, MisHeuristic::Power, sampler);
        all.extend([unbiased, biased(unbiased)]);
    }
    all
}

/// 64-bit FNV-1a: the reference cache key.
fn fnv(bytes: impl IntoIterator<Item = u8>, mut h: u64) -> u64 {
    for b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100_0000_01b3);
    }
    h
}

fn folder_hash(dir: &Path, mut h: u64) -> Result<u64> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            h = folder_hash(&p, h)?;
        } else {
            h = fnv(p.file_name().unwrap_or_default().as_encoded_bytes().iter().copied(), h);
            h = fnv(std::fs::read(&p)?, h);
        }
    }
    Ok(h)
}

/// A reference: mean and per-pixel variance of the mean.
struct Reference {
    mean: Image,
    error: Image,
    seconds: f64,
}

impl Reference {
    fn noise(&self) -> f64 {
        analysis::reference_noise(&self.mean, &self.error)
    }
}

fn render_to_completion(device: &Arc<Device>, scene: &Scene, settings: RenderSettings) -> Result<Renderer> {
    let mut r = Renderer::new(device, scene, settings, ShaderSources::default())?;
    while !r.is_complete() {
        r.render_pass()?;
    }
    Ok(r)
}

fn reference(
    root: &Path,
    cache: &Path,
    device: &Arc<Device>,
    name: &str,
    scene: &Scene,
    base: &RenderSettings,
    spp: u32,
) -> Result<Reference> {
    let settings =
        // Independent samples: the reference's own error is then its per-pixel variance / spp
        // (with Sobol that estimate would be too large, and subtracting it would flatter every
        // configuration).
        RenderSettings {
            spp,
            seed: 4242,
            samples_per_pass: 16,
            integrator: Integrator::Mis,
            sampler: SamplerKind::Independent,
            // The light tree: with 100k lights `power` gives a nearby light a pmf so small that
            // 4096 samples miss most of its light, and a power reference came out 22 % dark
            // on many_rooms_100k (the tree and ReSTIR were then flagged "biased" against it).
            light_sampler: LightSamplerKind::Tree,
            // (not ReSTIR: its settings are left out of the cache key)
            restir: RestirSettings::default(),
            ..base.clone()
        };
    let mut key = folder_hash(scene.source.parent().unwrap_or(Path::new(".")), 0xcbf2_9ce4_8422_2325)?;
    key = folder_hash(&root.join("shaders"), key)?;
    key = fnv(format!("{settings:?}").into_bytes(), key);
    let path = cache.join(format!("{name}-{}x{}-{spp}spp-{key:016x}.exr", base.width, base.height));
    if let Ok((width, height, channels)) = read_exr_channels(&path) {
        let get = |layer: &str| -> Option<Image> {
            let c = |ch: &str| channels.iter().find(|(n, _)| *n == format!("{layer}{ch}")).map(|(_, v)| v);
            let (r, g, b) = (c("R")?, c("G")?, c("B")?);
            Some(Image { width, height, pixels: r.iter().zip(g).zip(b).map(|((r, g), b)| [*r, *g, *b]).collect() })
        };
        if let (Some(mean), Some(error)) = (get(""), get("error.")) {
            eprintln!("  reference from cache: {}", path.display());
            return Ok(Reference { mean, error, seconds: 0.0 });
        }
    }
    eprintln!("  reference: mis, {spp} spp…");
    let start = Instant::now();
    let r = render_to_completion(device, scene, settings)?;
    let (mean, error) = r.mean_and_error()?;
    std::fs::create_dir_all(cache)?;
    let error_layer: Vec<[f32; 4]> = error.pixels.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect();
    write_exr_layers(&path, &mean, &[("error".to_string(), 3, error_layer)])?;
    Ok(Reference { mean, error, seconds: start.elapsed().as_secs_f64() })
}

/// One configuration's progressive render, snapshotted at every power of two.
fn series(
    device: &Arc<Device>,
    scene: &Scene,
    settings: RenderSettings,
    reference: &Reference,
) -> Result<(Vec<Point>, f64)> {
    let max_spp = settings.spp;
    let mut r =
        Renderer::new(device, scene, RenderSettings { samples_per_pass: 1, ..settings }, ShaderSources::default())?;
    // Warm up (the first launch may pay for code the driver compiles lazily), then start over.
    r.render_pass()?;
    r.reset()?;
    let mut points = Vec::new();
    let height = r.settings().height;
    let noise = reference.noise();
    while !r.is_complete() {
        // Passes double the sample count: snapshots at 1, 2, 4, … spp, few launches.
        let next = r.totals().spp.max(1).min(max_spp - r.totals().spp);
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
            flip: crate::golden::flip(&mean, &reference.mean),
            ratio,
            ratio_se,
        });
    }
    let rays_per_second = r.totals().rays_traced as f64 / points.last().map_or(1.0, |p| p.seconds).max(1e-12);
    Ok((points, rays_per_second))
}

fn fmt_time(t: &TimeTo) -> String {
    match t {
        TimeTo::Measured(s) => format!("{s:.3} s"),
        TimeTo::Extrapolated(s) => format!("≈ {s:.3e} s (extrapolated)"),
        TimeTo::Never => "never (biased or not converging)".into(),
    }
}

/// What one scene's series show.
struct SceneResult {
    name: String,
    json: Value,
    markdown: String,
}

fn analyse(name: &str, runs: &[(Config, Vec<Point>, f64)]) -> SceneResult {
    let curves: Vec<Vec<(f64, f64)>> =
        runs.iter().map(|(_, p, _)| p.iter().map(|p| (p.seconds, p.rel_mse)).collect()).collect();
    // Equal time: the shortest total time of any configuration, so every curve covers it.
    let equal_time = curves.iter().filter_map(|c| c.last().map(|p| p.0)).fold(f64::INFINITY, f64::min);
    let bsdf_at = runs
        .iter()
        .zip(&curves)
        .find(|(r, _)| r.0.integrator == Integrator::Bsdf && r.0.sampler == SamplerKind::Independent)
        .and_then(|(_, c)| value_at_equal_time(c, equal_time));
    let mut rows = Vec::new();
    let mut json_runs = Vec::new();
    let mut outcomes: Vec<(Config, Option<f64>, Verdict)> = Vec::new();
    for ((config, points, rays), curve) in runs.iter().zip(&curves) {
        // The slope over snapshots from 4 spp on (the first ones are dominated by setup noise).
        let fit: Vec<(f64, f64)> = points.iter().filter(|p| p.spp >= 4).map(|p| (p.seconds, p.rel_mse)).collect();
        let slope = fit_slope(if fit.len() >= 2 { &fit } else { curve });
        let last = points.last().expect("a series has points");
        let verdict = verdict(last, tail_slope(curve));
        let biased = verdict != Verdict::Converging;
        let at_equal = value_at_equal_time(curve, equal_time);
        let efficiency = match (at_equal, bsdf_at) {
            (Some(e), Some(b)) if e > 0.0 => Some(b / e),
            _ => None,
        };
        outcomes.push((*config, at_equal, verdict));
        let t2 = time_to(curve, 1e-2, slope, biased);
        let t3 = time_to(curve, 1e-3, slope, biased);
        rows.push((
            config.label(),
            at_equal,
            efficiency,
            t2,
            t3,
            slope,
            verdict,
            last.rel_mse,
            last.rel_mse * last.seconds,
            last.ratio,
            last.ratio_se,
            *rays,
        ));
        json_runs.push(json!({
            "config": {
                "integrator": config.integrator.name(),
                "light_sampler": neelab::cli::keys::value_name(config.light_sampler),
                "restir_mode": (config.light_sampler == LightSamplerKind::Restir).then(|| neelab::cli::keys::value_name(config.restir)),
                "triangle_sampling": neelab::cli::keys::value_name(config.triangle_sampling),
                "mis_heuristic": neelab::cli::keys::value_name(config.mis_heuristic),
                "sampler": neelab::cli::keys::value_name(config.sampler),
                "label": config.label(),
            },
            "series": points,
            "analysis": {
                "slope": slope,
                "verdict": verdict,
                "biased": verdict == Verdict::Biased,
                "floor": if verdict == Verdict::Biased { Some(last.rel_mse) } else { None },
                "rel_mse_at_equal_time": at_equal,
                "rel_mse_seconds_final": last.rel_mse * last.seconds,
                "efficiency_vs_bsdf": efficiency,
                "time_to_1e-2": t2,
                "time_to_1e-3": t3,
                "rays_per_second": rays,
            },
        }));
    }
    let mut md = String::new();
    let _ = writeln!(md, "### {name}\n\n![{name}]({name}.png)\n");
    let _ = writeln!(
        md,
        "| configuration | relMSE at {equal_time:.3} s | efficiency vs bsdf | to 1e-2 | to 1e-3 | slope | final relMSE | relMSE·s | mean / ref |"
    );
    let _ = writeln!(md, "|---|---:|---:|---|---|---:|---:|---:|---:|");
    for (label, at, eff, t2, t3, slope, verdict, last, rel_mse_seconds, ratio, se, _) in &rows {
        let _ = writeln!(
            md,
            "| {label}{} | {} | {} | {} | {} | {} | {last:.2e} | {rel_mse_seconds:.3e} | {ratio:.4} ± {se:.4} |",
            match verdict {
                Verdict::Biased => " **(biased)**",
                Verdict::HeavyTailed => " *(heavy tails: not converged)*",
                Verdict::Converging => "",
            },
            at.map_or("—".into(), |e| format!("{e:.3e}")),
            eff.map_or("—".into(), |e| format!("{e:.2}×")),
            fmt_time(t2),
            fmt_time(t3),
            slope.map_or("—".into(), |k| format!("{k:.2}")),
        );
    }
    let mut ranked: Vec<_> = rows.iter().filter(|r| r.6 == Verdict::Converging && r.1.is_some()).collect();
    ranked.sort_by(|a, b| a.1.unwrap().total_cmp(&b.1.unwrap()));
    let sentence = match (ranked.first(), ranked.get(1)) {
        (Some(w), second) => {
            let vs_bsdf = match w.2 {
                _ if w.0 == "bsdf" => "the lowest".to_string(),
                Some(e) => format!("{e:.1}× lower than bsdf's"),
                None => String::new(),
            };
            let vs_second = second.map_or(String::new(), |s| {
                format!(" and {:.2}× lower than the runner-up's ({})", s.1.unwrap() / w.1.unwrap(), s.0)
            });
            format!(
                "On {name}, **{}** wins: at equal time ({equal_time:.3} s) its relMSE is {vs_bsdf}{vs_second}.",
                w.0
            )
        }
        _ => format!("On {name}, no configuration has converged at this sample count."),
    };
    let biased: Vec<String> =
        rows.iter().filter(|r| r.6 == Verdict::Biased).map(|r| format!("{} (stalls near {:.2e})", r.0, r.7)).collect();
    let heavy: Vec<String> = rows.iter().filter(|r| r.6 == Verdict::HeavyTailed).map(|r| r.0.clone()).collect();
    let _ = writeln!(md, "\n{sentence}");
    if !biased.is_empty() {
        let _ = writeln!(
            md,
            " Biased — or so heavy-tailed that the samples carrying the mean have not been drawn yet, which looks \
             the same at a finite sample count: {}.",
            biased.join(", ")
        );
    }
    if !heavy.is_empty() {
        let _ =
            writeln!(md, " Not converged (relMSE still rising as rare large samples arrive): {}.", heavy.join(", "));
    }
    // Sobol against independent sampling, configuration by configuration, at equal time
    // (only where both converge: a biased or heavy-tailed curve says nothing about QMC).
    let mut gains = Vec::new();
    for (sobol, at_sobol, verdict) in outcomes.iter().filter(|o| o.0.sampler == SamplerKind::Sobol) {
        let independent = Config { sampler: SamplerKind::Independent, ..*sobol };
        let Some((_, at_independent, verdict_independent)) = outcomes.iter().find(|o| o.0 == independent) else {
            continue;
        };
        if let (Some(a), Some(b), Verdict::Converging, Verdict::Converging) =
            (at_independent, at_sobol, verdict, verdict_independent)
        {
            if *b > 0.0 {
                gains.push(json!({ "config": independent.label(), "gain": a / b }));
            }
        }
    }
    if !gains.is_empty() {
        let list: Vec<String> = gains
            .iter()
            .map(|g| format!("{} {:.2}×", g["config"].as_str().unwrap_or(""), g["gain"].as_f64().unwrap_or(0.0)))
            .collect();
        let _ = writeln!(
            md,
            " Sobol against independent sampling, relMSE ratio at equal time (> 1: Sobol better): {}.",
            list.join(", ")
        );
    }
    SceneResult {
        name: name.to_string(),
        json: json!({ "equal_time_seconds": equal_time, "winner": sentence, "runs": json_runs, "sobol_gains": gains }),
        markdown: md,
    }
}

/// Milliseconds per spp of each of `variants` (same scene), each pass of `spp` samples timed
/// `REPEATS` times, interleaved (so drift in the machine's speed hits all alike), the fastest kept.
fn ms_per_spp_of(device: &Arc<Device>, scene: &Scene, variants: &[RenderSettings]) -> Result<Vec<f64>> {
    const REPEATS: usize = 5;
    let mut renderers = Vec::new();
    for s in variants {
        let mut r = Renderer::new(
            device,
            scene,
            RenderSettings { samples_per_pass: s.spp, ..s.clone() },
            ShaderSources::default(),
        )?;
        r.render_pass()?; // warm up
        renderers.push(r);
    }
    let mut best = vec![f64::INFINITY; variants.len()];
    for _ in 0..REPEATS {
        for (r, b) in renderers.iter_mut().zip(&mut best) {
            r.reset()?;
            let report = r.render_rows(r.settings().height, r.settings().spp)?.expect("a pass");
            let seconds = report.gpu.unwrap_or(report.wall).as_secs_f64();
            *b = b.min(seconds * 1e3 / report.samples_per_pixel as f64);
        }
    }
    Ok(best)
}

fn ms_per_spp(device: &Arc<Device>, scene: &Scene, settings: RenderSettings) -> Result<f64> {
    Ok(ms_per_spp_of(device, scene, &[settings])?[0])
}

fn feature_cost(device: &Arc<Device>, scene: &Scene, base: &RenderSettings, spp: u32) -> Result<Value> {
    let s = RenderSettings { spp, integrator: Integrator::Mis, ..base.clone() };
    let times = ms_per_spp_of(
        device,
        scene,
        &[
            s.clone(),
            RenderSettings { all_features: true, ..s.clone() },
            RenderSettings { aovs: Aov::ALL.to_vec(), ..s },
        ],
    )?;
    let (specialised, all_features, all_aovs) = (times[0], times[1], times[2]);
    Ok(json!({
        "specialised_ms_per_spp": specialised,
        "all_features_ms_per_spp": all_features,
        "all_aovs_ms_per_spp": all_aovs,
        "specialisation_saves": 1.0 - specialised / all_features,
    }))
}

/// Rays per second of one launch kind, measured fairly: the sample count doubles until one
/// launch takes at least `min_seconds` of device time (so launch overhead, ~1 ms on
/// lavapipe, stays under a few per cent), then the best of three launches of that size.
fn sustained_rays_per_second(
    min_seconds: f64,
    mut launch: impl FnMut(u32) -> Result<(u64, f64)>,
) -> Result<(f64, u32, u64)> {
    launch(1)?; // warm up: the first launch may pay for code the driver compiles lazily
    let mut samples = 1u32;
    loop {
        let (_, seconds) = launch(samples)?;
        if seconds >= min_seconds || samples >= 1 << 14 {
            break;
        }
        // Jump most of the way at once, then settle by doubling.
        let factor = (min_seconds / seconds.max(1e-6)).clamp(2.0, 64.0);
        samples = (samples as f64 * factor).ceil().min((1u32 << 14) as f64) as u32;
    }
    let mut best = (0.0f64, 0u64);
    for _ in 0..3 {
        let (rays, seconds) = launch(samples)?;
        let rate = rays as f64 / seconds.max(1e-12);
        if rate > best.0 {
            best = (rate, rays);
        }
    }
    Ok((best.0, samples, best.1))
}

/// The platform's ceiling on this scene: each trace-only kernel through the pipeline and
/// through ray queries, and the full `mis` integrator through each backend measured the same
/// way (same launch sizing, best of three), so their ratios compare like with like.
fn ceiling(device: &Arc<Device>, scene: &Scene, base: &RenderSettings, min_seconds: f64) -> Result<Value> {
    let backends: Vec<TraceBackend> = [TraceBackend::Pipeline, TraceBackend::Query]
        .into_iter()
        .filter(|b| *b == TraceBackend::Pipeline || device.info.ray_query)
        .collect();
    let mut kernels = serde_json::Map::new();
    let mut integrator = serde_json::Map::new();
    let mut ratios = serde_json::Map::new();
    for &backend in &backends {
        let choice = if backend == TraceBackend::Query { Backend::Query } else { Backend::Pipeline };
        let settings = RenderSettings { integrator: Integrator::Mis, spp: 1 << 20, backend: choice, ..base.clone() };
        let mut r = Renderer::new(device, scene, settings, ShaderSources::default())?;
        let height = r.settings().height;
        let (rate, samples, rays) = sustained_rays_per_second(min_seconds, |samples| {
            let report = r.render_rows(height, samples)?.context("the bench render has no samples left")?;
            Ok((report.rays, report.gpu.unwrap_or(report.wall).as_secs_f64()))
        })?;
        integrator.insert(
            backend.name().into(),
            json!({ "rays": rays, "samples_per_pixel": samples, "rays_per_second": rate }),
        );
        for kernel in TraceKernel::ALL {
            let (kernel_rate, samples, rays) = sustained_rays_per_second(min_seconds, |samples| {
                let m = r.trace_benchmark(kernel, backend, samples)?;
                Ok((m.rays, m.gpu.unwrap_or(m.wall).as_secs_f64()))
            })?;
            let entry = kernels.entry(kernel.name()).or_insert_with(|| json!({}));
            entry[backend.name()] =
                json!({ "rays": rays, "samples_per_pixel": samples, "rays_per_second": kernel_rate });
            if kernel == TraceKernel::MisMix && kernel_rate > 0.0 {
                ratios.insert(backend.name().into(), json!(rate / kernel_rate));
            }
        }
    }
    let default = base.backend.resolve(&device.info).map_err(anyhow::Error::msg)?;
    Ok(json!({
        "kernels": kernels,
        "mis": integrator,
        "mis_over_bare_trace": ratios,
        "default_backend": default.name(),
    }))
}

/// Which sampler wins at equal time across the suite: the geometric mean over every scene ×
/// configuration where both samplers converge of relMSE(independent) / relMSE(Sobol), with
/// its range, and whether the default (`RenderSettings::default().sampler`) is the winner.
fn sampler_verdict(scenes: &serde_json::Map<String, Value>) -> Value {
    let gains: Vec<f64> = scenes
        .values()
        .flat_map(|s| s["sobol_gains"].as_array().cloned().unwrap_or_default())
        .filter_map(|g| g["gain"].as_f64())
        .filter(|g| g.is_finite() && *g > 0.0)
        .collect();
    if gains.is_empty() {
        return json!({ "pairs": 0 });
    }
    let geometric_mean = (gains.iter().map(|g| g.ln()).sum::<f64>() / gains.len() as f64).exp();
    let (low, high) = gains.iter().fold((f64::INFINITY, 0.0f64), |(l, h), g| (l.min(*g), h.max(*g)));
    let winner = if geometric_mean > 1.0 { SamplerKind::Sobol } else { SamplerKind::Independent };
    let default = RenderSettings::default().sampler;
    let name = neelab::cli::keys::value_name;
    let sentence = format!(
        "Sobol against independent sampling at equal time, over {} scene × configuration pairs: relMSE {:.2}× lower \
         (geometric mean; from {low:.2}× to {high:.2}×). Winner: **{}**; the default (`--sampler {}`) {}.",
        gains.len(),
        geometric_mean,
        name(winner),
        name(default),
        if winner == default { "is the winner" } else { "is NOT the winner" },
    );
    json!({
        "pairs": gains.len(),
        "geometric_mean_gain": geometric_mean,
        "min_gain": low,
        "max_gain": high,
        "winner": name(winner),
        "default": name(default),
        "sentence": sentence,
    })
}

/// Peak resident memory of this process (Linux), in bytes.
fn peak_rss() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    Some(line.split_whitespace().nth(1)?.parse::<u64>().ok()? * 1024)
}

/// Instancing: one glTF mesh (an icosphere of 5120 triangles) placed by `count` nodes on a
/// grid over a floor, lit by a sky: `count` × 5120 triangles traced through one BLAS.
fn instanced_scene(dir: &Path, count: usize) -> Result<PathBuf> {
    let tris = neelab::scene::icosphere([0.0, 0.0, 0.0], 0.4, 4);
    let mut bin: Vec<u8> = Vec::with_capacity(tris.len() * 36);
    for t in &tris {
        for v in t {
            bin.extend(v.iter().flat_map(|c| (*c as f32).to_le_bytes()));
        }
    }
    std::fs::write(dir.join("instanced.bin"), &bin)?;
    let side = (count as f64).sqrt().ceil() as usize;
    let nodes: Vec<Value> = (0..count)
        .map(|k| {
            let (i, j) = ((k % side) as f64, (k / side) as f64);
            json!({"mesh": 0, "translation": [i - side as f64 / 2.0, 0.4, -j]})
        })
        .collect();
    let gltf = json!({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": (0..count).collect::<Vec<_>>()}], "nodes": nodes,
        "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.5, 0.3, 1], "metallicFactor": 0.0, "roughnessFactor": 0.5}}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "material": 0}]}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": tris.len() * 3, "type": "VEC3",
                       "min": [-0.4, -0.4, -0.4], "max": [0.4, 0.4, 0.4]}],
        "bufferViews": [{"buffer": 0, "byteLength": bin.len()}],
        "buffers": [{"byteLength": bin.len(), "uri": "instanced.bin"}]
    });
    std::fs::write(dir.join("instanced.gltf"), gltf.to_string())?;
    std::fs::write(
        dir.join("instanced.toml"),
        format!(
            "[camera]\nfrom = [0.0, 6.0, 8.0]\nto = [0.0, 0.0, -{}]\nvfov = 60\n[[mesh]]\npath = \"instanced.gltf\"\n[environment]\ncolor = [1, 1, 1]\n",
            side / 2
        ),
    )?;
    Ok(dir.join("instanced.toml"))
}

/// A heightfield of about `triangles` triangles (a square grid), optionally with `emissive`
/// small emissive triangles above it; written as OBJ into `dir`.
fn scaling_scene(dir: &Path, triangles: usize, emissive: usize) -> Result<PathBuf> {
    let n = ((triangles / 2) as f64).sqrt().ceil().max(1.0) as usize;
    let mut obj = String::with_capacity(triangles * 48);
    obj.push_str("mtllib s.mtl\no ground\nusemtl grey\n");
    for j in 0..=n {
        for i in 0..=n {
            let (x, z) = (i as f64 / n as f64 * 4.0 - 2.0, j as f64 / n as f64 * 4.0 - 2.0);
            let y = 0.05 * ((x * 7.0).sin() * (z * 5.0).cos());
            let _ = writeln!(obj, "v {x:.6} {y:.6} {z:.6}");
        }
    }
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i + 1;
            let (b, c, d) = (a + 1, a + n + 1, a + n + 2);
            let _ = writeln!(obj, "f {a} {c} {b}\nf {b} {c} {d}");
        }
    }
    let mut mtl = String::from("newmtl grey\nKd 0.6 0.6 0.6\n");
    let base = (n + 1) * (n + 1);
    let m = (emissive as f64).sqrt().ceil().max(1.0) as usize;
    for k in 0..emissive {
        let (i, j) = (k % m, k / m);
        let (x, z) = (-1.9 + 3.8 * (i as f64 + 0.5) / m as f64, -1.9 + 3.8 * (j as f64 + 0.5) / m as f64);
        let s = 1.5 / m as f64;
        let e = 10f64.powf(-2.0 + 4.0 * (neelab::sampling::rng::pcg_hash(k as u32) as f64 / u32::MAX as f64));
        let _ = writeln!(
            obj,
            "usemtl lamp{}\nv {} 1.5 {}\nv {} 1.5 {}\nv {} 1.5 {}",
            k % 64,
            x - s,
            z - s,
            x + s,
            z - s,
            x,
            z + s
        );
        let v = base + 3 * k + 1;
        let _ = writeln!(obj, "f {v} {} {}", v + 1, v + 2);
        if k < 64 {
            let _ = writeln!(mtl, "newmtl lamp{k}\nKd 0 0 0\nKe {e:.5} {e:.5} {e:.5}");
        }
    }
    if emissive == 0 {
        obj.push_str("usemtl lamp0\nv -0.5 2 -0.5\nv 0.5 2 -0.5\nv 0 2 0.5\n");
        let v = base + 1;
        let _ = writeln!(obj, "f {v} {} {}", v + 1, v + 2);
        mtl.push_str("newmtl lamp0\nKd 0 0 0\nKe 10 10 10\n");
    }
    std::fs::write(dir.join("s.obj"), obj)?;
    std::fs::write(dir.join("s.mtl"), mtl)?;
    std::fs::write(
        dir.join("s.toml"),
        "[camera]\nfrom = [0.0, 2.5, 3.0]\nto = [0.0, 0.0, 0.0]\nvfov = 50\n[[mesh]]\npath = \"s.obj\"\n",
    )?;
    Ok(dir.join("s.toml"))
}

/// Loads the scene at `path` and measures it: (scene, load seconds, upload + BVH seconds,
/// device memory, ms per spp).
fn measure_scene(
    device: &Arc<Device>,
    path: &Path,
    base: &RenderSettings,
) -> Result<(Scene, f64, f64, neelab::render::SceneMemory, f64)> {
    let start = Instant::now();
    let scene = Scene::load(path)?;
    let load = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let r = Renderer::new(device, &scene, base.clone(), ShaderSources::default())?;
    let setup = start.elapsed().as_secs_f64();
    let memory = r.scene_memory();
    drop(r);
    let ms = ms_per_spp(device, &scene, base.clone())?;
    Ok((scene, load, setup, memory, ms))
}

fn scaling(device: &Arc<Device>, quick: bool, size: u32) -> Result<Value> {
    let dir = std::env::temp_dir().join(format!("neelab-bench-scaling-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let base = RenderSettings { width: size, height: size, spp: 4, max_bounces: 4, ..Default::default() };
    let mut triangles = Vec::new();
    let counts: &[usize] = if quick { &[1_000, 100_000] } else { &[1_000, 10_000, 100_000, 1_000_000] };
    for &n in counts {
        let (scene, load, setup, memory, ms) = measure_scene(device, &scaling_scene(&dir, n, 0)?, &base)?;
        eprintln!(
            "  {} triangles: load {load:.2} s, upload + BVH {setup:.2} s, {ms:.1} ms/spp",
            scene.triangle_count()
        );
        triangles.push(json!({
            "triangles": scene.triangle_count(),
            "load_seconds": load,
            "upload_and_build_seconds": setup,
            "ms_per_spp": ms,
            "memory": memory,
            "peak_rss_bytes": peak_rss(),
        }));
    }
    // Instancing: one BLAS, many TLAS instances.
    let count = if quick { 200 } else { 2_000 };
    let (scene, load, setup, memory, ms) = measure_scene(device, &instanced_scene(&dir, count)?, &base)?;
    let traced: usize = scene.instances.iter().map(|i| scene.meshes[i.mesh].indices.len()).sum();
    eprintln!("  {traced} instanced triangles ({} meshes, {} instances): load {load:.2} s, upload + BVH {setup:.2} s, {ms:.1} ms/spp", scene.meshes.len(), scene.instances.len());
    let instanced = json!({
        "instances": scene.instances.len(),
        "meshes": scene.meshes.len(),
        "triangles_traced": traced,
        "load_seconds": load,
        "upload_and_build_seconds": setup,
        "ms_per_spp": ms,
        "memory": memory,
        "peak_rss_bytes": peak_rss(),
    });
    let mut lights = Vec::new();
    let counts: &[usize] = if quick { &[1, 10_000] } else { &[1, 100, 10_000, 100_000] };
    for &n in counts {
        let path = scaling_scene(&dir, 2_000, n)?;
        let scene = Scene::load(&path)?;
        let mut per_sampler = serde_json::Map::new();
        for sampler in [LightSamplerKind::Uniform, LightSamplerKind::Power, LightSamplerKind::Tree] {
            let s = RenderSettings { light_sampler: sampler, ..base.clone() };
            per_sampler.insert(neelab::cli::keys::value_name(sampler), json!(ms_per_spp(device, &scene, s)?));
        }
        let r = Renderer::new(device, &scene, base.clone(), ShaderSources::default())?;
        lights.push(json!({ "emissive_triangles": scene.emissive_triangle_count(), "ms_per_spp": per_sampler, "memory": r.scene_memory() }));
        eprintln!("  {} emissive triangles: {:?}", scene.emissive_triangle_count(), per_sampler);
    }
    let textured = textured_lights::measure(&dir)?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(json!({ "triangles": triangles, "instanced": instanced, "emissive": lights, "textured_emitters": textured }))
}

pub fn bench(root: &Path, o: &BenchOptions) -> Result<()> {
    crate::aov_report::register_system_font()?;
    let out = o.out.clone().unwrap_or_else(|| root.join("target/bench"));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    // Validation only when asked for (`NEELAB_VALIDATION=1`, as `cargo xtask test` sets it):
    // the layer's per-call checks would be timed with everything else.
    let options = DeviceOptions {
        validation: std::env::var("NEELAB_VALIDATION").is_ok_and(|v| v == "1"),
        ..DeviceOptions::from_env(None)
    };
    let device = Device::new(&options)?;
    if device.validation().is_some() {
        eprintln!("warning: Vulkan validation is on: timings include its overhead (run the release build, NEELAB_VALIDATION unset)");
    }
    let (size, max_spp, reference_spp) = (o.size(), o.max_spp(), o.reference_spp());
    let suite = if o.quick { QUICK_SCENES } else { SCENES };
    let names: Vec<String> = o.scenes.clone().unwrap_or_else(|| suite.iter().map(|s| s.to_string()).collect());
    let mut configs = configs(o.quick);
    if let Some(wanted) = &o.configs {
        // `bsdf` stays: efficiencies are relative to it.
        configs.retain(|c| c.label() == "bsdf" || wanted.iter().any(|w| c.label().contains(w.as_str())));
    }
    let started = Instant::now();
    let mut md = String::new();
    let _ = writeln!(md, "# What accuracy costs in time — {}\n", device.info.name);
    let _ = writeln!(
        md,
        "{size}² pixels; each configuration rendered progressively to {max_spp} spp and measured at every power of two (GPU \
         time from timestamp queries); references: {}. relMSE = mean (x − ref)² / (ref² + \
         0.01), less the reference's own expected share (its per-pixel variance; they are independent, so the errors add). Efficiency = relMSE of `bsdf` / relMSE at equal time. Slope: least squares of log relMSE against log seconds \
         from 4 spp (−1 for an unbiased estimator). relMSE·s: the final relMSE times its seconds (Veach's inverse efficiency: \
         for an estimator whose relMSE falls as 1/t it does not depend on the budget; equal time compares at the cheapest \
         configuration's total, where one whose samples are correlated early on may still be far from its final rate). `{}{}`{}.\n",
        match &o.reference_dir {
            Some(d) => format!(
                "the merged renders in `{}` where present (`<scene>.exr`, their samples listed in report.json), otherwise `mis` with the light tree at {reference_spp} spp, cached",
                d.display()
            ),
            None => format!("`mis` with the light tree at {reference_spp} spp, cached"),
        },
        if o.quick { "cargo xtask bench --quick" } else { "cargo xtask bench" },
        o.overrides.iter().map(|(k, v)| format!(" --set {k}={v}")).collect::<String>(),
        if device.validation().is_some() { " — **with validation on: times are not representative**" } else { "" }
    );
    let mut scene_json = serde_json::Map::new();
    let mut headline = Vec::new();
    for name in &names {
        let path = scene_path(root, &out, name)?;
        let scene = Scene::load(&path).with_context(|| format!("bench scene {name}"))?;
        eprintln!("{name}:");
        let mut base = RenderSettings {
            width: size,
            height: size,
            spp: max_spp,
            seed: 1,
            ..RenderSettings::resolve(&scene.render, &Default::default())
        };
        o.apply_overrides(&mut base)?;
        let reference_path = o.reference_dir.as_ref().map(|d| d.join(format!("{name}.exr"))).filter(|p| p.exists());
        let (reference, reference_source) = match &reference_path {
            Some(path) => {
                let f = reference_file::load(path, &scene, &base, &scene.camera_or_default())?;
                eprintln!(
                    "  reference from {}: samples {} (at least {} per pixel)",
                    path.display(),
                    f.samples,
                    f.min_spp
                );
                let source = json!({ "file": path.display().to_string(), "samples": f.samples, "min_spp": f.min_spp });
                (Reference { mean: f.mean, error: f.error, seconds: f.seconds }, source)
            }
            None => (
                reference(root, &out.join("cache"), &device, name, &scene, &base, reference_spp)?,
                json!({ "spp": reference_spp }),
            ),
        };
        // Repeats one after another, each over every configuration: the configurations a
        // gain compares are rendered minutes apart, whatever the machine's speed drifts to.
        let mut all_repeats: Vec<repeats::Repeat> = Vec::new();
        for repeat in 0..o.repeats {
            let seeded = RenderSettings { seed: base.seed + repeat, ..base.clone() };
            let mut runs = Vec::new();
            for config in &configs {
                let (points, rays) = series(&device, &scene, config.settings(&seeded), &reference)?;
                let last = points.last().expect("points");
                eprintln!(
                    "  {:<40} {:>4} spp {:.3} s relMSE {:.3e}{}",
                    config.label(),
                    last.spp,
                    last.seconds,
                    last.rel_mse,
                    if o.repeats > 1 { format!(" (seed {})", seeded.seed) } else { String::new() }
                );
                runs.push((*config, points, rays));
            }
            all_repeats.push(runs);
        }
        let runs = &all_repeats[0];
        let result = analyse(name, runs);
        plot::convergence(&out.join(format!("{name}.png")), name, runs)?;
        let features = feature_cost(&device, &scene, &base, if o.quick { 4 } else { 16 })?;
        let ceiling =
            if o.ceiling { Some(ceiling(&device, &scene, &base, if o.quick { 0.1 } else { 0.5 })?) } else { None };
        md.push_str(&result.markdown);
        let repeat_summary = (o.repeats > 1).then(|| repeats::summarise(&all_repeats, base.seed, &o.baseline));
        if let Some((_, table)) = &repeat_summary {
            md.push_str(table);
        }
        let _ = writeln!(
            md,
            "\nScene specialisation: {:.2} ms/spp against {:.2} with every feature compiled in (`--all-features`): saves {:.0} %. \
             All AOVs: {:.2} ms/spp ({:.2}×).",
            features["specialised_ms_per_spp"].as_f64().unwrap_or(0.0),
            features["all_features_ms_per_spp"].as_f64().unwrap_or(0.0),
            100.0 * features["specialisation_saves"].as_f64().unwrap_or(0.0),
            features["all_aovs_ms_per_spp"].as_f64().unwrap_or(0.0),
            features["all_aovs_ms_per_spp"].as_f64().unwrap_or(0.0) / features["specialised_ms_per_spp"].as_f64().unwrap_or(1.0).max(1e-12),
        );
        if let Some(c) = &ceiling {
            let k = |kernel: &str, backend: &str| {
                c["kernels"][kernel][backend]["rays_per_second"]
                    .as_f64()
                    .map_or("—".to_string(), |r| format!("{:.2}", r / 1e6))
            };
            let m = |backend: &str| {
                c["mis"][backend]["rays_per_second"].as_f64().map_or("—".to_string(), |r| format!("{:.2}", r / 1e6))
            };
            let q = |backend: &str| {
                c["mis_over_bare_trace"][backend].as_f64().map_or("—".to_string(), |r| format!("{r:.2}"))
            };
            let _ = writeln!(
                md,
                "\nCeiling (M rays/s, pipeline / ray query): primary {} / {}, incoherent {} / {}, shadow {} / {}, mis ray mix {} / {}. \
                 The full `mis` integrator: {} / {} M rays/s = **{} / {}** of the bare trace with its ray mix \
                 (device default backend: {}).\n",
                k("primary", "pipeline"), k("primary", "query"), k("incoherent", "pipeline"), k("incoherent", "query"),
                k("shadow", "pipeline"), k("shadow", "query"), k("mis-mix", "pipeline"), k("mis-mix", "query"),
                m("pipeline"), m("query"), q("pipeline"), q("query"),
                c["default_backend"].as_str().unwrap_or("?"),
            );
        }
        headline.push(format!("| {name} | {} |", result.json["winner"].as_str().unwrap_or("").replace('|', "/")));
        let mut entry = result.json;
        let mut reference_json = reference_source;
        reference_json["seconds"] = json!(reference.seconds);
        reference_json["noise_rel_mse"] = json!(reference.noise());
        entry["reference"] = reference_json;
        entry["feature_cost"] = features;
        entry["ceiling"] = ceiling.unwrap_or(Value::Null);
        entry["repeats"] = repeat_summary.map_or(Value::Null, |(json, _)| json);
        scene_json.insert(result.name, entry);
    }
    let scaling = if o.scaling {
        eprintln!("scaling:");
        Some(scaling(&device, o.quick, size)?)
    } else {
        None
    };
    if let Some(s) = &scaling {
        let _ = writeln!(md, "## Scaling\n\n| triangles | load | upload + BVH | ms/spp | BLAS | TLAS | peak RSS |\n|---:|---:|---:|---:|---:|---:|---:|");
        for t in s["triangles"].as_array().into_iter().flatten() {
            let mb = |v: &Value| v.as_f64().map_or("—".into(), |b| format!("{:.1} MB", b / 1e6));
            let _ = writeln!(
                md,
                "| {} | {:.2} s | {:.2} s | {:.2} | {} | {} | {} |",
                t["triangles"],
                t["load_seconds"].as_f64().unwrap_or(0.0),
                t["upload_and_build_seconds"].as_f64().unwrap_or(0.0),
                t["ms_per_spp"].as_f64().unwrap_or(0.0),
                mb(&t["memory"]["blas_bytes"]),
                mb(&t["memory"]["tlas_bytes"]),
                mb(&t["peak_rss_bytes"]),
            );
        }
        let i = &s["instanced"];
        let _ = writeln!(
            md,
            "\nInstancing: {} triangles traced through {} instances of {} mesh (one BLAS): load {:.2} s, upload + BVH {:.2} s, {:.2} ms/spp, BLAS {:.1} MB, TLAS {:.1} MB, peak RSS {:.1} MB.",
            i["triangles_traced"],
            i["instances"],
            i["meshes"],
            i["load_seconds"].as_f64().unwrap_or(0.0),
            i["upload_and_build_seconds"].as_f64().unwrap_or(0.0),
            i["ms_per_spp"].as_f64().unwrap_or(0.0),
            i["memory"]["blas_bytes"].as_f64().unwrap_or(0.0) / 1e6,
            i["memory"]["tlas_bytes"].as_f64().unwrap_or(0.0) / 1e6,
            i["peak_rss_bytes"].as_f64().unwrap_or(0.0) / 1e6,
        );
        let _ = writeln!(
            md,
            "\n| emissive triangles | uniform ms/spp | power ms/spp | light tables |\n|---:|---:|---:|---:|"
        );
        for l in s["emissive"].as_array().into_iter().flatten() {
            let _ = writeln!(
                md,
                "| {} | {:.2} | {:.2} | {:.1} kB |",
                l["emissive_triangles"],
                l["ms_per_spp"]["uniform"].as_f64().unwrap_or(0.0),
                l["ms_per_spp"]["power"].as_f64().unwrap_or(0.0),
                l["memory"]["light_bytes"].as_f64().unwrap_or(0.0) / 1e3,
            );
        }
        textured_lights::markdown(&s["textured_emitters"], &mut md);
    }
    let mut summary = String::from("\n## Winners\n\n| scene | |\n|---|---|\n");
    for h in &headline {
        let _ = writeln!(summary, "{h}");
    }
    let samplers = sampler_verdict(&scene_json);
    if let Some(sentence) = samplers["sentence"].as_str() {
        let _ = writeln!(summary, "\n**Samplers.** {sentence}");
    }
    let _ = writeln!(md, "{summary}\nTotal bench time: {:.0} s.", started.elapsed().as_secs_f64());
    let report = json!({
        "device": device.info.name,
        "driver": device.info.driver,
        "validation": device.validation().is_some(),
        "quick": o.quick,
        "repeats": o.repeats,
        "overrides": o.overrides.iter().map(|(k, v)| json!({ "key": k, "value": v })).collect::<Vec<_>>(),
        "size": size,
        "max_spp": max_spp,
        "reference_spp": reference_spp,
        "configs": configs.iter().map(|c| c.label()).collect::<Vec<_>>(),
        "scenes": scene_json,
        "scaling": scaling,
        "samplers": samplers,
        "seconds": started.elapsed().as_secs_f64(),
    });
    neelab::output::write_atomically(&out.join("report.json"), |tmp| {
        std::fs::write(tmp, serde_json::to_string_pretty(&report).expect("JSON")).map_err(|e| e.to_string())
    })?;
    neelab::output::write_atomically(&out.join("report.md"), |tmp| {
        std::fs::write(tmp, &md).map_err(|e| e.to_string())
    })?;
    println!("{md}");
    println!("(written to {})", out.join("report.md").display());
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn repeats_and_baseline_are_parsed_and_zero_repeats_refused() {
        let args = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let o =
            super::BenchOptions::parse(&args(&["--repeats", "3", "--baseline", "mis · tree · area · power"])).unwrap();
        assert_eq!((o.repeats, o.baseline.as_str()), (3, "mis · tree · area · power"));
        assert_eq!(super::BenchOptions::parse(&[]).unwrap().repeats, 1);
        let e = super::BenchOptions::parse(&args(&["--repeats", "0"])).err().unwrap();
        assert!(e.to_string().contains("--repeats"), "{e}");
    }

    /// `--quick` on one tiny scene writes the report, the JSON with every field, and the plot.
    #[test]
    fn a_quick_run_writes_report_json_and_plots() {
        let root = crate::workspace_root();
        let out = tempfile::tempdir().unwrap();
        let args: Vec<String> = [
            "--quick",
            "--scenes",
            "cornell",
            "--size",
            "16",
            "--max-spp",
            "16",
            "--reference-spp",
            "256",
            "--no-scaling",
            "--repeats",
            "2",
            "--out",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain([out.path().display().to_string()])
        .collect();
        super::bench(&root, &super::BenchOptions::parse(&args).unwrap()).unwrap();
        for f in ["report.md", "report.json", "cornell.png"] {
            assert!(out.path().join(f).is_file(), "{f} missing");
        }
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.path().join("report.json")).unwrap()).unwrap();
        let scene = &json["scenes"]["cornell"];
        let runs = scene["runs"].as_array().unwrap();
        assert_eq!(runs.len(), super::configs(true).len());
        for run in runs {
            let series = run["series"].as_array().unwrap();
            assert_eq!(series.iter().map(|p| p["spp"].as_u64().unwrap()).collect::<Vec<_>>(), vec![1, 2, 4, 8, 16]);
            for field in ["seconds", "wall_seconds", "rel_mse", "rel_mse_raw", "flip", "ratio", "ratio_se"] {
                assert!(series.iter().all(|p| p[field].is_number()), "{field}");
            }
            for field in
                ["slope", "biased", "rel_mse_at_equal_time", "efficiency_vs_bsdf", "time_to_1e-2", "time_to_1e-3"]
            {
                assert!(!run["analysis"][field].is_null(), "{field} in {}", run["config"]["label"]);
            }
            // relMSE·s is the last snapshot's relMSE times its seconds.
            let last = series.last().unwrap();
            let product = last["rel_mse"].as_f64().unwrap() * last["seconds"].as_f64().unwrap();
            let written = run["analysis"]["rel_mse_seconds_final"].as_f64().unwrap();
            // (JSON's decimal round trip may move the last bit.)
            assert!((written - product).abs() <= 1e-12 * product.abs(), "relMSE·s {written}, expected {product}");
        }
        let double = runs.iter().find(|r| r["config"]["integrator"] == "nee+bsdf").unwrap();
        assert_eq!(double["analysis"]["biased"], true, "double counting is flagged");
        for field in ["specialised_ms_per_spp", "all_features_ms_per_spp", "all_aovs_ms_per_spp"] {
            assert!(scene["feature_cost"][field].as_f64().unwrap() > 0.0, "{field}");
        }
        let ceiling = &scene["ceiling"];
        for kernel in ["primary", "incoherent", "shadow", "mis-mix"] {
            assert!(ceiling["kernels"][kernel]["pipeline"]["rays_per_second"].as_f64().unwrap() > 0.0, "{kernel}");
        }
        assert!(ceiling["mis"]["pipeline"]["rays_per_second"].as_f64().unwrap() > 0.0);
        assert!(ceiling["mis_over_bare_trace"]["pipeline"].as_f64().unwrap() > 0.0);
        assert!(ceiling["default_backend"].is_string());
        // Two repeats: every configuration's two equal-time values, and its gain over the
        // baseline (the baseline's own: exactly 1).
        let repeats = &scene["repeats"];
        assert_eq!(repeats["repeats"], 2);
        let rows = repeats["configs"].as_array().unwrap();
        assert_eq!(rows.len(), runs.len());
        for row in rows {
            assert_eq!(row["rel_mse_at_equal_time"].as_array().unwrap().len(), 2, "{}", row["label"]);
            assert!(row["gain_at_equal_time"]["geometric_mean"].as_f64().unwrap() > 0.0, "{}", row["label"]);
        }
        let baseline = rows.iter().find(|r| r["label"] == super::DEFAULT_BASELINE).unwrap();
        assert_eq!(baseline["gain_at_equal_time"]["geometric_mean"].as_f64().unwrap(), 1.0);
        assert!(std::fs::read_to_string(out.path().join("report.md")).unwrap().contains("Over 2 repeats"));
        // The reference is cached: a second run reads it.
        assert!(std::fs::read_dir(out.path().join("cache")).unwrap().count() == 1);
    }
}
