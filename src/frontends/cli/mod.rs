//! The `neelab` command line: what each subcommand accepts (clap), and how flags, settings
//! files and the scene file combine into render settings. Lives in the library so that what
//! the inspector writes (command lines, settings files) is tested against this parser.
//!
//! Precedence, lowest first: built-in defaults, the scene file's `[render]` (and camera),
//! `--settings FILE`, then flags given on the command line.
/// The settings vocabulary (declared with the settings, in the render layer).
pub use crate::render::keys;

use crate::render::RenderSettings;
use crate::scene::{Camera, Scene};
use crate::setting::SettingsTable;
use clap::{Args, Parser, Subcommand};
use keys::{apply_render_key, CameraOverride};
use std::path::PathBuf;

#[derive(Parser)]
#[command(name = "neelab", version, about = "A Vulkan ray-tracing path tracer for getting next event estimation right")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand)]
pub enum Command {
    /// Render a scene (the built-in default scene without SCENE) to a linear EXR.
    Render(Box<RenderArgs>),
    /// The interactive NEE inspector: live rendering with every switch, AOVs, compare mode,
    /// path probe. Needs a display (X11 or Wayland).
    View(Box<ViewArgs>),
    /// Print the load summary of a scene: triangles, lights, materials, bounds, features.
    Info {
        /// Scene file (.toml, .obj, .gltf, .glb); the default scene without it.
        scene: Option<PathBuf>,
    },
    /// List Vulkan devices and whether each can run neelab.
    Devices,
    /// List the AOVs `--aov` accepts, with what each holds.
    Aovs,
    /// What accuracy costs in time on your own scenes: every NEE configuration rendered
    /// progressively against a reference, the winner and the verdicts (docs/benchmarks.md).
    Bench(Box<BenchArgs>),
    /// Combine the EXRs of disjoint sample ranges of one render (`render --samples A..B` or
    /// `--shard K/N`) into the render of all their samples (docs/cluster.md).
    Merge {
        /// The ranges' EXRs.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// The merged EXR.
        #[arg(short, long)]
        output: PathBuf,
        /// Also write a tonemapped sRGB PNG.
        #[arg(long)]
        png: Option<PathBuf>,
    },
}

/// `A..B`: a half-open range of sample indices.
fn parse_sample_range(text: &str) -> Result<(u32, u32), String> {
    match crate::output::merge::parse_ranges(text)?.as_slice() {
        [r] => Ok(*r),
        _ => Err(format!("'{text}' is not one range A..B")),
    }
}

/// `K/N`: shard K (from 0) of N.
fn parse_shard(text: &str) -> Result<(u32, u32), String> {
    let (k, n) = text.split_once('/').ok_or_else(|| format!("'{text}' is not K/N"))?;
    let (k, n): (u32, u32) = (
        k.trim().parse().map_err(|_| format!("'{text}': K is not a number"))?,
        n.trim().parse().map_err(|_| format!("'{text}': N is not a number"))?,
    );
    if n == 0 || k >= n {
        return Err(format!("'{text}': need 0 <= K < N"));
    }
    Ok((k, n))
}

/// Shard `k` of `n` of `total` samples: the contiguous range [⌊k·total/n⌋, ⌊(k+1)·total/n⌋),
/// each boundary rounded down to a multiple of `granule` (ReSTIR's chain, so that every shard
/// holds whole chains and the shards' chains are the whole render's), the last ending at
/// `total`. Empty where `total` is too small for `n` shards of whole granules.
pub fn shard_range(k: u32, n: u32, total: u32, granule: u32) -> (u32, u32) {
    let g = granule.max(1) as u64;
    let boundary = |i: u32| -> u32 {
        if i >= n {
            return total;
        }
        ((i as u64 * total as u64 / n as u64) / g * g) as u32
    };
    (boundary(k), boundary(k + 1))
}

