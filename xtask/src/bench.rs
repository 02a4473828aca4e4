//! `cargo xtask bench`: what accuracy costs in time. Renders a scene (the default one unless
//! `--scene`) with every integrator at several sample counts on the current device, measures
//! the time per sample pass and the relMSE against a high-spp `mis` reference, and writes a
//! Markdown report to `target/bench/nee.md` (also printed).
//!
//! relMSE = mean over pixels and channels of (x − ref)² / (ref² + 0.01) — the usual
//! regularised relative MSE, so black pixels do not dominate.
use anyhow::{Context, Result};
use neelab::output::Image;
use neelab::render::{Integrator, RenderSettings, Renderer};
use neelab::scene::Scene;
use neelab::shaders::ShaderSources;
use neelab::vk::{Device, DeviceOptions};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub struct BenchOptions {
    pub scene: Option<PathBuf>,
    pub size: u32,
    pub reference_spp: u32,
    pub spp: Vec<u32>,
}

impl BenchOptions {
    pub fn parse(args: &[String]) -> Result<BenchOptions> {
        let mut o = BenchOptions { scene: None, size: 128, reference_spp: 1024, spp: vec![4, 16, 64] };
        let mut it = args.iter();
        while let Some(a) = it.next() {
            let mut value = || it.next().with_context(|| format!("{a} needs a value"));
            match a.as_str() {
                "--scene" => o.scene = Some(PathBuf::from(value()?)),
                "--size" => o.size = value()?.parse()?,
                "--reference-spp" => o.reference_spp = value()?.parse()?,
                "--spp" => o.spp = value()?.split(',').map(str::parse).collect::<Result<_, _>>()?,
                other => {
                    anyhow::bail!("unknown bench option {other} (--scene PATH --size N --reference-spp N --spp A,B,C)")
                }
            }
        }
        Ok(o)
    }
}

pub use neelab::stats::rel_mse;

struct Run {
    image: Image,
    seconds: f64,
}

fn run(device: &std::sync::Arc<Device>, scene: &Scene, settings: RenderSettings) -> Result<Run> {
    let mut r = Renderer::new(device, scene, settings, ShaderSources::default())?;
    // Warm up: the first launch pays for shader compilation in the driver.
    r.render_pass()?;
    r.reset()?;
    let start = Instant::now();
    while !r.is_complete() {
        r.render_pass()?;
    }
    let seconds = start.elapsed().as_secs_f64();
    Ok(Run { image: r.image()?, seconds })
}

pub fn bench(root: &Path, o: &BenchOptions) -> Result<()> {
    let scene = match &o.scene {
        Some(p) => Scene::load(p)?,
        None => Scene::load_default()?,
    };
    let device = Device::new(&DeviceOptions::from_env(None))?;
    let base =
        RenderSettings { width: o.size, height: o.size, ..RenderSettings::resolve(&scene.render, &Default::default()) };
    eprintln!("reference: mis, {} spp at {}²…", o.reference_spp, o.size);
    let reference = run(
        &device,
        &scene,
        RenderSettings { spp: o.reference_spp, seed: 9999, integrator: Integrator::Mis, ..base.clone() },
    )?;
    let mut md = String::new();
    let _ = writeln!(md, "# Error vs time: {} on {}\n", scene.source.display(), device.info.name);
    let _ = writeln!(
        md,
        "{}² pixels, max_bounces {}, reference: `mis` at {} spp ({:.1} s). relMSE = mean (x − ref)² / (ref² + 0.01).\n",
        o.size, base.max_bounces, o.reference_spp, reference.seconds
    );
    let _ = writeln!(md, "| integrator | spp | seconds | ms per sample pass | relMSE | relMSE × seconds |");
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|");
    for integrator in Integrator::ALL {
        for &spp in &o.spp {
            let r = run(&device, &scene, RenderSettings { spp, integrator, seed: 1, ..base.clone() })?;
            let e = rel_mse(&r.image, &reference.image);
            let _ = writeln!(
                md,
                "| {} | {spp} | {:.3} | {:.2} | {:.5} | {:.5} |",
                integrator.name(),
                r.seconds,
                r.seconds * 1e3 / spp as f64,
                e,
                e * r.seconds
            );
            eprintln!("{} {spp} spp: {:.3} s, relMSE {e:.5}", integrator.name(), r.seconds);
        }
    }
    let _ = writeln!(
        md,
        "\n`nee+bsdf` is biased on purpose (double counting): its relMSE falls towards a floor set by its squared bias. \
         `nee` is biased only where lights are seen through specular paths (none in a diffuse-only scene).\n"
    );
    // What the AOVs cost: the same render with beauty only and with every AOV compiled in.
    let spp = *o.spp.last().unwrap_or(&16);
    let plain = run(&device, &scene, RenderSettings { spp, seed: 1, ..base.clone() })?;
    let all =
        run(&device, &scene, RenderSettings { spp, seed: 1, aovs: neelab::render::Aov::ALL.to_vec(), ..base.clone() })?;
    let _ = writeln!(
        md,
        "AOV cost (`mis`, {spp} spp): beauty only {:.3} s, all {} AOVs {:.3} s ({:.2}×).",
        plain.seconds,
        neelab::render::Aov::ALL.len(),
        all.seconds,
        all.seconds / plain.seconds.max(1e-9)
    );
    let dir = root.join("target/bench");
    std::fs::create_dir_all(&dir)?;
    std::fs::write(dir.join("nee.md"), &md)?;
    println!("{md}");
    println!("(written to {})", dir.join("nee.md").display());
    Ok(())
}
