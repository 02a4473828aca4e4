//! What accuracy costs in time (docs/benchmarks.md): for every configuration of the estimator
//! (integrator × light sampler × triangle sampling × MIS heuristic × sampler, `config`), one
//! progressive render snapshotted at 1, 2, 4, … spp — GPU time (timestamp queries) and wall
//! clock, and against a reference its relMSE (mean (x − ref)²/(ref² + 0.01), less the
//! reference's own share), FLIP and the mean ratio with its standard error (bias). Per scene:
//! relMSE at equal time, time to 1e-2 and 1e-3, efficiency against `bsdf`, the fitted slope (a
//! biased estimator flagged with the floor it stalls at), the winner; what scene
//! specialisation and AOVs cost; the platform's ceiling. Output: `report.md`, `report.json`
//! (every number), `<scene>.png` (log-log relMSE against seconds).
//!
//! Two callers: `neelab bench SCENE…` (`run`: any scene, a wall-clock `--budget`, a reference
//! rendered by a pilot-chosen unbiased estimator or read from a merge, `--write-settings`) and
//! `cargo xtask bench` (the suite's scenes and the scaling sweeps around the same
//! `bench_scene`). Application code: errors are `anyhow`'s, each with the context a user needs.
pub mod analysis;
pub mod ceiling;
pub mod config;
pub mod measure;
pub mod plot;
pub mod reference_file;
pub mod repeats;
pub mod report;

pub use config::{configs, Config, DEFAULT_BASELINE};

use crate::render::{RenderSettings, TriangleSampling};
use crate::scene::Scene;
use crate::vk::Device;
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use measure::Reference;
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Where a scene's reference comes from.
#[derive(Debug, Clone)]
pub enum ReferenceSource {
    /// Rendered (`measure::reference_settings`) to `spp` and cached. `pick`: choose its
    /// triangle sampling by a pilot (`measure::pick_reference_estimator`) rather than area.
    Render { spp: u32, pick: bool },
    /// A render of merged sample ranges, checked against the scene (`reference_file`).
    File(PathBuf),
}

/// What a bench run measures, for every scene alike.
#[derive(Debug, Clone)]
pub struct BenchPlan {
    /// The snapshots go to this many spp (or until the budget's share runs out).
    pub max_spp: u32,
    pub configs: Vec<Config>,
    /// Every configuration rendered this many times, seeds `base.seed`, `base.seed + 1`, …
    pub repeats: u32,
    /// The configuration the repeats' gains are relative to (a label).
    pub baseline: String,
    /// The ceiling section with launches of at least this many seconds (None: left out).
    pub ceiling_seconds: Option<f64>,
    /// Scene specialisation and AOV cost at this spp per pass (None: left out).
    pub feature_cost_spp: Option<u32>,
    /// Where rendered references are cached.
    pub cache: PathBuf,
    /// Where the report and the plots go.
    pub out: PathBuf,
}

/// One scene of a run.
pub struct SceneBench<'a> {
    pub name: String,
    pub scene: &'a Scene,
    /// Size, bounces and the `--set` keys; the configurations replace the estimator.
    pub base: RenderSettings,
    pub reference: ReferenceSource,
    /// Wall-clock seconds the scene may take, reference included (None: unbounded).
    pub budget: Option<f64>,
}

/// What one scene's bench gave: its report section, its JSON and its ranking.
pub struct SceneOutcome {
    pub markdown: String,
    pub json: Value,
    pub result: report::SceneResult,
    /// Seconds of the feature cost and the ceiling: measurements of the device, outside the
    /// budget (which is for the estimators' comparison).
    pub outside_budget_seconds: f64,
}

fn progress(len: u64) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(ProgressStyle::with_template("  {bar:30} {pos}/{len} {msg}").expect("static template"));
    bar
}