#[derive(Args)]
pub struct RenderArgs {
    /// Scene file (.toml, .obj, .gltf, .glb); the built-in default scene without it.
    pub scene: Option<PathBuf>,
    /// Output EXR (default: <scene name>.exr in the current folder).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Also write a tonemapped sRGB PNG (linear values clamped to [0, 1]).
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Settings file (keys as `neelab view --set`; the inspector's "save settings" writes one).
    /// Flags given here override it; it overrides the scene file.
    #[arg(long, value_name = "FILE")]
    pub settings: Option<PathBuf>,
    /// Every settings key as a typed flag (`--KEY VALUE`, docs/settings.md), made from the
    /// table in src/render/settings.rs.
    #[command(flatten)]
    pub flags: SettingFlags,
    /// Use the ray-tracing device whose name contains NAME (see `neelab devices`).
    #[arg(long, value_name = "NAME")]
    pub device: Option<String>,
    /// Also fill these AOVs (`all` or a comma-separated list) and write them as layers of
    /// the output EXR (beauty stays R, G, B; others are `<name>.R/G/B`).
    #[arg(long, value_name = "all|LIST")]
    pub aov: Option<String>,
    /// Write a false-colour PNG (with a scale bar) per AOV into DIR.
    #[arg(long, value_name = "DIR")]
    pub aov_png: Option<PathBuf>,
    /// Write render statistics as JSON.
    #[arg(long, value_name = "PATH")]
    pub stats_json: Option<PathBuf>,
    /// Read shaders from DIR instead of the embedded copies.
    #[arg(long, value_name = "DIR")]
    pub shader_dir: Option<PathBuf>,
    /// Render only samples A..B (A included, B not) of every pixel's sequence — the ones a
    /// render of all of them takes there — with what a merge needs (`neelab merge`;
    /// docs/cluster.md). Replaces --spp.
    #[arg(long, value_name = "A..B", value_parser = parse_sample_range, conflicts_with = "shard")]
    pub samples: Option<(u32, u32)>,
    /// Render shard K (0 ≤ K < N) of the --spp samples split into N contiguous ranges
    /// (Slurm: --shard "$SLURM_ARRAY_TASK_ID/N"; Kubernetes: --shard "$JOB_COMPLETION_INDEX/N").
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    pub shard: Option<(u32, u32)>,
    /// Render until the estimated relMSE is at most E (implies --error-estimate; --spp, when
    /// given, stays an upper bound, 65536 otherwise). The estimate is first consulted at
    /// 8 spp (twice ReSTIR's chain), then whenever the count has grown by a quarter.
    #[arg(long, value_name = "E", value_parser = parse_positive)]
    pub target_error: Option<f64>,
    /// Stop once the sample passes have taken S seconds.
    #[arg(long, value_name = "S", value_parser = parse_positive)]
    pub time_limit: Option<f64>,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
}

/// The sample count `--target-error` renders up to when `--spp` does not say.
pub const TARGET_ERROR_MAX_SPP: u32 = 65_536;

/// A finite number > 0.
fn parse_positive(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("'{text}' is not a positive number")),
    }
}

/// The settings keys as `neelab render` flags: each key's clap argument is made from its
/// declaration (`settings_struct!`) and parses straight into the key's type.
#[derive(Debug, Clone, Default)]
pub struct SettingFlags(clap::ArgMatches);

impl clap::FromArgMatches for SettingFlags {
    fn from_arg_matches(matches: &clap::ArgMatches) -> Result<Self, clap::Error> {
        Ok(SettingFlags(matches.clone()))
    }
    fn update_from_arg_matches(&mut self, matches: &clap::ArgMatches) -> Result<(), clap::Error> {
        self.0 = matches.clone();
        Ok(())
    }
}

impl clap::Args for SettingFlags {
    fn augment_args(cmd: clap::Command) -> clap::Command {
        let mut args = Vec::new();
        RenderSettings::clap_args(&mut args);
        CameraOverride::clap_args(&mut args);
        cmd.args(args)
    }
    fn augment_args_for_update(cmd: clap::Command) -> clap::Command {
        Self::augment_args(cmd)
    }
}

impl SettingFlags {
    /// Applies the flags given on the command line (and only those).
    pub fn apply(&self, settings: &mut RenderSettings, camera: &mut CameraOverride) {
        settings.apply_matches(&self.0);
        camera.apply_matches(&self.0);
    }

