//! The `neelab` command line. Exit codes: 0 success, 1 bad input or failure, 2 no usable
//! ray-tracing device (or bad command-line usage, as clap reports it).
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use neelab::cli::{Cli, Command, RenderArgs, ViewArgs};
use neelab::lights::LightList;
use neelab::output::{
    check_output_path, exr_channels_writer, exr_with_aovs_writer, exr_writer, false_colour_png_writer, merge,
    png_writer, OutputBatch, RenderStats,
};
use neelab::render::{Aov, RenderSettings, Renderer, ShaderFeatures};
use neelab::scene::{Environment, Scene};
use neelab::shaders::ShaderSources;
use neelab::vk::{list_devices, Device, DeviceOptions};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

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
    let (resolved, camera) = args.resolve(&scene).map_err(|m| Failure { message: m, code: 1 })?;
    let mut settings = RenderSettings {
        aovs: match &args.aov {
            Some(list) => Aov::parse_list(list).map_err(|m| Failure { message: format!("--aov: {m}"), code: 1 })?,
            None if args.aov_png.is_some() => Aov::ALL.to_vec(),
            None => Vec::new(),
        },
        ..resolved
    };
    // A range of the render's samples (docs/cluster.md): which, and what its EXR must carry.
    let total_spp = settings.spp;
    let range = match (args.samples, args.shard) {
        (Some((a, b)), _) => Some((a, b)),
        (None, Some((k, n))) => {
            let granule = if settings.uses_restir() { settings.restir.chain } else { 1 };
            let (a, b) = neelab::cli::shard_range(k, n, total_spp, granule);
            if a >= b {
                return Err(Failure {
                    message: format!(
                        "--shard {k}/{n}: {total_spp} samples make no whole range of {granule} for each of {n} shards"
                    ),
                    code: 1,
                });
            }
            Some((a, b))
        }
        (None, None) => None,
    };
    if let Some((a, b)) = range {
        settings.first_sample = a;
        settings.spp = b - a;
        for aov in [Aov::Spp, Aov::Variance] {
            if !settings.aovs.contains(&aov) {
                settings.aovs.push(aov);
            }
        }
        settings.aovs.sort();
    }
    settings.validate().map_err(|m| Failure { message: format!("invalid settings: {m}"), code: 1 })?;
    let output = args.output.clone().unwrap_or_else(|| PathBuf::from(format!("{}.exr", scene.name)));
    // `-o` is always OpenEXR: a name that says another image format would hold an EXR under a
    // misleading name (the PNG has its own flag).
    let ext = output.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if ["png", "jpg", "jpeg", "bmp", "tga", "tif", "tiff", "hdr", "webp"].contains(&ext.as_str()) {
        return Err(Failure {
            message: format!(
                "-o {}: the render is written as OpenEXR; for a PNG use --png {} (with -o NAME.exr, or the default)",
                output.display(),
                output.display()
            ),
            code: 1,
        });
    }
    // Fail before rendering, not after, when an output cannot be written.
    let outputs: Vec<&PathBuf> =
        [Some(&output), args.png.as_ref(), args.stats_json.as_ref()].into_iter().flatten().collect();
    for (i, path) in outputs.iter().enumerate() {
        check_output_path(path)?;
        if outputs[..i].contains(path) {
            return Err(Failure {
                message: format!("{}: named for two outputs of the same run", path.display()),
                code: 1,
            });
        }
    }
    if range.is_some() && args.aov_png.is_some() {
        return Err(Failure {
            message: "--aov-png with a sample range: a range's layers are a part of the render; merge the ranges (neelab merge), then look".into(),
            code: 1,
        });
    }
    if let Some(dir) = args.aov_png.as_ref().filter(|d| d.exists() && !d.is_dir()) {
        return Err(Failure {
            message: format!("{}: --aov-png needs a folder, this is a file", dir.display()),
            code: 1,
        });
    }
    let device = Device::new(&DeviceOptions::from_env(args.device.clone())).map_err(device_failure)?;
    let sources = match &args.shader_dir {
        Some(dir) => ShaderSources::from_dir(dir)?,
        None => ShaderSources::from_env()?,
    };
    let mut renderer = Renderer::new(&device, &scene, settings.clone(), sources)?;
    renderer.set_camera(camera.clone())?;
    let setup_seconds = setup_start.elapsed().as_secs_f64();

    let progress = if args.quiet { ProgressBar::hidden() } else { ProgressBar::new(settings.spp as u64) };
    progress.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} spp  {elapsed_precise} (eta {eta}) {msg}")
            .expect("static template"),
    );
    let rule = neelab::render::stop::StopRule {
        target_error: args.target_error,
        time_limit: args.time_limit.map(std::time::Duration::from_secs_f64),
    };
    let (stopped_by, estimate) = neelab::render::stop::render_until(&mut renderer, &rule, |spp, estimate| {
        progress.set_position(spp as u64);
        if let Some(e) = estimate {
            progress.set_message(format!("estimated relMSE {:.3e}", e.rel_mse));
        }
    })?;
    progress.finish_and_clear();
    let image = renderer.image()?;
    let totals = renderer.totals();
    if device.validation_error_count() > 0 {
        return Err(Failure {
            message: format!("{} Vulkan validation messages (see above)", device.validation_error_count()),
            code: 1,
        });
    }
    // Every output is written to a temporary file first and renamed only when all of them
    // were written: a failed run leaves nothing of itself behind.
    let mut batch = OutputBatch::default();
    let layers = if settings.aovs.is_empty() || range.is_some() { Vec::new() } else { renderer.aov_layers()? };
    if range.is_some() {
        let header = neelab::output::ranges::range_header(&scene, &renderer, &device.info.name);
        let channels = neelab::output::ranges::range_channels(&renderer)?;
        batch.stage(&output, exr_channels_writer(settings.width, settings.height, channels, header))?;
    } else if layers.is_empty() {
        batch.stage(&output, exr_writer(&image))?;
    } else {
        batch.stage(&output, exr_with_aovs_writer(&image, &layers))?;
        if let Some(dir) = &args.aov_png {
            batch.create_dir(dir)?;
            for layer in &layers {
                batch.stage(&dir.join(format!("{}.png", layer.aov.name())), false_colour_png_writer(layer))?;
            }
        }
    }
    if let Some(png) = &args.png {
        batch.stage(png, png_writer(&image))?;
    }
    let render_seconds = totals.render_time.as_secs_f64().max(1e-9);
    let stats = RenderStats {
        device: device.info.name.clone(),
        scene: scene.source.display().to_string(),
        integrator: settings.integrator.name().into(),
        backend: renderer.trace_backend(&settings).name().into(),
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
        estimated_rel_mse: estimate.map(|e| e.rel_mse),
        stopped_by: serde_json::to_value(stopped_by)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default(),
    };
    if let Some(path) = &args.stats_json {
        batch.stage(path, stats.json_writer())?;
    }
    batch.commit()?;
    println!("wrote {}", output.display());
    println!("{}", stats.summary_line());
    Ok(())
}