/// Shares of a scene's budget: the reference's (when it is rendered, pilot included) and each
/// configuration's. The reference gets 40 %: its noise is subtracted from every measurement,
/// but a reference much noisier than the configurations' final renders leaves their relMSE
/// measured by a difference of two noisy numbers.
const REFERENCE_SHARE: f64 = 0.4;
const PILOT_SHARE: f64 = 0.05;

/// Benches one scene: reference, every configuration's series (× repeats), the analysis, the
/// plot, and (where the plan asks) feature cost and ceiling.
pub fn bench_scene(device: &Arc<Device>, plan: &BenchPlan, s: &SceneBench) -> Result<SceneOutcome> {
    let started = Instant::now();
    let name = &s.name;
    // Every variant the scene's renders use, compiled before anything is timed.
    let series_base = RenderSettings { spp: plan.max_spp, ..s.base.clone() };
    let mut renders: Vec<RenderSettings> =
        plan.configs.iter().map(|c| measure::series_settings(c.settings(&series_base))).collect();
    if let ReferenceSource::Render { spp, .. } = &s.reference {
        for ts in [TriangleSampling::Area, TriangleSampling::SolidAngle] {
            renders.push(measure::pilot_settings(&s.base, ts));
            renders.push(measure::reference_settings(&s.base, *spp, ts));
        }
    }
    let bench_scene = measure::BenchScene::new(device, s.scene, &s.base, &renders)?;
    eprintln!(
        "  setup: {} shader variants compiled and run once in {:.1} s",
        bench_scene.variants, bench_scene.setup_seconds
    );
    // The budget's shares are of what the setup left.
    let budget_after_setup = s.budget.map(|b| (b - bench_scene.setup_seconds).max(0.0));
    // What the pilot measured, when it picked the reference's estimator.
    let mut pilot_json: Option<Value> = None;
    let reference: Reference = match &s.reference {
        ReferenceSource::File(path) => measure::file_reference(path, s.scene, &s.base)?,
        ReferenceSource::Render { spp, pick } => {
            // The pilot's rate (spp per second) of the estimator it picked.
            let mut pilot_rate = None;
            let triangle_sampling = if *pick {
                let seconds = budget_after_setup.map_or(1.0, |b| b * PILOT_SHARE / 2.0);
                let (ts, pilot) = measure::pick_reference_estimator(&bench_scene, &s.base, seconds)?;
                let picked = pilot["picked"].clone();
                pilot_rate = pilot["candidates"]
                    .as_array()
                    .and_then(|c| c.iter().find(|c| c["triangle_sampling"] == picked))
                    .and_then(|c| Some(c["spp"].as_f64()? / c["seconds"].as_f64()?.max(1e-9)));
                pilot_json = Some(pilot);
                ts
            } else {
                TriangleSampling::Area
            };
            let settings = measure::reference_settings(&s.base, *spp, triangle_sampling);
            let seconds = budget_after_setup.map(|b| {
                (b * REFERENCE_SHARE - (started.elapsed().as_secs_f64() - bench_scene.setup_seconds)).max(0.0)
            });
            eprintln!(
                "  reference: mis · tree · {} · independent, {}…",
                crate::cli::keys::value_name(triangle_sampling),
                seconds.map_or(format!("{spp} spp"), |t| format!("up to {spp} spp or {t:.0} s"))
            );
            let expected_spp = seconds.zip(pilot_rate).map(|(t, rate)| t * rate);
            measure::rendered_reference(&bench_scene, &plan.cache, name, s.scene, settings, seconds, expected_spp)?
        }
    };
    let reference_seconds_used = started.elapsed().as_secs_f64();
    // What is left of the budget, shared evenly by the renders still to come: one that ran
    // over (its renderer's setup, the 8-spp floor) is paid for by the others.
    let renders = (plan.configs.len() as u32 * plan.repeats).max(1);
    let mut renders_left = renders;
    let mut largest_share: f64 = 0.0;
    let bar = progress(renders as u64);
    // Repeats one after another, each over every configuration: the configurations a gain
    // compares are rendered minutes apart, whatever the machine's speed drifts to.
    let mut all_repeats: Vec<repeats::Repeat> = Vec::new();
    for repeat in 0..plan.repeats {
        let seeded = RenderSettings { seed: s.base.seed + repeat, spp: plan.max_spp, ..s.base.clone() };
        let mut runs = Vec::new();
        for config in &plan.configs {
            bar.set_message(config.label());
            let share = s.budget.map(|b| ((b - started.elapsed().as_secs_f64()) / renders_left as f64).max(0.0));
            largest_share = largest_share.max(share.unwrap_or(0.0));
            renders_left -= 1;
            let (points, rays) = measure::series(&bench_scene, config.settings(&seeded), &reference, share)?;
            let last = points.last().expect("points");
            bar.suspend(|| {
                eprintln!(
                    "  {:<40} {:>4} spp {:.3} s relMSE {:.3e}{}",
                    config.label(),
                    last.spp,
                    last.seconds,
                    last.rel_mse,
                    if plan.repeats > 1 { format!(" (seed {})", seeded.seed) } else { String::new() }
                )
            });
            bar.inc(1);
            runs.push((*config, points, rays));
        }
        all_repeats.push(runs);
    }
    bar.finish_and_clear();
    let runs = &all_repeats[0];
    let result = report::analyse(name, runs);
    plot::convergence(&plan.out.join(format!("{name}.png")), name, runs)?;
    let device_measurements = std::time::Instant::now();
    let features = match plan.feature_cost_spp {
        Some(spp) => Some(ceiling::feature_cost(device, s.scene, &s.base, spp)?),
        None => None,
    };
    let ceiling = match plan.ceiling_seconds {
        Some(t) => Some(ceiling::ceiling(device, s.scene, &s.base, t)?),
        None => None,
    };
    let outside_budget_seconds = device_measurements.elapsed().as_secs_f64();
    let in_budget_seconds = started.elapsed().as_secs_f64() - outside_budget_seconds;
    let mut md = result.markdown.clone();
    if let Some(budget) = s.budget {
        let spp: Vec<u32> = runs.iter().filter_map(|(_, p, _)| p.last().map(|p| p.spp)).collect();
        let _ = writeln!(
            md,
            "\nBudget {budget:.0} s for this scene: compiling its {} shader variants (and their first run) took {:.1} s, the reference {:.1} s ({} spp), then each of {renders} \
             renders an equal share of what was left (at most {:.1} s), reaching {}–{} spp; {:.1} s in all{}.{}",
            bench_scene.variants,
            bench_scene.setup_seconds,
            reference_seconds_used - bench_scene.setup_seconds,
            reference.about["spp"].as_u64().map_or_else(|| reference.about["samples"].to_string(), |n| n.to_string()),
            largest_share,
            spp.iter().min().copied().unwrap_or(0),
            spp.iter().max().copied().unwrap_or(0),
            in_budget_seconds,
            if outside_budget_seconds > 0.05 {
                format!(" (and {outside_budget_seconds:.1} s measuring the device, feature cost and ceiling: outside the budget)")
            } else {
                String::new()
            },
            if in_budget_seconds > 1.1 * budget {
                format!(
                    " **Over budget**: the floors (the setup, {} spp per reference, 8 spp per render) took more than it; \
                     a larger --budget or fewer --configs measure this scene better.",
                    measure::REFERENCE_MIN_SPP
                )
            } else {
                String::new()
            },
        );
    }
    let repeat_summary = (plan.repeats > 1).then(|| repeats::summarise(&all_repeats, s.base.seed, &plan.baseline));
    if let Some((_, table)) = &repeat_summary {
        md.push_str(table);
    }
    if let Some(f) = &features {
        let _ = writeln!(
            md,
            "\nScene specialisation: {:.2} ms/spp against {:.2} with every feature compiled in (`--all-features`): saves {:.0} %. \
             All AOVs: {:.2} ms/spp ({:.2}×).",
            f["specialised_ms_per_spp"].as_f64().unwrap_or(0.0),
            f["all_features_ms_per_spp"].as_f64().unwrap_or(0.0),
            100.0 * f["specialisation_saves"].as_f64().unwrap_or(0.0),
            f["all_aovs_ms_per_spp"].as_f64().unwrap_or(0.0),
            f["all_aovs_ms_per_spp"].as_f64().unwrap_or(0.0) / f["specialised_ms_per_spp"].as_f64().unwrap_or(1.0).max(1e-12),
        );
    }
    if let Some(c) = &ceiling {
        md.push_str(&ceiling_markdown(c));
        md.push_str(&ceiling::reordering_markdown(c));
    }
    let mut entry = result.json.clone();
    let mut reference_json = reference.about.clone();
    reference_json["seconds"] = json!(reference.seconds);
    reference_json["noise_rel_mse"] = json!(reference.noise());
    if let Some(p) = pilot_json {
        reference_json["pilot"] = p;
    }
    entry["reference"] = reference_json;
    entry["budget_seconds"] = json!(s.budget);
    entry["seconds"] = json!(started.elapsed().as_secs_f64());
    entry["outside_budget_seconds"] = json!(outside_budget_seconds);
    entry["feature_cost"] = features.unwrap_or(Value::Null);
    entry["ceiling"] = ceiling.unwrap_or(Value::Null);
    entry["repeats"] = repeat_summary.map_or(Value::Null, |(json, _)| json);
    Ok(SceneOutcome { markdown: md, json: entry, result, outside_budget_seconds })
}