    /// Whether `--KEY` was given.
    pub fn given(&self, key: &str) -> bool {
        self.0.value_source(key) == Some(clap::parser::ValueSource::CommandLine)
    }
}

impl RenderArgs {
    /// Settings and camera for `scene`: defaults, then the scene file, `--settings`, flags.
    pub fn resolve(&self, scene: &Scene) -> Result<(RenderSettings, Camera), String> {
        let (mut settings, mut camera) = settings_before_flags(scene, self.settings.as_deref(), &[])?;
        self.flags.apply(&mut settings, &mut camera);
        if self.target_error.is_some() {
            settings.error_estimate = true;
            if !self.flags.given("spp") {
                settings.spp = TARGET_ERROR_MAX_SPP;
            }
        }
        Ok((settings, camera.apply(&scene.camera_or_default())))
    }
}

/// Defaults ← the scene's `[render]` and camera ← `settings_file` ← `assignments`.
pub fn resolve_settings(
    scene: &Scene,
    settings_file: Option<&std::path::Path>,
    assignments: &[(&str, String)],
) -> Result<(RenderSettings, Camera), String> {
    let (settings, camera) = settings_before_flags(scene, settings_file, assignments)?;
    Ok((settings, camera.apply(&scene.camera_or_default())))
}

fn settings_before_flags(
    scene: &Scene,
    settings_file: Option<&std::path::Path>,
    assignments: &[(&str, String)],
) -> Result<(RenderSettings, CameraOverride), String> {
    let mut settings = RenderSettings::from_scene_file(&scene.render);
    let mut camera = CameraOverride::default();
    if let Some(path) = settings_file {
        for (k, v) in keys::read_settings_file(path)? {
            if !apply_render_key(&mut settings, &mut camera, &k, &v).map_err(|e| format!("{}: {e}", path.display()))? {
                return Err(format!("{}: unknown key '{k}'", path.display()));
            }
        }
    }
    for (k, v) in assignments {
        if !apply_render_key(&mut settings, &mut camera, k, v)? {
            return Err(format!("unknown key '{k}'"));
        }
    }
    Ok((settings, camera))
}

/// A window size or resolution `WxH`.
pub fn parse_size(text: &str) -> Result<(u32, u32), String> {
    let (w, h) = text.split_once(['x', 'X', '×']).ok_or_else(|| format!("'{text}' is not WxH"))?;
    let w: u32 = w.trim().parse().map_err(|_| format!("'{text}' is not WxH"))?;
    let h: u32 = h.trim().parse().map_err(|_| format!("'{text}' is not WxH"))?;
    Ok((w, h))
}

/// A pixel `X,Y`.
pub fn parse_pixel(text: &str) -> Result<(u32, u32), String> {
    let (x, y) = text.split_once(',').ok_or_else(|| format!("'{text}' is not X,Y"))?;
    let x: u32 = x.trim().parse().map_err(|_| format!("'{text}' is not X,Y"))?;
    let y: u32 = y.trim().parse().map_err(|_| format!("'{text}' is not X,Y"))?;
    Ok((x, y))
}

/// `FRAME:WxH`: a test hook resizing the window at a frame.
pub fn parse_resize(text: &str) -> Result<(u32, (u32, u32)), String> {
    let (f, size) = text.split_once(':').ok_or_else(|| format!("'{text}' is not FRAME:WxH"))?;
    let frame: u32 = f.trim().parse().map_err(|_| format!("'{text}' is not FRAME:WxH"))?;
    Ok((frame, parse_size(size)?))
}

