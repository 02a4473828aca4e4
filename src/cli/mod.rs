//! The `neelab` command line: what each subcommand accepts (clap), and how flags, settings
//! files and the scene file combine into render settings. Lives in the library so that what
//! the inspector writes (command lines, settings files) is tested against this parser.
//!
//! Precedence, lowest first: built-in defaults, the scene file's `[render]` (and camera),
//! `--settings FILE`, then flags given on the command line.
pub mod keys;

use crate::lights::LightSamplerKind;
use crate::render::{Backend, Integrator, OffsetMode, RenderOverrides, RenderSettings, ShadowEnd, TriangleSampling};
use crate::sampling::mis::MisHeuristic;
use crate::scene::{Camera, Scene};
use clap::{Args, Parser, Subcommand};
use keys::{apply_render_key, value_name, CameraOverride};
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

/// Values of a flag `x,y,z`.
fn parse_vec3(text: &str) -> Result<glam::Vec3, String> {
    let mut s = RenderSettings::default();
    let mut c = CameraOverride::default();
    apply_render_key(&mut s, &mut c, "camera_from", text)?;
    Ok(c.from.expect("set above"))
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
    /// Samples per pixel (overrides the scene file's [render] spp; default 64).
    #[arg(long)]
    pub spp: Option<u32>,
    /// Image width in pixels (overrides [render] width; default 256).
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height in pixels (overrides [render] height; default 256).
    #[arg(long)]
    pub height: Option<u32>,
    /// At most this many scattering events per path (0 = emitters seen directly only;
    /// overrides [render] max_bounces; default 8).
    #[arg(long)]
    pub max_bounces: Option<u32>,
    /// Random seed (overrides [render] seed; default 0). Same seed, same device: same bits.
    #[arg(long)]
    pub seed: Option<u32>,
    /// bsdf | nee | nee+bsdf (double counting, wrong on purpose) | mis [default: mis].
    #[arg(long, value_enum)]
    pub integrator: Option<Integrator>,
    /// How NEE chooses a light [default: power].
    #[arg(long, value_enum)]
    pub light_sampler: Option<LightSamplerKind>,
    /// How NEE picks a point on a triangle light [default: area].
    #[arg(long, value_enum)]
    pub triangle_sampling: Option<TriangleSampling>,
    /// MIS heuristic of the `mis` integrator [default: power].
    #[arg(long, value_enum)]
    pub mis_heuristic: Option<MisHeuristic>,
    /// error-bound: pbrt-v4's floating-point error bound of the hit point; fixed: origin + n ×
    /// shadow offset; robust: Wächter & Binder's ulp offset [default: error-bound].
    #[arg(long, value_enum)]
    pub offset_mode: Option<OffsetMode>,
    /// exact: point/spot lights at their distance, triangle light points pushed off the light
    /// by their error bound; relative: distance × (1 − tmax epsilon) [default: exact].
    #[arg(long, value_enum)]
    pub shadow_end: Option<ShadowEnd>,
    /// Samples per pixel per pass (one ray-tracing launch) [default: 1].
    #[arg(long)]
    pub samples_per_pass: Option<u32>,
    /// Russian roulette after this many scattering events [default: 3].
    #[arg(long)]
    pub rr_start: Option<u32>,
    /// Ray origin offset along the geometric normal, in world units (--offset-mode fixed)
    /// [default: 1e-4].
    #[arg(long)]
    pub shadow_offset: Option<f32>,
    /// --shadow-end relative: shadow rays end at distance × (1 − E) [default: 1e-3].
    #[arg(long)]
    pub tmax_epsilon: Option<f32>,
    /// Debug: scale the light pdf the BSDF-hit side of MIS uses (1 = correct; anything else is
    /// a planted bug that `--aov mis_audit` shows) [default: 1].
    #[arg(long)]
    pub debug_light_pdf_scale: Option<f32>,
    /// Debugging switch: compile every scene feature into the shaders, not only those the scene
    /// needs (what specialisation saves: `cargo xtask bench`).
    #[arg(long)]
    pub all_features: bool,
    /// Trace path: pipeline (traceRayEXT, closest-hit and miss shaders) or query (ray queries
    /// in a compute shader, the same integrator source); auto picks the faster measured on
    /// the device's kind: query on lavapipe, pipeline on GPUs [default: auto].
    #[arg(long, value_enum)]
    pub backend: Option<Backend>,
    /// The path's random numbers: independent (PCG32) or sobol (Owen-scrambled, index-shuffled
    /// Sobol, padded per dimension; docs/next-event-estimation.md "Samplers") [default: sobol].
    #[arg(long, value_enum)]
    pub sampler: Option<crate::sampling::sobol::SamplerKind>,
    /// --light-sampler restir: unbiased (weights that account for visibility) or biased (1/M)
    /// [default: unbiased].
    #[arg(long, value_enum)]
    pub restir_mode: Option<crate::render::RestirMode>,
    /// --light-sampler restir, unbiased mode: the MIS weights of the combined reservoirs,
    /// z (1/Z) or balance (their targets as densities, Bitterli eq. 22) [default: z].
    #[arg(long, value_enum)]
    pub restir_weights: Option<crate::render::RestirWeights>,
    /// --light-sampler restir: where visibility enters, reuse (every reservoir keeps only
    /// samples its surface sees; the unbiased weights trace a shadow ray per combined
    /// reservoir) or shading (unshadowed targets, one shadow ray for the shaded sample)
    /// [default: reuse].
    #[arg(long, value_enum)]
    pub restir_visibility: Option<crate::render::RestirVisibility>,
    /// --light-sampler restir: initial candidates per pixel and sample [default: 16].
    #[arg(long)]
    pub restir_candidates: Option<u32>,
    /// --light-sampler restir: the light sampler the initial candidates come from
    /// [default: power].
    #[arg(long, value_enum)]
    pub restir_source: Option<LightSamplerKind>,
    /// --light-sampler restir: spatial neighbours (0 = no spatial reuse, at most 8) [default: 3].
    #[arg(long)]
    pub restir_neighbours: Option<u32>,
    /// --light-sampler restir: spatial radius in pixels, or auto: 4 % of the image's smaller
    /// side, at least 1.5 px [default: auto].
    #[arg(long, value_name = "PIXELS|auto")]
    pub restir_radius: Option<String>,
    /// --light-sampler restir: temporal history clamp, × M (0 = no temporal reuse) [default: 20].
    #[arg(long)]
    pub restir_history: Option<u32>,
    /// --light-sampler restir: samples per independent chain (history dropped at each start)
    /// [default: 8].
    #[arg(long)]
    pub restir_chain: Option<u32>,
    /// --light-sampler restir: the light sampler of the later vertices [default: tree].
    #[arg(long, value_enum)]
    pub restir_secondary: Option<LightSamplerKind>,
    /// Camera position x,y,z (overrides the scene's camera).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub camera_from: Option<glam::Vec3>,
    /// Point the camera looks at, x,y,z.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub camera_to: Option<glam::Vec3>,
    /// Camera up vector, x,y,z.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub camera_up: Option<glam::Vec3>,
    /// Full vertical field of view in degrees.
    #[arg(long)]
    pub vfov: Option<f32>,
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
    /// Two independent halves of the samples, so the render estimates its own error (relMSE,
    /// no reference needed): printed in the summary and `--stats-json`. Changes the sample
    /// sequence (the images are not bit-identical to a render without it).
    #[arg(long)]
    pub error_estimate: bool,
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

impl RenderArgs {
    /// The flags given, as `key = value` pairs of [`keys`].
    fn flag_assignments(&self) -> Vec<(&'static str, String)> {
        let v3 = |v: glam::Vec3| format!("{},{},{}", v.x, v.y, v.z);
        let mut out = Vec::new();
        let mut put = |k: &'static str, v: Option<String>| {
            if let Some(v) = v {
                out.push((k, v));
            }
        };
        put("width", self.width.map(|v| v.to_string()));
        put("height", self.height.map(|v| v.to_string()));
        put("spp", self.spp.map(|v| v.to_string()));
        put("max_bounces", self.max_bounces.map(|v| v.to_string()));
        put("seed", self.seed.map(|v| v.to_string()));
        put("integrator", self.integrator.map(value_name));
        put("light_sampler", self.light_sampler.map(value_name));
        put("triangle_sampling", self.triangle_sampling.map(value_name));
        put("mis_heuristic", self.mis_heuristic.map(value_name));
        put("offset_mode", self.offset_mode.map(value_name));
        put("shadow_end", self.shadow_end.map(value_name));
        put("samples_per_pass", self.samples_per_pass.map(|v| v.to_string()));
        put("rr_start", self.rr_start.map(|v| v.to_string()));
        put("shadow_offset", self.shadow_offset.map(|v| v.to_string()));
        put("tmax_epsilon", self.tmax_epsilon.map(|v| v.to_string()));
        put("debug_light_pdf_scale", self.debug_light_pdf_scale.map(|v| v.to_string()));
        put("camera_from", self.camera_from.map(v3));
        put("camera_to", self.camera_to.map(v3));
        put("camera_up", self.camera_up.map(v3));
        put("vfov", self.vfov.map(|v| v.to_string()));
        put("all_features", self.all_features.then(|| "true".to_string()));
        put("error_estimate", (self.error_estimate || self.target_error.is_some()).then(|| "true".to_string()));
        if self.target_error.is_some() && self.spp.is_none() {
            put("spp", Some(TARGET_ERROR_MAX_SPP.to_string()));
        }
        put("backend", self.backend.map(value_name));
        put("sampler", self.sampler.map(value_name));
        put("restir_mode", self.restir_mode.map(value_name));
        put("restir_weights", self.restir_weights.map(value_name));
        put("restir_visibility", self.restir_visibility.map(value_name));
        put("restir_candidates", self.restir_candidates.map(|v| v.to_string()));
        put("restir_source", self.restir_source.map(value_name));
        put("restir_neighbours", self.restir_neighbours.map(|v| v.to_string()));
        put("restir_radius", self.restir_radius.clone());
        put("restir_history", self.restir_history.map(|v| v.to_string()));
        put("restir_chain", self.restir_chain.map(|v| v.to_string()));
        put("restir_secondary", self.restir_secondary.map(value_name));
        out
    }

    /// Settings and camera for `scene`: defaults, then the scene file, `--settings`, flags.
    pub fn resolve(&self, scene: &Scene) -> Result<(RenderSettings, Camera), String> {
        resolve_settings(scene, self.settings.as_deref(), &self.flag_assignments())
    }
}

/// Defaults ← the scene's `[render]` and camera ← `settings_file` ← `assignments`.
pub fn resolve_settings(
    scene: &Scene,
    settings_file: Option<&std::path::Path>,
    assignments: &[(&str, String)],
) -> Result<(RenderSettings, Camera), String> {
    let mut settings = RenderSettings::resolve(&scene.render, &RenderOverrides::default());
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
    Ok((settings, camera.apply(&scene.camera_or_default())))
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
    /// Every configuration (25 estimators × 2 samplers) instead of the quick set of 11.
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