fn ceiling_markdown(c: &Value) -> String {
    let k = |kernel: &str, backend: &str| {
        c["kernels"][kernel][backend]["rays_per_second"]
            .as_f64()
            .map_or("—".to_string(), |r| format!("{:.2}", r / 1e6))
    };
    let m = |backend: &str| {
        c["mis"][backend]["rays_per_second"].as_f64().map_or("—".to_string(), |r| format!("{:.2}", r / 1e6))
    };
    let q = |backend: &str| c["mis_over_bare_trace"][backend].as_f64().map_or("—".to_string(), |r| format!("{r:.2}"));
    let all = |f: &dyn Fn(&str) -> String| ["pipeline", "query", "software"].map(f).join(" / ");
    format!(
        "\nCeiling (M rays/s, pipeline / ray query / software BVH): primary {}, incoherent {}, shadow {}, mis ray mix {}. \
         The full `mis` integrator: {} M rays/s = **{}** of the bare trace with its ray mix \
         (device default backend: {}).\n\n",
        all(&|b| k("primary", b)),
        all(&|b| k("incoherent", b)),
        all(&|b| k("shadow", b)),
        all(&|b| k("mis-mix", b)),
        all(&m),
        all(&q),
        c["default_backend"].as_str().unwrap_or("?"),
    )
}