#[derive(Args, Clone)]
pub struct ViewArgs {
    /// Scene file (.toml, .obj, .gltf, .glb); the built-in default scene without it.
    pub scene: Option<PathBuf>,
    /// Settings file (as `neelab render --settings`).
    #[arg(long, value_name = "FILE")]
    pub settings: Option<PathBuf>,
    /// Set a render or view setting, e.g. `--set integrator=bsdf`, `--set b.integrator=nee+bsdf`
    /// (compare mode's B), `--set view=nee`. Keys: docs/inspector.md.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// A reference EXR: the render resolution becomes its size, and the overlay shows the
    /// live relMSE against it and a plot of relMSE against time per configuration.
    #[arg(long, value_name = "PATH")]
    pub reference: Option<PathBuf>,
    /// Render at this fixed resolution (default: the image area of the window × render scale).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// Initial window size [default: 1280x800].
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub window: Option<(u32, u32)>,
    /// Run this many frames and exit (headless checks; with --screenshot, --probe-json).
    #[arg(long)]
    pub frames: Option<u32>,
    /// Headless: run until the render has N samples per pixel (and --frames frames, if
    /// given), then exit — a stop that does not depend on the machine's speed. N must not
    /// exceed the render's spp.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    pub until_spp: Option<u32>,
    /// Start a race of these configurations (comma-separated; each a label of `neelab bench`'s
    /// report or a unique part of one, e.g. "bsdf,mis · power · area · power,mis · tree"):
    /// rendered round-robin at equal device time, relMSE curves and the leader in the overlay
    /// (docs/inspector.md, "Race"). Headless, --until-spp counts every racer's samples.
    #[arg(long, value_name = "LIST")]
    pub race: Option<String>,
    /// With --frames or --until-spp: save the last frame as a PNG (overlay included).
    #[arg(long, value_name = "PATH")]
    pub screenshot: Option<PathBuf>,
    /// Probe this pixel of the render (X,Y in render pixels) as if clicked.
    #[arg(long, value_name = "X,Y", value_parser = parse_pixel)]
    pub probe: Option<(u32, u32)>,
    /// Samples the probe records vertex by vertex (1..=64) [default: 8].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=64))]
    pub probe_samples: Option<u32>,
    /// Write the probe (docs/inspector.md, "Path probe") as JSON when the window closes.
    #[arg(long, value_name = "PATH")]
    pub probe_json: Option<PathBuf>,
    /// Test hook: resize the window at a frame (FRAME:WxH; 0x0 = minimise). Repeatable.
    #[arg(long, value_name = "FRAME:WxH", value_parser = parse_resize)]
    pub resize_at: Vec<(u32, (u32, u32))>,
    /// Where the save buttons write (EXR, PNG, settings) [default: the current folder].
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// Use the ray-tracing device whose name contains NAME (see `neelab devices`).
    #[arg(long, value_name = "NAME")]
    pub device: Option<String>,
    /// Read shaders from DIR (watched: edits are recompiled and swapped in live).
    #[arg(long, value_name = "DIR")]
    pub shader_dir: Option<PathBuf>,
}

