//! `cargo xtask aov SCENE [--integrators a,b] [--light-samplers a,b] [--size N] [--spp N]
//! [--out DIR]`: renders every integrator × light sampler combination with all AOVs and
//! per-light statistics, writes one multi-layer EXR per combination and a report (Markdown +
//! PNG plots) answering: how much energy each technique contributes per bounce; how much
//! double counting adds (`nee+bsdf` − `mis`); which lights contribute most against which are
//! selected most often; where shadow rays fail and why.
//!
//! Plots are drawn with plotters; their text needs a TrueType font, read at run time from the
//! system (Debian: fonts-dejavu-core), never copied into the project.
use anyhow::{bail, Context, Result};
use neelab::gpu_types::GpuLightStats;
use neelab::lights::{Light, LightList, LightSamplerKind, ShadingContext};
use neelab::output::write_exr_with_aovs;
use neelab::render::{Aov, AovLayer, Integrator, RenderSettings, Renderer};
use neelab::scene::Scene;
use neelab::shaders::ShaderSources;
use neelab::vk::{Device, DeviceOptions};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub struct AovOptions {
    pub scene: PathBuf,
    pub integrators: Vec<Integrator>,
    pub light_samplers: Vec<LightSamplerKind>,
    pub size: u32,
    pub spp: u32,
    pub out: Option<PathBuf>,
}

impl AovOptions {
    pub fn parse(args: &[String]) -> Result<AovOptions> {
        use clap::ValueEnum;
        let mut o = AovOptions {
            scene: PathBuf::new(),
            integrators: Integrator::ALL.to_vec(),
            light_samplers: vec![LightSamplerKind::Uniform, LightSamplerKind::Power],
            size: 128,
            spp: 64,
            out: None,
        };
        let mut it = args.iter();
        while let Some(a) = it.next() {
            let mut value = || it.next().with_context(|| format!("{a} needs a value"));
            match a.as_str() {
                "--integrators" => {
                    o.integrators = value()?
                        .split(',')
                        .map(|s| Integrator::from_str(s, false).map_err(anyhow::Error::msg))
                        .collect::<Result<_>>()?
                }
                "--light-samplers" => {
                    o.light_samplers = value()?
                        .split(',')
                        .map(|s| LightSamplerKind::from_str(s, false).map_err(anyhow::Error::msg))
                        .collect::<Result<_>>()?
                }
                "--size" => o.size = value()?.parse()?,
                "--spp" => o.spp = value()?.parse()?,
                "--out" => o.out = Some(PathBuf::from(value()?)),
                s if !s.starts_with("--") && o.scene.as_os_str().is_empty() => o.scene = PathBuf::from(s),
                other => bail!("unknown aov option {other}"),
            }
        }
        if o.scene.as_os_str().is_empty() {
            bail!(
                "usage: cargo xtask aov SCENE [--integrators …] [--light-samplers …] [--size N] [--spp N] [--out DIR]"
            );
        }
        Ok(o)
    }
}

/// One rendered combination.
struct Combination {
    integrator: Integrator,
    sampler: LightSamplerKind,
    layers: Vec<AovLayer>,
    light_stats: Vec<GpuLightStats>,
}

impl Combination {
    fn name(&self) -> String {
        format!("{}-{}", self.integrator.name().replace('+', "_"), format!("{:?}", self.sampler).to_lowercase())
    }

    fn label(&self) -> String {
        format!("{} / {}", self.integrator.name(), format!("{:?}", self.sampler).to_lowercase())
    }

    fn layer(&self, aov: Aov) -> &AovLayer {
        self.layers.iter().find(|l| l.aov == aov).expect("all AOVs are rendered")
    }

    /// Mean luminance of a layer over the image.
    fn mean(&self, aov: Aov) -> f64 {
        let l = self.layer(aov);
        l.pixels.iter().map(|p| 0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64).sum::<f64>()
            / l.pixels.len() as f64
    }

    /// Mean of channel `c` of a layer over the image.
    fn mean_channel(&self, aov: Aov, c: usize) -> f64 {
        let l = self.layer(aov);
        l.pixels.iter().map(|p| p[c] as f64).sum::<f64>() / l.pixels.len() as f64
    }
}

pub(crate) use neelab::bench::plot::register_system_font;

const PALETTE: [RGBColor; 6] = [
    RGBColor(68, 119, 170),
    RGBColor(238, 102, 119),
    RGBColor(34, 136, 51),
    RGBColor(204, 187, 68),
    RGBColor(102, 204, 238),
    RGBColor(170, 51, 119),
];