/// The report's opening paragraph: what was measured and how.
pub fn header_markdown(device: &Device, size: &str, max_spp: u32, reference: &str, command: &str) -> String {
    format!(
        "# What accuracy costs in time — {}\n\n\
         {size} pixels; each configuration rendered progressively to {max_spp} spp and measured at every power of two (GPU \
         time from timestamp queries); references: {reference}. relMSE = mean (x − ref)² / (ref² + \
         0.01), less the reference's own expected share (its per-pixel variance; they are independent, so the errors add). \
         Efficiency = relMSE of `bsdf` / relMSE at equal time. Slope: least squares of log relMSE against log seconds \
         from 4 spp (−1 for an unbiased estimator). relMSE·s: the final relMSE times its seconds (Veach's inverse efficiency: \
         for an estimator whose relMSE falls as 1/t it does not depend on the budget; equal time compares at the cheapest \
         configuration's total, where one whose samples are correlated early on may still be far from its final rate). `{command}`{}.\n",
        device.info.name,
        if device.validation().is_some() { " — **with validation on: times are not representative**" } else { "" }
    )
}

/// The closing section: each scene's winner and the sampler verdict over the scenes.
pub fn winners_markdown(
    outcomes: &[(String, &SceneOutcome)],
    scenes: &serde_json::Map<String, Value>,
) -> (String, Value) {
    let mut summary = String::from("\n## Winners\n\n| scene | |\n|---|---|\n");
    for (name, o) in outcomes {
        let _ = writeln!(summary, "| {name} | {} |", o.json["winner"].as_str().unwrap_or("").replace('|', "/"));
    }
    let samplers = report::sampler_verdict(scenes);
    if let Some(sentence) = samplers["sentence"].as_str() {
        let _ = writeln!(summary, "\n**Samplers.** {sentence}");
    }
    (summary, samplers)
}