fn info(scene_path: Option<PathBuf>) -> Result<(), Failure> {
    let scene = load_scene(scene_path.as_deref())?;
    // `neelab info | head` closes the pipe early: that ends the listing, it is not an error.
    match print_info(&scene, &mut std::io::stdout().lock()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}

fn print_info(scene: &Scene, out: &mut impl std::io::Write) -> std::io::Result<()> {
    let (lo, hi) = scene.bounds();
    writeln!(out, "scene: {} ({})", scene.name, scene.source.display())?;
    writeln!(out, "meshes: {}, instances: {}", scene.meshes.len(), scene.instances.len())?;
    writeln!(out, "triangles: {}", scene.triangle_count())?;
    writeln!(out, "emissive triangles: {}", scene.emissive_triangle_count())?;
    writeln!(out, "dropped degenerate triangles: {}", scene.stats.dropped_degenerate_triangles)?;
    if scene.stats.skipped_primitives > 0 {
        writeln!(out, "skipped non-triangle primitives: {}", scene.stats.skipped_primitives)?;
    }
    writeln!(
        out,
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
    )?;
    let lights = LightList::build(scene);
    let kinds: Vec<String> = lights.count_by_kind().iter().map(|(k, n)| format!("{k} {n}")).collect();
    writeln!(
        out,
        "NEE light list: {} ({})",
        lights.lights.len(),
        if kinds.is_empty() { "empty".into() } else { kinds.join(", ") }
    )?;
    if lights.dropped_zero_area > 0 {
        writeln!(
            out,
            "emissive triangles left out of the light list (zero world-space area): {}",
            lights.dropped_zero_area
        )?;
    }
    writeln!(out, "materials: {}", scene.materials.len())?;
    const LISTED: usize = 20;
    if scene.materials.len() > LISTED {
        writeln!(out, "  (the first {LISTED}; {} more not listed)", scene.materials.len() - LISTED)?;
    }
    for m in scene.materials.iter().take(LISTED) {
        writeln!(
            out,
            "  {:<24} {:?} base {:?} emission {:?}",
            m.name,
            m.kind,
            m.base_color.to_array(),
            m.emission.to_array()
        )?;
    }
    // Each decoded image once, however many texture slots read it.
    let mut chains: Vec<&[neelab::scene::texture::MipLevel]> = scene.textures.iter().map(|t| &t.levels[..]).collect();
    chains.sort_by_key(|c| c.as_ptr());
    chains.dedup_by_key(|c| c.as_ptr());
    let texel_bytes: usize = chains.iter().flat_map(|c| c.iter()).map(|l| l.texels.len() * 4).sum();
    writeln!(
        out,
        "textures: {} ({} images, {:.1} MiB of texels with mips)",
        scene.textures.len(),
        chains.len(),
        texel_bytes as f64 / (1 << 20) as f64
    )?;
    for t in scene.textures.iter().take(LISTED) {
        writeln!(out, "  {}×{} {:?} {}", t.width(), t.height(), t.encoding, t.name)?;
    }
    writeln!(out, "bounds: min {:?} max {:?}", lo.to_array(), hi.to_array())?;
    if scene.origin != glam::DVec3::ZERO {
        writeln!(
            out,
            "render origin: {:?} (the scene is far from the world origin: coordinates above are relative to this)",
            scene.origin.to_array()
        )?;
    }
    let cam = scene.camera_or_default();
    writeln!(
        out,
        "camera: from {:?} to {:?} up {:?} vfov {}{}",
        cam.from.to_array(),
        cam.to.to_array(),
        cam.up.to_array(),
        cam.vfov,
        if scene.camera.is_none() { " (framed automatically)" } else { "" }
    )?;
    writeln!(out, "shader features: {}", ShaderFeatures::of(scene).enabled_defines().join(" "))?;
    // Numeric extremes (docs/next-event-estimation.md, "Precision"): where f32 holds the scene, and where it does not.
    let geometry = neelab::scene::numeric::Extremes::of(scene);
    let light_extremes = neelab::lights::limits::LightExtremes::of(scene, &lights);
    writeln!(
        out,
        "numeric extremes: extent {:.3e}, farthest coordinate {:.3e} (f32 step there {:.3e}), smallest triangle edge {:.3e}",
        geometry.extent,
        geometry.farthest_coordinate,
        geometry.resolution_at_farthest(),
        geometry.smallest_edge
    )?;
    if let Some(l) = &geometry.largest {
        writeln!(
            out,
            "  largest triangle: edge {:.3e}, hit error bound (ray offset) at its centroid {:.3e}",
            l.longest_edge, l.centroid_error
        )?;
    }
    if let Some((hi, lo)) = light_extremes.power_range {
        writeln!(
            out,
            "  light power: largest {hi:.3e}, smallest {lo:.3e} (the tree scales them by 2^{} into f32)",
            lights.tree_power_scale.factor.log2()
        )?;
    }
    writeln!(out, "  brightest emission value: {:.3e}", light_extremes.brightest_emission)?;
    for w in &scene.stats.warnings {
        writeln!(out, "warning: {w}")?;
    }
    for w in neelab::lights::limits::numeric_warnings(&lights, &geometry, &light_extremes) {
        writeln!(out, "warning: {w}")?;
    }
    Ok(())
}

/// `neelab merge`: the ranges' EXRs into one (docs/cluster.md).
fn merge_ranges(inputs: &[PathBuf], output: &Path, png: Option<&Path>) -> Result<(), Failure> {
    check_output_path(output)?;
    if let Some(p) = png {
        check_output_path(p)?;
    }
    let merged = merge::merge(inputs)?;
    for (a, b) in &merged.missing {
        eprintln!(
            "warning: samples {a}..{b} are in none of the inputs: the merge holds {}",
            merge::format_ranges(&merged.ranges)
        );
    }
    if merged.devices.len() > 1 {
        eprintln!(
            "warning: the ranges were rendered on different devices ({}): the merge is a render of all the samples, but not the bits one device would give",
            merged.devices.join(", ")
        );
    }
    let (w, h) = (merged.beauty.width, merged.beauty.height);
    let mut batch = OutputBatch::default();
    if let Some(p) = png {
        batch.stage(p, png_writer(&merged.beauty))?;
    }
    batch.stage(output, exr_channels_writer(w, h, merged.channels.clone(), merged.header.clone()))?;
    batch.commit()?;
    let spp: Vec<f32> = merged.channels.iter().find(|(n, _)| n == "spp.R").map(|(_, v)| v.clone()).unwrap_or_default();
    let estimate = merge::estimated_rel_mse(&merged);
    println!(
        "wrote {} (samples {}, {} inputs, {:.0}–{:.0} finite samples per pixel{})",
        output.display(),
        merge::format_ranges(&merged.ranges),
        inputs.len(),
        spp.iter().copied().fold(f32::INFINITY, f32::min),
        spp.iter().copied().fold(0.0f32, f32::max),
        estimate.map_or(String::new(), |e| format!(", estimated relMSE {e:.3e}"))
    );
    Ok(())
}

/// `neelab bench`: the request resolved from the flags, then `neelab::bench::run`.
fn bench(args: neelab::cli::BenchArgs) -> Result<(), Failure> {
    let bad = |m: String| Failure { message: m, code: 1 };
    if args.budget.is_some_and(|b| !(b > 0.0 && b.is_finite())) {
        return Err(bad("--budget must be a positive number of seconds".into()));
    }
    if let Some(m) = args.max_spp.filter(|m| !m.is_power_of_two()) {
        return Err(bad(format!("--max-spp must be a power of two, got {m}")));
    }
    if args.size < 4 {
        return Err(bad(format!("--size {} is too small (at least 4 pixels)", args.size)));
    }
    let overrides = args
        .set
        .iter()
        .map(|a| neelab::cli::keys::split_assignment(a).map_err(|m| bad(format!("--set: {m}"))))
        .collect::<Result<Vec<_>, _>>()?;
    let scenes =
        if args.scenes.is_empty() { vec![PathBuf::from(neelab::scene::DEFAULT_SCENE)] } else { args.scenes.clone() };
    let output_paths = [Some(args.out.join("report.md")), args.write_settings.clone()];
    for p in output_paths.iter().flatten() {
        if p.parent().is_some_and(|d| d.exists()) {
            check_output_path(p)?;
        }
    }
    let request = neelab::bench::UserBench {
        scenes,
        configs: args.configs.clone(),
        budget: args.budget,
        reference: args.reference.clone(),
        reference_spp: args.reference_spp,
        out: args.out.clone(),
        cache: args.cache.clone(),
        write_settings: args.write_settings.clone(),
        size: args.size,
        max_spp: args.max_spp,
        all_configs: args.all_configs,
        ceiling: args.ceiling,
        overrides,
        device: args.device.clone(),
        command: std::env::args()
            .map(|a| if a.contains(' ') { format!("'{a}'") } else { a })
            .collect::<Vec<_>>()
            .join(" "),
    };
    neelab::bench::run(&request).map_err(|e| {
        // A missing device is exit 2, as everywhere.
        let no_device = e.downcast_ref::<neelab::vk::VkError>().is_some_and(|d| d.is_no_device());
        Failure { message: format!("{e:#}"), code: if no_device { 2 } else { 1 } }
    })
}

fn view(args: ViewArgs) -> Result<(), Failure> {
    neelab::view::run(args).map_err(|e| Failure { code: if e.no_device { 2 } else { 1 }, message: e.message })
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
        Some(Command::View(args)) => view(*args),
        Some(Command::Bench(args)) => bench(*args),
        Some(Command::Merge { inputs, output, png }) => merge_ranges(&inputs, &output, png.as_deref()),
        // The inspector where a display is named (DISPLAY / WAYLAND_DISPLAY), otherwise
        // exactly `neelab render`.
        None if neelab::view::display_available() => view(ViewArgs::default_scene()),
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
