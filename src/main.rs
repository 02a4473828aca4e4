//! The `neelab` command line. Exit codes: 0 success, 1 bad input or failure, 2 no usable
//! ray-tracing device (or bad command-line usage, as clap reports it).
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use neelab::lights::{LightList, LightSamplerKind};
use neelab::output::{write_exr, write_exr_with_aovs, write_false_colour_png, write_png, RenderStats};
use neelab::render::{
    Aov, Integrator, OffsetMode, RenderOverrides, RenderSettings, Renderer, ShaderFeatures, TriangleSampling,
};
use neelab::sampling::mis::MisHeuristic;
use neelab::scene::{Environment, Scene};
use neelab::shaders::ShaderSources;
use neelab::vk::{list_devices, Device, DeviceOptions};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(name = "neelab", version, about = "A Vulkan ray-tracing path tracer for getting next event estimation right")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene (the built-in default scene without SCENE) to a linear EXR.
    Render(Box<RenderArgs>),
    /// Print the load summary of a scene: triangles, lights, materials, bounds, features.
    Info {
        /// Scene file (.toml, .obj, .gltf, .glb); the default scene without it.
        scene: Option<PathBuf>,
    },
    /// List Vulkan devices and whether each can run neelab.
    Devices,
    /// List the AOVs `--aov` accepts, with what each holds.
    Aovs,
}

#[derive(Args)]
struct RenderArgs {
    /// Scene file (.toml, .obj, .gltf, .glb); the built-in default scene without it.
    scene: Option<PathBuf>,
    /// Output EXR (default: <scene name>.exr in the current folder).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Also write a tonemapped sRGB PNG (linear values clamped to [0, 1]).
    #[arg(long)]
    png: Option<PathBuf>,
    /// Samples per pixel (overrides the scene file's [render] spp; default 64).
    #[arg(long)]
    spp: Option<u32>,
    /// Image width in pixels (overrides [render] width; default 256).
    #[arg(long)]
    width: Option<u32>,
    /// Image height in pixels (overrides [render] height; default 256).
    #[arg(long)]
    height: Option<u32>,
    /// At most this many scattering events per path (0 = emitters seen directly only;
    /// overrides [render] max_bounces; default 8).
    #[arg(long)]
    max_bounces: Option<u32>,
    /// Random seed (overrides [render] seed; default 0). Same seed, same device: same bits.
    #[arg(long)]
    seed: Option<u32>,
    /// bsdf | nee | nee+bsdf (double counting, wrong on purpose) | mis.
    #[arg(long, value_enum, default_value_t = Integrator::Mis)]
    integrator: Integrator,
    /// How NEE chooses a light.
    #[arg(long, value_enum, default_value_t = LightSamplerKind::Power)]
    light_sampler: LightSamplerKind,
    /// How NEE picks a point on a triangle light.
    #[arg(long, value_enum, default_value_t = TriangleSampling::Area)]
    triangle_sampling: TriangleSampling,
    /// MIS heuristic of the `mis` integrator.
    #[arg(long, value_enum, default_value_t = MisHeuristic::Power)]
    mis_heuristic: MisHeuristic,
    /// fixed: origin + n × shadow offset; robust: Wächter & Binder's ulp offset.
    #[arg(long, value_enum, default_value_t = OffsetMode::Fixed)]
    offset_mode: OffsetMode,
    /// Samples per pixel per pass (one ray-tracing launch).
    #[arg(long, default_value_t = 1)]
    samples_per_pass: u32,
    /// Russian roulette after this many scattering events.
    #[arg(long, default_value_t = 3)]
    rr_start: u32,
    /// Ray origin offset along the geometric normal, in world units (--offset-mode fixed).
    #[arg(long, default_value_t = 1e-4)]
    shadow_offset: f32,
    /// Shadow rays end at distance × (1 − E).
    #[arg(long, default_value_t = 1e-3)]
    tmax_epsilon: f32,
    /// Use the ray-tracing device whose name contains NAME (see `neelab devices`).
    #[arg(long, value_name = "NAME")]
    device: Option<String>,
    /// Also fill these AOVs (`all` or a comma-separated list) and write them as layers of
    /// the output EXR (beauty stays R, G, B; others are `<name>.R/G/B`).
    #[arg(long, value_name = "all|LIST")]
    aov: Option<String>,
    /// Write a false-colour PNG (with a scale bar) per AOV into DIR.
    #[arg(long, value_name = "DIR")]
    aov_png: Option<PathBuf>,
    /// Debug: scale the light pdf the BSDF-hit side of MIS uses (1 = correct; anything else is
    /// a planted bug that `--aov mis_audit` shows).
    #[arg(long, default_value_t = 1.0)]
    debug_light_pdf_scale: f32,
    /// Write render statistics as JSON.
    #[arg(long, value_name = "PATH")]
    stats_json: Option<PathBuf>,
    /// Read shaders from DIR instead of the embedded copies.
    #[arg(long, value_name = "DIR")]
    shader_dir: Option<PathBuf>,
    /// No progress bar.
    #[arg(short, long)]
    quiet: bool,
}

