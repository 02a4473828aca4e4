//! `cargo xtask bench [--quick] [--out DIR] [--scenes a,b] [--configs a,b] [--size N] [--max-spp N]
//! [--reference-spp N] [--reference-dir DIR] [--no-ceiling] [--no-scaling] [--set KEY=VALUE …]
//! [--repeats N] [--baseline LABEL]`: the bench suite. The measurement and the report are the
//! library's (`neelab::bench`, which `neelab bench SCENE` runs on any scene); this is the
//! suite around them — its scenes (those of `assets/scenes/` and the many-light rooms made at
//! bench time), one reference estimator for all (`mis` with the light tree at
//! `--reference-spp`, cached under a hash of the scene's content, the shaders and the settings),
//! feature cost and the platform's ceiling per scene, then the scaling sweeps: triangles 1k →
//! 1M, instancing, emissive triangles 1 → 100k, textured emitters. `--repeats` renders
//! everything N times (seeds 1…N) and adds each configuration's equal-time relMSE with its
//! standard error and its gain over the baseline with a 95 % interval. `--set` takes the
//! settings keys of `neelab render --set` (docs/settings.md) and applies them to every render
//! of the run, references included. `--quick` keeps a subset.
mod textured_lights;

use anyhow::{bail, Context, Result};
use neelab::bench::ceiling::ms_per_spp;
use neelab::bench::{bench_scene, BenchPlan, ReferenceSource, SceneBench, DEFAULT_BASELINE};
use neelab::lights::LightSamplerKind;
use neelab::render::{RenderSettings, Renderer};
use neelab::scene::Scene;
use neelab::shaders::ShaderSources;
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
    /// ranges, `neelab::bench::reference_file`), used where present instead of rendering one.
    pub reference_dir: Option<PathBuf>,
    pub ceiling: bool,
    pub scaling: bool,
    /// `--set KEY=VALUE`, in order: settings keys applied to every scene's base settings.
    pub overrides: Vec<(String, String)>,
    /// `--repeats N`: every configuration rendered N times (seeds 1…N); the report adds each
    /// one's equal-time relMSE with its standard error and its gain over `baseline` with a
    /// 95 % interval (`neelab::bench::repeats`). The tables, plots and verdicts are the first repeat's.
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
    neelab::bench::plot::register_system_font()?;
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
    let plan = BenchPlan {
        max_spp,
        configs: neelab::bench::config::filtered(o.quick, o.configs.as_deref()),
        repeats: o.repeats,
        baseline: o.baseline.clone(),
        ceiling_seconds: o.ceiling.then_some(if o.quick { 0.1 } else { 0.5 }),
        feature_cost_spp: Some(if o.quick { 4 } else { 16 }),
        cache: out.join("cache"),
        out: out.clone(),
    };
    let started = Instant::now();
    let reference_text = match &o.reference_dir {
        Some(d) => format!(
            "the merged renders in `{}` where present (`<scene>.exr`, their samples listed in report.json), otherwise `mis` with the light tree at {reference_spp} spp, cached",
            d.display()
        ),
        None => format!("`mis` with the light tree at {reference_spp} spp, cached"),
    };
    let command = format!(
        "{}{}",
        if o.quick { "cargo xtask bench --quick" } else { "cargo xtask bench" },
        o.overrides.iter().map(|(k, v)| format!(" --set {k}={v}")).collect::<String>()
    );
    let mut md = neelab::bench::header_markdown(&device, &format!("{size}²"), max_spp, &reference_text, &command);
    let mut scene_json = serde_json::Map::new();
    let mut outcomes = Vec::new();
    for name in &names {
        let path = scene_path(root, &out, name)?;
        let scene = Scene::load(&path).with_context(|| format!("bench scene {name}"))?;
        eprintln!("{name}:");
        let mut base = RenderSettings {
            width: size,
            height: size,
            spp: max_spp,
            seed: 1,
            ..RenderSettings::from_scene_file(&scene.render)
        };
        o.apply_overrides(&mut base)?;
        let reference = match o.reference_dir.as_ref().map(|d| d.join(format!("{name}.exr"))).filter(|p| p.exists()) {
            Some(p) => ReferenceSource::File(p),
            None => ReferenceSource::Render { spp: reference_spp, pick: false },
        };
        let outcome = bench_scene(
            &device,
            &plan,
            &SceneBench { name: name.clone(), scene: &scene, base, reference, budget: None },
        )?;
        md.push_str(&outcome.markdown);
        scene_json.insert(name.clone(), outcome.json.clone());
        outcomes.push((name.clone(), outcome));
    }
    let scaling = if o.scaling {
        eprintln!("scaling:");
        Some(scaling(&device, o.quick, size)?)
    } else {
        None
    };
    if let Some(s) = &scaling {
        scaling_markdown(s, &mut md);
    }
    let refs: Vec<(String, &neelab::bench::SceneOutcome)> = outcomes.iter().map(|(n, o)| (n.clone(), o)).collect();
    let (summary, samplers) = neelab::bench::winners_markdown(&refs, &scene_json);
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
        "configs": plan.configs.iter().map(|c| c.label()).collect::<Vec<_>>(),
        "scenes": scene_json,
        "scaling": scaling,
        "samplers": samplers,
        "seconds": started.elapsed().as_secs_f64(),
    });
    neelab::bench::write_report(&out, &md, &report)?;
    println!("{md}");
    println!("(written to {})", out.join("report.md").display());
    Ok(())
}

/// The scaling sweeps' tables.
fn scaling_markdown(s: &Value, md: &mut String) {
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
    let _ =
        writeln!(md, "\n| emissive triangles | uniform ms/spp | power ms/spp | light tables |\n|---:|---:|---:|---:|");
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
    textured_lights::markdown(&s["textured_emitters"], md);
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
        assert_eq!(runs.len(), neelab::bench::configs(true).len());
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
        let baseline = rows.iter().find(|r| r["label"] == neelab::bench::DEFAULT_BASELINE).unwrap();
        assert_eq!(baseline["gain_at_equal_time"]["geometric_mean"].as_f64().unwrap(), 1.0);
        assert!(std::fs::read_to_string(out.path().join("report.md")).unwrap().contains("Over 2 repeats"));
        // The reference is cached: a second run reads it.
        assert!(std::fs::read_dir(out.path().join("cache")).unwrap().count() == 1);
    }
}