/// Grouped bars: one group per entry of `groups`, one bar per series.
fn grouped_bars(path: &Path, title: &str, y_desc: &str, groups: &[String], series: &[(&str, Vec<f64>)]) -> Result<()> {
    let root = BitMapBackend::new(path, (960, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let ymax = series.iter().flat_map(|s| s.1.iter()).fold(0.0f64, |m, v| m.max(*v)).max(1e-9) * 1.15;
    let n = groups.len() as f64;
    let bar_w = 0.8 / series.len() as f64;
    let draw = |chart_result: Result<(), String>| chart_result.map_err(anyhow::Error::msg);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(70)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..n, 0.0..ymax)
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(groups.len() * 2 + 1)
        .x_label_formatter(&|x| group_label(groups, *x))
        .y_label_formatter(&|y| format!("{y:.3}"))
        .y_desc(y_desc)
        .draw()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    for (k, (name, values)) in series.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        let bars = values.iter().enumerate().map(move |(g, v)| {
            let x0 = g as f64 + 0.1 + k as f64 * bar_w;
            Rectangle::new([(x0, 0.0), (x0 + bar_w * 0.95, v.max(0.0))], color.filled())
        });
        chart
            .draw_series(bars)
            .map_err(|e| anyhow::anyhow!("{e:?}"))?
            .label(*name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], color.filled()));
    }
    draw(
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| format!("{e:?}")),
    )?;
    root.present().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    Ok(())
}

/// The group name under the middle of each group (x labels fall on multiples of 0.5).
fn group_label(groups: &[String], x: f64) -> String {
    let g = (x - 0.5).round();
    if ((x - 0.5) - g).abs() < 1e-6 && g >= 0.0 && (g as usize) < groups.len() {
        groups[g as usize].clone()
    } else {
        String::new()
    }
}