/// An error and the exit code it maps to.
struct Failure {
    message: String,
    code: u8,
}

impl<E: std::fmt::Display> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure { message: e.to_string(), code: 1 }
    }
}

fn device_failure(e: neelab::vk::VkError) -> Failure {
    let code = if e.is_no_device() { 2 } else { 1 };
    Failure { message: e.to_string(), code }
}

fn load_scene(path: Option<&Path>) -> Result<Scene, Failure> {
    Ok(match path {
        Some(p) => Scene::load(p)?,
        None => Scene::load_default()?,
    })
}

fn render(args: RenderArgs) -> Result<(), Failure> {
    let setup_start = Instant::now();
    let scene = load_scene(args.scene.as_deref())?;
    for w in &scene.stats.warnings {
        eprintln!("warning: {w}");
    }
    let overrides = RenderOverrides {
        width: args.width,
        height: args.height,
        spp: args.spp,
        max_bounces: args.max_bounces,
        seed: args.seed,
    };
    let settings = RenderSettings {
        integrator: args.integrator,
        samples_per_pass: args.samples_per_pass,
        rr_start_bounce: args.rr_start,
        ray_offset: args.shadow_offset,
        tmax_epsilon: args.tmax_epsilon,
        light_sampler: args.light_sampler,
        triangle_sampling: args.triangle_sampling,
        mis_heuristic: args.mis_heuristic,
        offset_mode: args.offset_mode,
        debug_light_pdf_scale: args.debug_light_pdf_scale,
        aovs: match &args.aov {
            Some(list) => Aov::parse_list(list).map_err(|m| Failure { message: format!("--aov: {m}"), code: 1 })?,
            None if args.aov_png.is_some() => Aov::ALL.to_vec(),
            None => Vec::new(),
        },
        ..RenderSettings::resolve(&scene.render, &overrides)
    };
    settings.validate().map_err(|m| Failure { message: format!("invalid settings: {m}"), code: 1 })?;
    let output = args.output.clone().unwrap_or_else(|| PathBuf::from(format!("{}.exr", scene.name)));
    // Fail before rendering, not after, when an output cannot be written.
    for path in [Some(&output), args.png.as_ref(), args.stats_json.as_ref()].into_iter().flatten() {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty() && !d.is_dir()) {
            return Err(Failure {
                message: format!("{}: folder {} does not exist", path.display(), dir.display()),
                code: 1,
            });
        }
    }
    let device = Device::new(&DeviceOptions::from_env(args.device.clone())).map_err(device_failure)?;
    let sources = match &args.shader_dir {
        Some(dir) => ShaderSources::from_dir(dir)?,
        None => ShaderSources::from_env()?,
    };
    let mut renderer = Renderer::new(&device, &scene, settings.clone(), sources)?;
    let setup_seconds = setup_start.elapsed().as_secs_f64();

    let progress = if args.quiet { ProgressBar::hidden() } else { ProgressBar::new(settings.spp as u64) };
    progress.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} spp  {elapsed_precise} (eta {eta})")
            .expect("static template"),
    );
    while !renderer.is_complete() {
        let taken = renderer.render_pass()?;
        progress.inc(taken as u64);
    }
    progress.finish_and_clear();
    let image = renderer.image()?;
    let totals = renderer.totals();
    if device.validation_error_count() > 0 {
        return Err(Failure {
            message: format!("{} Vulkan validation messages (see above)", device.validation_error_count()),
            code: 1,
        });
    }
    if settings.aovs.is_empty() {
        write_exr(&output, &image)?;
    } else {
        let layers = renderer.aov_layers()?;
        write_exr_with_aovs(&output, &image, &layers)?;
        if let Some(dir) = &args.aov_png {
            std::fs::create_dir_all(dir)
                .map_err(|e| Failure { message: format!("{}: {e}", dir.display()), code: 1 })?;
            for layer in &layers {
                write_false_colour_png(&dir.join(format!("{}.png", layer.aov.name())), layer)?;
            }
        }
    }
    if let Some(png) = &args.png {
        write_png(png, &image)?;
    }
    let render_seconds = totals.render_time.as_secs_f64().max(1e-9);
    let stats = RenderStats {
        device: device.info.name.clone(),
        scene: scene.source.display().to_string(),
        integrator: settings.integrator.name().into(),
        width: settings.width,
        height: settings.height,
        spp: totals.spp,
        setup_seconds,
        render_seconds,
        samples_per_second: settings.width as f64 * settings.height as f64 * totals.spp as f64 / render_seconds,
        rays_per_second: totals.rays_traced as f64 / render_seconds,
        rays_traced: totals.rays_traced,
        nonfinite_samples: totals.nonfinite_samples,
        shader_features: renderer.features().enabled_defines().iter().map(|s| s.to_string()).collect(),
    };
    if let Some(path) = &args.stats_json {
        stats.write_json(path)?;
    }
    println!("wrote {}", output.display());
    println!("{}", stats.summary_line());
    Ok(())
}