/// The configuration that wins over every scene: one scene's winner; over several, the one
/// converging on all with the lowest geometric mean of its relMSE at equal time over the
/// scene's best (so no scene's scale dominates). None when none converges everywhere.
pub fn overall_winner(results: &[&report::SceneResult]) -> Option<(Config, f64)> {
    let first = results.first()?;
    let mut best: Option<(Config, f64)> = None;
    for (config, _) in &first.ranking {
        let mut log_sum = 0.0;
        let mut everywhere = true;
        for r in results {
            let best_here = r.ranking.first().map(|b| b.1);
            match (r.ranking.iter().find(|(c, _)| c == config), best_here) {
                (Some((_, v)), Some(b)) if *v > 0.0 && b > 0.0 => log_sum += (v / b).ln(),
                _ => everywhere = false,
            }
        }
        if everywhere {
            let g = (log_sum / results.len() as f64).exp();
            if best.is_none_or(|(_, b)| g < b) {
                best = Some((*config, g));
            }
        }
    }
    best
}

/// Writes `report.md` and `report.json` into `out`, atomically.
pub fn write_report(out: &Path, md: &str, report: &Value) -> Result<()> {
    crate::output::write_atomically(&out.join("report.json"), |tmp| {
        std::fs::write(tmp, serde_json::to_string_pretty(report).expect("JSON")).map_err(|e| e.to_string())
    })?;
    crate::output::write_atomically(&out.join("report.md"), |tmp| std::fs::write(tmp, md).map_err(|e| e.to_string()))?;
    Ok(())
}

/// `neelab bench`'s request (docs/benchmarks.md, "neelab bench"): the CLI's flags, resolved.
#[derive(Debug, Clone)]
pub struct UserBench {
    pub scenes: Vec<PathBuf>,
    pub configs: Option<Vec<String>>,
    /// Wall-clock seconds for the whole run, references included.
    pub budget: Option<f64>,
    pub reference: Option<PathBuf>,
    pub reference_spp: Option<u32>,
    pub out: PathBuf,
    /// Where rendered references are cached (None: `default_cache`).
    pub cache: Option<PathBuf>,
    pub write_settings: Option<PathBuf>,
    /// The longer side of the bench's image (the scene's aspect kept).
    pub size: u32,
    pub max_spp: Option<u32>,
    pub all_configs: bool,
    pub ceiling: bool,
    pub overrides: Vec<(String, String)>,
    pub device: Option<String>,
    /// The command line, for the report.
    pub command: String,
}

/// The default cache of rendered references: `$XDG_CACHE_HOME/neelab/references`, else
/// `~/.cache/neelab/references`, else `DIR/cache`.
fn default_cache(out: &Path) -> PathBuf {
    std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .map(|c| c.join("neelab/references"))
        .unwrap_or_else(|| out.join("cache"))
}