/// Log-log scatter of selection probability against contribution share, one series per run.
fn selection_vs_contribution(path: &Path, runs: &[(String, Vec<(f64, f64)>)]) -> Result<()> {
    let root = BitMapBackend::new(path, (720, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let all: Vec<f64> = runs.iter().flat_map(|r| r.1.iter().flat_map(|(a, b)| [*a, *b])).filter(|v| *v > 0.0).collect();
    let lo = all.iter().fold(1.0f64, |m, v| m.min(*v)).max(1e-7) * 0.5;
    let mut chart = ChartBuilder::on(&root)
        .caption("Selection probability vs share of NEE energy (per light)", ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d((lo..1.5).log_scale(), (lo..1.5).log_scale())
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    chart
        .configure_mesh()
        .x_desc("selection probability (pmf)")
        .y_desc("share of NEE energy")
        .draw()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    chart
        .draw_series(LineSeries::new([(lo, lo), (1.5, 1.5)], BLACK.mix(0.4)))
        .map_err(|e| anyhow::anyhow!("{e:?}"))?
        .label("ideal: ratio 1")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 14, y)], BLACK.mix(0.4)));
    for (k, (name, points)) in runs.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        chart
            .draw_series(
                points
                    .iter()
                    .filter(|(a, b)| *a > 0.0 && *b > 0.0)
                    .map(move |(a, b)| Circle::new((*a, *b), 4, color.filled())),
            )
            .map_err(|e| anyhow::anyhow!("{e:?}"))?
            .label(name.as_str())
            .legend(move |(x, y)| Circle::new((x + 6, y), 4, color.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    root.present().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    Ok(())
}

pub fn report(root: &Path, o: &AovOptions) -> Result<PathBuf> {
    register_system_font()?;
    let scene = Scene::load(&o.scene)?;
    let out = o.out.clone().unwrap_or_else(|| root.join("target/aov").join(&scene.name));
    std::fs::create_dir_all(&out)?;
    let device = Device::new(&DeviceOptions::from_env(None))?;
    let lights = LightList::build(&scene);
    let base = RenderSettings {
        width: o.size,
        height: o.size,
        spp: o.spp,
        aovs: Aov::ALL.to_vec(),
        light_stats: device.info.float_atomic_add,
        ..RenderSettings::from_scene_file(&scene.render)
    };
    let mut runs = Vec::new();
    for &integrator in &o.integrators {
        for &sampler in &o.light_samplers {
            eprintln!("rendering {} / {sampler:?}…", integrator.name());
            let mut r = Renderer::new(
                &device,
                &scene,
                RenderSettings { integrator, light_sampler: sampler, ..base.clone() },
                ShaderSources::default(),
            )?;
            while !r.is_complete() {
                r.render_pass()?;
            }
            let layers = r.aov_layers()?;
            let c = Combination { integrator, sampler, light_stats: r.light_stats()?, layers };
            let beauty = c.layer(Aov::Beauty).rgb();
            write_exr_with_aovs(&out.join(format!("{}.exr", c.name())), &beauty, &c.layers)?;
            runs.push(c);
        }
    }

    let mut md = String::new();
    let _ = writeln!(md, "# AOV report: {}\n", scene.source.display());
    let _ = writeln!(
        md,
        "{}² pixels, {} spp, max_bounces {}, on {}. One multi-layer EXR per combination lies beside this file.\n",
        o.size, o.spp, base.max_bounces, device.info.name
    );
    let _ = writeln!(md, "Values are mean luminance over the image unless stated otherwise.\n");

    // --- energy by technique and bounce ---
    let _ = writeln!(md, "## Energy by technique and bounce\n");
    let _ = writeln!(md, "| integrator / light sampler | beauty | emission | nee | bsdf_hit | bounce1 | bounce2 | bounce3plus | nee_unweighted | bsdf_hit_unweighted |");
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for c in &runs {
        let _ = writeln!(
            md,
            "| {} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} |",
            c.label(),
            c.mean(Aov::Beauty),
            c.mean(Aov::Emission),
            c.mean(Aov::Nee),
            c.mean(Aov::BsdfHit),
            c.mean(Aov::Bounce1),
            c.mean(Aov::Bounce2),
            c.mean(Aov::Bounce3Plus),
            c.mean(Aov::NeeUnweighted),
            c.mean(Aov::BsdfHitUnweighted)
        );
    }
    let groups: Vec<String> = runs.iter().map(|c| c.label()).collect();
    let series: Vec<(&str, Vec<f64>)> = [
        ("emission", Aov::Emission),
        ("nee", Aov::Nee),
        ("bsdf_hit", Aov::BsdfHit),
        ("bounce1", Aov::Bounce1),
        ("bounce2", Aov::Bounce2),
        ("bounce3plus", Aov::Bounce3Plus),
    ]
    .iter()
    .map(|(n, a)| (*n, runs.iter().map(|c| c.mean(*a)).collect()))
    .collect();
    grouped_bars(&out.join("energy.png"), "Energy by technique and by bounce", "mean luminance", &groups, &series)?;
    let _ = writeln!(md, "\n![energy by technique and bounce](energy.png)\n");

    // --- double counting ---
    let _ = writeln!(md, "## Double counting (`nee+bsdf` − `mis`)\n");
    let mut any = false;
    for &sampler in &o.light_samplers {
        let find = |i: Integrator| runs.iter().find(|c| c.integrator == i && c.sampler == sampler);
        if let (Some(d), Some(m)) = (find(Integrator::NeeBsdf), find(Integrator::Mis)) {
            any = true;
            let (db, mb) = (d.mean(Aov::Beauty), m.mean(Aov::Beauty));
            let _ = writeln!(
                md,
                "- {:?} sampler: `nee+bsdf` {db:.5} vs `mis` {mb:.5}: double counting adds {:.5} ({:+.1} %). Its BSDF-hit layer carries {:.5}, all of it counted a second time.",
                sampler,
                db - mb,
                100.0 * (db - mb) / mb.max(1e-12),
                d.mean(Aov::BsdfHit)
            );
        }
    }
    if !any {
        let _ = writeln!(md, "(needs both `nee+bsdf` and `mis` among --integrators)");
    }

    // --- lights: selected vs contributing ---
    let _ = writeln!(md, "\n## Lights: selected most often vs contributing most\n");
    if !base.light_stats {
        let _ = writeln!(md, "(the device has no float atomics: per-light statistics unavailable)");
    }
    let selection = lights.selection();
    let mut scatter = Vec::new();
    for c in runs.iter().filter(|c| base.light_stats && c.integrator != Integrator::Bsdf) {
        let total: f64 = c.light_stats.iter().map(|s| s.contribution.max(0.0) as f64).sum();
        let selections: f64 = c.light_stats.iter().map(|s| s.selections as f64).sum();
        if total <= 0.0 || selections <= 0.0 {
            continue;
        }
        let mut rows: Vec<(usize, f64, f64, f64)> = c
            .light_stats
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let pmf = selection.pmf(c.sampler, &ShadingContext::default(), i) as f64;
                (i, pmf, s.selections as f64 / selections, s.contribution.max(0.0) as f64 / total)
            })
            .collect();
        scatter.push((c.label(), rows.iter().map(|r| (r.1, r.3)).collect::<Vec<_>>()));
        rows.sort_by(|a, b| b.3.total_cmp(&a.3));
        let ratios: Vec<f64> = rows.iter().filter(|r| r.1 > 0.0 && r.3 > 0.0).map(|r| r.3 / r.1).collect();
        let spread = ratios.iter().fold(0.0f64, |m, r| m.max(r.ln().abs()));
        let _ = writeln!(md, "### {}\n", c.label());
        let _ =
            writeln!(md, "Largest |ln(share / pmf)| over the lights: {spread:.2} (0 = a perfectly matched sampler).\n");
        let _ = writeln!(md, "| light | kind | selection pmf | selected (measured) | share of NEE energy | share / pmf | shadow rays unoccluded |");
        let _ = writeln!(md, "|---:|---|---:|---:|---:|---:|---:|");
        for (i, pmf, freq, share) in rows.iter().take(10) {
            let st = &c.light_stats[*i];
            let kind = match &lights.lights[*i] {
                Light::Triangle { instance, primitive, .. } => format!("triangle {instance}:{primitive}"),
                l => l.kind_name().to_string(),
            };
            let _ = writeln!(
                md,
                "| {i} | {kind} | {pmf:.4} | {freq:.4} | {share:.4} | {:.2} | {:.1} % |",
                if *pmf > 0.0 { share / pmf } else { f64::NAN },
                100.0 * st.unoccluded as f64 / (st.selections as f64).max(1.0)
            );
        }
        let _ = writeln!(md);
    }
    if !scatter.is_empty() {
        selection_vs_contribution(&out.join("lights.png"), &scatter)?;
        let _ = writeln!(md, "![selection probability vs contribution](lights.png)\n");
    }

    // --- shadow rays ---
    let _ = writeln!(md, "## Shadow rays: where they fail and why\n");
    let _ = writeln!(md, "Fractions of occluded shadow rays by cause (image means of the `shadow_class` layer).\n");
    let _ = writeln!(md, "| integrator / light sampler | unoccluded | own triangle (self-intersection) | light's own triangle (t_max overshoot) | within ε of the light | real occluder |");
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|");
    let nee_runs: Vec<&Combination> = runs.iter().filter(|c| c.integrator != Integrator::Bsdf).collect();
    for c in &nee_runs {
        let _ = writeln!(
            md,
            "| {} | {:.4} | {:.5} | {:.5} | {:.5} | {:.4} |",
            c.label(),
            c.mean_channel(Aov::ShadowVisible, 0),
            c.mean_channel(Aov::ShadowClass, 0),
            c.mean_channel(Aov::ShadowClass, 1),
            c.mean_channel(Aov::ShadowClass, 2),
            c.mean_channel(Aov::ShadowClass, 3)
        );
    }
    if !nee_runs.is_empty() {
        let groups: Vec<String> = nee_runs.iter().map(|c| c.label()).collect();
        let series: Vec<(&str, Vec<f64>)> =
            [("own triangle", 0), ("light's triangle", 1), ("within ε of light", 2), ("real occluder", 3)]
                .iter()
                .map(|(n, k)| (*n, nee_runs.iter().map(|c| c.mean_channel(Aov::ShadowClass, *k)).collect()))
                .collect();
        grouped_bars(
            &out.join("shadows.png"),
            "Occluded shadow rays by cause",
            "fraction of occluded rays",
            &groups,
            &series,
        )?;
        let _ = writeln!(md, "\n![shadow-ray failures](shadows.png)\n");
    }
    let audit = runs
        .iter()
        .map(|c| c.layer(Aov::MisAudit).pixels.iter().map(|p| p[1]).fold(0.0f32, f32::max))
        .fold(0.0f32, f32::max);
    let _ = writeln!(md, "MIS audit: the largest |w_nee + w_bsdf − 1| over every run and pixel is {audit:.2e} (must be 0 up to rounding).");
    let path = out.join("report.md");
    std::fs::write(&path, md)?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_on_a_small_scene() {
        let dir = tempfile::tempdir().unwrap();
        let root = crate::workspace_root();
        let o = AovOptions {
            scene: root.join("assets/scenes/cornell/cornell.toml"),
            integrators: vec![Integrator::NeeBsdf, Integrator::Mis],
            light_samplers: vec![LightSamplerKind::Uniform, LightSamplerKind::Power],
            size: 24,
            spp: 4,
            out: Some(dir.path().to_path_buf()),
        };
        let report = report(&root, &o).unwrap();
        let md = std::fs::read_to_string(&report).unwrap();
        for section in ["## Energy by technique", "## Double counting", "## Lights", "## Shadow rays", "MIS audit"] {
            assert!(md.contains(section), "missing {section}");
        }
        assert!(md.contains("double counting adds"), "{md}");
        for f in ["energy.png", "shadows.png", "lights.png", "nee_bsdf-uniform.exr", "mis-power.exr"] {
            let p = dir.path().join(f);
            assert!(p.exists() && std::fs::metadata(&p).unwrap().len() > 1000, "{f}");
        }
    }
}