fn info(scene_path: Option<PathBuf>) -> Result<(), Failure> {
    let scene = load_scene(scene_path.as_deref())?;
    let (lo, hi) = scene.bounds();
    println!("scene: {} ({})", scene.name, scene.source.display());
    println!("meshes: {}, instances: {}", scene.meshes.len(), scene.instances.len());
    println!("triangles: {}", scene.triangle_count());
    println!("emissive triangles: {}", scene.emissive_triangle_count());
    println!("dropped degenerate triangles: {}", scene.stats.dropped_degenerate_triangles);
    if scene.stats.skipped_primitives > 0 {
        println!("skipped non-triangle primitives: {}", scene.stats.skipped_primitives);
    }
    println!(
        "lights: point {}, spot {}, directional {}, environment {}",
        scene.point_lights.len(),
        scene.spot_lights.len(),
        scene.directional_lights.len(),
        match &scene.environment {
            Environment::Color(c) if *c == glam::Vec3::ZERO => "none".to_string(),
            Environment::Color(c) => format!("constant {:?}", c.to_array()),
            Environment::Map { map, scale } =>
                format!("map {}×{} ({}) × {scale}", map.width, map.height, map.path.display()),
        }
    );
    let lights = LightList::build(&scene);
    let kinds: Vec<String> = lights.count_by_kind().iter().map(|(k, n)| format!("{k} {n}")).collect();
    println!(
        "NEE light list: {} ({})",
        lights.lights.len(),
        if kinds.is_empty() { "empty".into() } else { kinds.join(", ") }
    );
    if lights.dropped_zero_area > 0 {
        println!("emissive triangles left out of the light list (zero world-space area): {}", lights.dropped_zero_area);
    }
    println!("materials: {}", scene.materials.len());
    for m in &scene.materials {
        println!(
            "  {:<24} {:?} base {:?} emission {:?}",
            m.name,
            m.kind,
            m.base_color.to_array(),
            m.emission.to_array()
        );
    }
    println!("bounds: min {:?} max {:?}", lo.to_array(), hi.to_array());
    let cam = scene.camera_or_default();
    println!(
        "camera: from {:?} to {:?} up {:?} vfov {}{}",
        cam.from.to_array(),
        cam.to.to_array(),
        cam.up.to_array(),
        cam.vfov,
        if scene.camera.is_none() { " (framed automatically)" } else { "" }
    );
    println!("shader features: {}", ShaderFeatures::of(&scene).enabled_defines().join(" "));
    for w in &scene.stats.warnings {
        println!("warning: {w}");
    }
    Ok(())
}

fn devices() -> Result<(), Failure> {
    let list = list_devices().map_err(device_failure)?;
    if list.is_empty() {
        println!("no Vulkan devices");
    }
    for d in &list {
        println!("{} ({}): {}", d.name, d.kind, d.missing.as_deref().unwrap_or("ray tracing OK"));
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Render(args)) => render(*args),
        Some(Command::Info { scene }) => info(scene),
        Some(Command::Devices) => devices(),
        Some(Command::Aovs) => {
            for aov in Aov::ALL {
                println!("{:<20} {}", aov.name(), aov.description());
            }
            Ok(())
        }
        // Until the inspector exists: exactly `neelab render`.
        None => match Cli::parse_from(["neelab", "render"]).command {
            Some(Command::Render(args)) => render(*args),
            _ => unreachable!("`neelab render` parses as the render command"),
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}