/// The bench's image size for `scene`: its own aspect (its `[render]` size), the longer side
/// `longer` pixels.
pub fn bench_size(scene: &Scene, longer: u32) -> (u32, u32) {
    let s = RenderSettings::from_scene_file(&scene.render);
    let (w, h) = (s.width.max(1) as f64, s.height.max(1) as f64);
    let scale = longer as f64 / w.max(h);
    (((w * scale).round() as u32).max(1), ((h * scale).round() as u32).max(1))
}

/// `neelab bench`: every scene of the request through `bench_scene`, the report, and the
/// winner as a settings file.
pub fn run(req: &UserBench) -> Result<()> {
    let run_started = Instant::now();
    plot::register_system_font()?;
    if req.reference.is_some() && req.scenes.len() > 1 {
        bail!("--reference is one scene's reference: bench one scene with it (or none)");
    }
    std::fs::create_dir_all(&req.out).with_context(|| format!("creating {}", req.out.display()))?;
    let mut scenes = Vec::new();
    for path in &req.scenes {
        scenes.push(Scene::load(path)?);
    }
    let device = Device::new(&crate::vk::DeviceOptions::from_env(req.device.clone()))?;
    if device.validation().is_some() {
        eprintln!("warning: Vulkan validation is on: timings include its overhead (a release build without NEELAB_VALIDATION is representative)");
    }
    let configs = config::filtered(!req.all_configs, req.configs.as_deref());
    let max_spp = req.max_spp.unwrap_or(if req.budget.is_some() { 1 << 16 } else { 256 });
    let reference_spp = req.reference_spp.unwrap_or(if req.budget.is_some() { 1 << 16 } else { 4096 });
    let plan = BenchPlan {
        max_spp,
        configs,
        repeats: 1,
        baseline: DEFAULT_BASELINE.to_string(),
        ceiling_seconds: req.ceiling.then_some(0.25),
        feature_cost_spp: (req.budget.is_none()).then_some(8),
        cache: req.cache.clone().unwrap_or_else(|| default_cache(&req.out)),
        out: req.out.clone(),
    };
    let reference_text = match (&req.reference, req.budget) {
        (Some(p), _) => format!("read from `{}`", p.display()),
        (None, Some(_)) => format!(
            "`mis` with the light tree, independent samples, its triangle sampling picked by a pilot; up to {reference_spp} spp within {:.0} % of each scene's budget; cached by scene content and settings",
            100.0 * REFERENCE_SHARE
        ),
        (None, None) => format!("`mis` with the light tree, independent samples, its triangle sampling picked by a pilot, at {reference_spp} spp; cached by scene content and settings"),
    };
    let mut md = String::new();
    let mut outcomes: Vec<(String, SceneOutcome)> = Vec::new();
    let mut scene_json = serde_json::Map::new();
    let sizes: Vec<String> =
        scenes.iter().map(|s| format!("{}×{}", bench_size(s, req.size).0, bench_size(s, req.size).1)).collect();
    md.push_str(&header_markdown(&device, &sizes.join(", "), max_spp, &reference_text, &req.command));
    if let Some(b) = req.budget {
        let _ = writeln!(md, "\nBudget: {b:.0} s for the whole run, shared by the scenes; feature cost left out.\n");
    }
    for (i, (path, scene)) in req.scenes.iter().zip(&scenes).enumerate() {
        let (width, height) = bench_size(scene, req.size);
        let mut base = RenderSettings { width, height, seed: 1, ..RenderSettings::from_scene_file(&scene.render) };
        for (key, value) in &req.overrides {
            let mut camera = crate::cli::keys::CameraOverride::default();
            let known = crate::cli::keys::apply_render_key(&mut base, &mut camera, key, value)
                .map_err(|e| anyhow::anyhow!("--set {key}={value}: {e}"))?;
            if !known || !camera.is_empty() {
                bail!("--set {key}={value}: not a render setting the bench can vary (docs/settings.md; camera keys are not)");
            }
        }
        base.validate().map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        // The scene's share of what is left.
        let budget = req.budget.map(|b| (b - run_started.elapsed().as_secs_f64()).max(0.0) / (scenes.len() - i) as f64);
        let mut name = scene.name.clone();
        while outcomes.iter().any(|(n, _)| *n == name) {
            name.push('_');
        }
        eprintln!("{name} ({}):", path.display());
        let reference = match &req.reference {
            Some(p) => ReferenceSource::File(p.clone()),
            None => ReferenceSource::Render { spp: reference_spp, pick: true },
        };
        let outcome = bench_scene(&device, &plan, &SceneBench { name: name.clone(), scene, base, reference, budget })?;
        md.push_str(&outcome.markdown);
        scene_json.insert(name.clone(), outcome.json.clone());
        outcomes.push((name, outcome));
    }
    let refs: Vec<(String, &SceneOutcome)> = outcomes.iter().map(|(n, o)| (n.clone(), o)).collect();
    let (summary, samplers) = winners_markdown(&refs, &scene_json);
    md.push_str(&summary);
    let results: Vec<&report::SceneResult> = outcomes.iter().map(|(_, o)| &o.result).collect();
    let winner = overall_winner(&results);
    match &winner {
        Some((c, g)) if results.len() > 1 => {
            let _ = writeln!(
                md,
                "\nOver all scenes: **{}** (relMSE at equal time {g:.2}× the best, geometric mean).",
                c.label()
            );
        }
        _ => {}
    }
    // Without a winner there are no settings to write: the report is still written, then the
    // run fails.
    let mut settings_error = None;
    if let (Some(_), None) = (&req.write_settings, &winner) {
        settings_error = Some("--write-settings: no configuration converged on every scene; nothing written");
        let _ = writeln!(
            md,
            "
No configuration converged on every scene: no settings written."
        );
    }
    if let (Some(path), Some((config, _))) = (&req.write_settings, &winner) {
        let text = format!(
            "# The winner of `{}`: {}\n# (`neelab render SCENE --settings FILE`; the estimator only: size, camera and spp stay the scene's)\n{}\n",
            req.command,
            config.label(),
            config::settings_lines(config).join("\n")
        );
        crate::output::write_atomically(path, |tmp| std::fs::write(tmp, text).map_err(|e| e.to_string()))?;
        let _ = writeln!(md, "\nThe winner's settings: `{}` (`neelab render --settings`).", path.display());
    }
    let total = run_started.elapsed().as_secs_f64();
    let outside_budget: f64 = outcomes.iter().map(|(_, o)| o.outside_budget_seconds).sum();
    let _ = writeln!(
        md,
        "\nTotal bench time: {total:.0} s{}{}.",
        req.budget.map_or(String::new(), |b| format!(" (budget {b:.0} s)")),
        if outside_budget > 0.05 {
            format!(", {outside_budget:.0} s of it measuring the device (outside the budget)")
        } else {
            String::new()
        }
    );
    if let Some(b) = req.budget.filter(|&b| total - outside_budget > 1.1 * b) {
        eprintln!(
            "warning: the bench took {total:.0} s of a {b:.0} s budget: the floors (shader compiles, {} spp per reference, 8 spp per render) \
             need more on this machine; see each scene's budget line in the report",
            measure::REFERENCE_MIN_SPP
        );
    }
    let report = json!({
        "device": device.info.name,
        "driver": device.info.driver,
        "validation": device.validation().is_some(),
        "command": req.command,
        "budget_seconds": req.budget,
        "max_spp": max_spp,
        "reference_spp": reference_spp,
        "configs": plan.configs.iter().map(|c| c.label()).collect::<Vec<_>>(),
        "scenes": scene_json,
        "samplers": samplers,
        "winner": winner.map(|(c, g)| json!({ "label": c.label(), "geometric_mean_over_best": g })),
        "seconds": total,
    });
    write_report(&req.out, &md, &report)?;
    println!("{md}");
    println!("(written to {})", req.out.join("report.md").display());
    match settings_error {
        Some(e) => bail!(e),
        None => Ok(()),
    }
}