impl ViewArgs {
    /// The inspector with no arguments (`neelab` alone, with a display).
    pub fn default_scene() -> ViewArgs {
        match Cli::parse_from(["neelab", "view"]).command {
            Some(Command::View(args)) => *args,
            _ => unreachable!("`neelab view` parses as the view command"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lights::LightSamplerKind;
    use crate::render::{Integrator, OffsetMode};
    use crate::sampling::mis::MisHeuristic;

    fn parse_render(line: &str) -> RenderArgs {
        let words: Vec<&str> = line.split_whitespace().collect();
        match Cli::try_parse_from(words).unwrap().command {
            Some(Command::Render(a)) => *a,
            _ => panic!("not a render command"),
        }
    }

    /// The inspector's "copy command line" gives `neelab render` exactly its settings and camera.
    #[test]
    fn the_copied_command_line_reproduces_settings_and_camera() {
        let scene = Scene::load_default().unwrap();
        let s = RenderSettings {
            width: 97,
            height: 55,
            spp: 33,
            integrator: Integrator::NeeBsdf,
            light_sampler: LightSamplerKind::Uniform,
            mis_heuristic: MisHeuristic::Balance,
            offset_mode: OffsetMode::Robust,
            tmax_epsilon: 2.5e-6,
            debug_light_pdf_scale: 1.5,
            error_estimate: true,
            ..Default::default()
        };
        let camera = Camera {
            from: glam::Vec3::new(-0.3, 1.25, 2.0),
            to: glam::Vec3::new(0.1, 0.9, -0.1),
            up: glam::Vec3::new(0.0, 1.0, 0.1),
            vfov: 41.5,
        };
        let line = keys::render_command_line(&scene.source, &s, &camera);
        let args = parse_render(&line);
        assert_eq!(args.resolve(&scene).unwrap(), (s, camera), "{line}");
    }

    #[test]
    fn flags_override_settings_files_which_override_scene_files() {
        let scene = Scene::load_default().unwrap();
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("s.toml");
        std::fs::write(&file, "integrator = \"nee\"\nspp = 5\nseed = 9\n").unwrap();
        let line = format!("neelab render --settings {} --spp 7", file.display());
        let (s, _) = parse_render(&line).resolve(&scene).unwrap();
        assert_eq!((s.integrator, s.spp, s.seed, s.width), (Integrator::Nee, 7, 9, 256));
        std::fs::write(&file, "integrater = \"nee\"\n").unwrap();
        let e = parse_render(&line).resolve(&scene).unwrap_err();
        assert!(e.contains("s.toml") && e.contains("integrater"), "{e}");
    }

    #[test]
    fn view_arguments_parse() {
        assert_eq!(parse_size("640x480").unwrap(), (640, 480));
        assert_eq!(parse_pixel("3,4").unwrap(), (3, 4));
        assert_eq!(parse_resize("5:0x0").unwrap(), (5, (0, 0)));
        assert!(parse_size("640").is_err());
        let v = ViewArgs::default_scene();
        assert!(v.scene.is_none() && v.set.is_empty());
    }
}

/// `neelab bench SCENE…` (docs/benchmarks.md, "neelab bench").
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Scene files (TOML, OBJ, glTF/GLB); none: the built-in default scene.
    pub scenes: Vec<PathBuf>,
    /// Only the configurations whose label contains one of these (`bsdf` always stays: the
    /// efficiencies are relative to it), e.g. `--configs tree,restir`.
    #[arg(long, value_delimiter = ',', value_name = "A,B")]
    pub configs: Option<Vec<String>>,
    /// Every configuration (27 estimators × 2 samplers) instead of the quick set of 12.
    #[arg(long)]
    pub all_configs: bool,
    /// Wall-clock seconds for the whole run, references included: each scene gets its share,
    /// its reference 40 % of it, each configuration an equal part of the rest.
    #[arg(long, value_name = "SECONDS")]
    pub budget: Option<f64>,
    /// The reference: an EXR of merged sample ranges (`neelab merge`), checked against the
    /// scene and the bench's settings. Without it one is rendered and cached.
    #[arg(long, value_name = "REF.exr", conflicts_with = "reference_spp")]
    pub reference: Option<PathBuf>,
    /// Samples of the rendered reference (default 4096; with --budget, up to 65536 within its share).
    #[arg(long, value_name = "N")]
    pub reference_spp: Option<u32>,
    /// The report's folder: report.md, report.json, one plot per scene.
    #[arg(long, value_name = "DIR", default_value = "bench")]
    pub out: PathBuf,
    /// Where rendered references are cached [default: $XDG_CACHE_HOME/neelab/references, else
    /// ~/.cache/neelab/references].
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
    /// Write the winner's estimator keys as a settings file (`neelab render --settings`).
    #[arg(long, value_name = "BEST.toml")]
    pub write_settings: Option<PathBuf>,
    /// The longer side of the bench's image in pixels (the scene's aspect is kept).
    #[arg(long, value_name = "N", default_value_t = 96)]
    pub size: u32,
    /// The snapshots' last spp (a power of two; default 256, with --budget 65536 as a bound).
    #[arg(long, value_name = "N")]
    pub max_spp: Option<u32>,
    /// Also measure the platform's ceiling (trace-only kernels against the integrator).
    #[arg(long)]
    pub ceiling: bool,
    /// A settings key (docs/settings.md) for every render of the run, e.g. `--set max_bounces=3`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Use the RT device whose name contains NAME.
    #[arg(long, value_name = "NAME")]
    pub device: Option<String>,
}
