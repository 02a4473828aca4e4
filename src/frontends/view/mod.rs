//! `neelab view`: the interactive NEE inspector (docs/inspector.md).
//!
//! - [`inspector`]: the state and per-frame step, without a window: renderers A and B,
//!   settings applied as their variants finish compiling in the background, frame budget,
//!   statistics, relMSE curves, path probe.
//! - [`panel`]: the egui overlay and the image area's input.
//! - [`display`]: the display pass (accumulation → swapchain image on the device).
//! - [`camera_control`], [`budget`]: pure helpers, unit-tested.
//! - `app`: winit's event loop and the frame.
#![forbid(unsafe_code)]

mod app;
pub mod budget;
pub mod camera_control;
pub mod display;
pub mod inspector;
pub mod panel;
pub mod race;

use crate::cli::keys::{apply_render_key, normalize_key, split_assignment, CameraOverride};
use crate::cli::{resolve_settings, ViewArgs};
use crate::render::{Aov, RenderError, RenderSettings};
use crate::scene::{Camera, Scene};
use crate::shaders::ShaderSources;
use inspector::{CompareMode, Mapping, ViewSettings};
use std::path::PathBuf;

/// Why the inspector stopped with an error.
#[derive(Debug)]
pub struct ViewError {
    pub message: String,
    /// No usable device (exit code 2, as for `neelab render`).
    pub no_device: bool,
}

impl ViewError {
    fn new(message: String) -> ViewError {
        ViewError { message, no_device: false }
    }

    fn from_vk(e: crate::vk::VkError) -> ViewError {
        ViewError { no_device: e.is_no_device(), message: e.to_string() }
    }

    fn from_render(e: RenderError) -> ViewError {
        match e {
            RenderError::Vulkan(v) => ViewError::from_vk(v),
            other => ViewError::new(other.to_string()),
        }
    }
}

/// Whether a window can be opened: an X11 or Wayland display is named in the environment.
pub fn display_available() -> bool {
    ["DISPLAY", "WAYLAND_DISPLAY"].iter().any(|k| std::env::var_os(k).is_some_and(|v| !v.is_empty()))
}

/// The inspector's target spp when no `--set spp=N` or settings file names one: it keeps
/// refining long after a headless render would stop.
pub const DEFAULT_TARGET_SPP: u32 = 4096;

/// Keys of `--set` (and settings files) that belong to the view, with what they take.
pub const VIEW_KEYS: &[(&str, &str)] = &[
    ("view", "beauty or any AOV name (neelab aovs)"),
    ("mapping", "auto | tonemap | false-colour"),
    ("exposure", "stops"),
    ("nan_highlight", "true | false"),
    ("compare", "off | split | difference"),
    ("split", "0..1"),
    ("difference_range", "auto | a positive number"),
    ("render_scale", "1 | 0.5 | 0.25"),
    ("overlay", "true | false"),
    ("record_all_aovs", "true | false"),
    ("b.<key>", "any render key, for compare mode's B"),
];

fn parse_bool(key: &str, v: &str) -> Result<bool, String> {
    match v.trim() {
        "true" | "1" | "on" | "yes" => Ok(true),
        "false" | "0" | "off" | "no" => Ok(false),
        _ => Err(format!("{key}: '{v}' is not true or false")),
    }
}

fn parse_f32(key: &str, v: &str) -> Result<f32, String> {
    v.trim().parse::<f32>().ok().filter(|x| x.is_finite()).ok_or_else(|| format!("{key}: '{v}' is not a number"))
}

/// Applies a view key. `Ok(false)`: not a view key.
pub fn apply_view_key(view: &mut ViewSettings, key: &str, value: &str) -> Result<bool, String> {
    let k = normalize_key(key);
    match k.as_str() {
        "view" => {
            view.layer =
                Aov::parse(value.trim()).ok_or_else(|| format!("view: unknown layer '{value}' (see neelab aovs)"))?
        }
        "mapping" => {
            view.mapping = match value.trim() {
                "auto" => Mapping::Auto,
                "tonemap" | "tone-map" => Mapping::Tonemap,
                "false-colour" | "false_colour" | "false-color" => Mapping::FalseColour,
                _ => return Err(format!("mapping: '{value}' is not auto, tonemap or false-colour")),
            }
        }
        "exposure" => view.exposure_ev = parse_f32(&k, value)?,
        "nan_highlight" => view.nan_highlight = parse_bool(&k, value)?,
        "compare" => {
            view.compare = match value.trim() {
                "off" => CompareMode::Off,
                "split" => CompareMode::Split,
                "difference" => CompareMode::Difference,
                _ => return Err(format!("compare: '{value}' is not off, split or difference")),
            }
        }
        "split" => view.split = parse_f32(&k, value)?.clamp(0.0, 1.0),
        "difference_range" => {
            view.difference_range = if value.trim() == "auto" {
                None
            } else {
                let r = parse_f32(&k, value)?;
                if !(r > 0.0) {
                    return Err(format!("difference_range: {value} is not positive"));
                }
                Some(r)
            }
        }
        "render_scale" => {
            let s = parse_f32(&k, value)?;
            if ![1.0, 0.5, 0.25].contains(&s) {
                return Err(format!("render_scale: {value} is not 1, 0.5 or 0.25"));
            }
            view.render_scale = s;
        }
        "overlay" => view.overlay = parse_bool(&k, value)?,
        "record_all_aovs" => view.record_all_aovs = parse_bool(&k, value)?,
        _ => return Ok(false),
    }
    Ok(true)
}

/// Everything decided before the window opens.
struct Startup {
    args: ViewArgs,
    scene: Scene,
    settings: RenderSettings,
    settings_b: RenderSettings,
    camera: Camera,
    view: ViewSettings,
    fixed_size: Option<(u32, u32)>,
    reference: Option<(PathBuf, crate::output::Image)>,
    sources: ShaderSources,
    out_dir: PathBuf,
    /// `--race`: the configurations raced from the first frame.
    race: Vec<crate::bench::Config>,
}

fn prepare(args: ViewArgs) -> Result<Startup, ViewError> {
    let scene = match &args.scene {
        Some(p) => Scene::load(p),
        None => Scene::load_default(),
    }
    .map_err(|e| ViewError::new(e.to_string()))?;
    for w in &scene.stats.warnings {
        eprintln!("warning: {w}");
    }
    // Settings-file and --set keys: view keys, B's keys (b.*), the rest are A's render keys.
    let mut pairs: Vec<(String, String, String)> = Vec::new(); // (origin, key, value)
    if let Some(path) = &args.settings {
        for (k, v) in crate::cli::keys::read_settings_file(path).map_err(ViewError::new)? {
            pairs.push((path.display().to_string(), k, v));
        }
    }
    for s in &args.set {
        let (k, v) = split_assignment(s).map_err(|e| ViewError::new(format!("--set: {e}")))?;
        pairs.push(("--set".into(), k, v));
    }
    let mut view = ViewSettings::default();
    let mut a_pairs: Vec<(&str, String)> = Vec::new();
    let mut b_pairs: Vec<(String, String, String)> = Vec::new();
    for (origin, k, v) in &pairs {
        if let Some(bk) = k.strip_prefix("b.") {
            b_pairs.push((origin.clone(), bk.to_string(), v.clone()));
        } else if !apply_view_key(&mut view, k, v).map_err(|e| ViewError::new(format!("{origin}: {e}")))? {
            a_pairs.push((k.as_str(), v.clone()));
        }
    }
    let (mut settings, camera) =
        resolve_settings(&scene, None, &a_pairs).map_err(|e| ViewError::new(format!("--set: {e}")))?;
    if !a_pairs.iter().any(|(k, _)| *k == "spp") {
        settings.spp = DEFAULT_TARGET_SPP;
    }
    let explicit_size = a_pairs.iter().any(|(k, _)| *k == "width" || *k == "height");
    let mut settings_b = RenderSettings { seed: settings.seed.wrapping_add(1), ..settings.clone() };
    let mut unused_camera = CameraOverride::default();
    for (origin, k, v) in &b_pairs {
        if !apply_render_key(&mut settings_b, &mut unused_camera, k, v)
            .map_err(|e| ViewError::new(format!("{origin}: b.{e}")))?
        {
            return Err(ViewError::new(format!("{origin}: unknown key 'b.{k}'")));
        }
    }
    if !unused_camera.is_empty() {
        return Err(ViewError::new("b.camera_*: A and B share the camera".into()));
    }
    let reference = match &args.reference {
        Some(p) => Some((p.clone(), crate::output::read_exr(p).map_err(|e| ViewError::new(e.to_string()))?)),
        None => None,
    };
    if let Some((path, _)) = &reference {
        // A render of neelab's sample ranges (`neelab merge`; docs/cluster.md) says which scene
        // it is of: another scene's reference would make every error map a lie.
        let (_, header) = crate::output::read_exr_with_header(path).map_err(|e| ViewError::new(e.to_string()))?;
        let hash = format!("{:016x}", scene.content_hash());
        if let Some((_, theirs)) = header.iter().find(|(k, _)| k == crate::output::merge::SCENE_HASH) {
            if *theirs != hash {
                return Err(ViewError::new(format!(
                    "--reference {}: its {} is {theirs}, this scene's is {hash}: a reference of another scene",
                    path.display(),
                    crate::output::merge::SCENE_HASH
                )));
            }
        }
    }
    let mut fixed_size = args.size.or(explicit_size.then_some((settings.width, settings.height)));
    if let Some((path, r)) = &reference {
        if fixed_size.is_some_and(|s| s != (r.width, r.height)) {
            return Err(ViewError::new(format!(
                "--reference {} is {}×{}, but the render size is fixed to another",
                path.display(),
                r.width,
                r.height
            )));
        }
        fixed_size = Some((r.width, r.height));
    }
    if let Some((w, h)) = fixed_size {
        settings.width = w;
        settings.height = h;
    }
    let probe_check = RenderSettings { width: 1, height: 1, ..settings.clone() };
    probe_check.validate().map_err(|e| ViewError::new(format!("invalid settings: {e}")))?;
    let sources = match &args.shader_dir {
        Some(d) => ShaderSources::from_dir(d),
        None => ShaderSources::from_env(),
    }
    .map_err(|e| ViewError::new(e.to_string()))?;
    let out_dir = args.out_dir.clone().unwrap_or_else(|| PathBuf::from("."));
    if !out_dir.is_dir() {
        return Err(ViewError::new(format!("--out-dir {}: not a folder", out_dir.display())));
    }
    if let Some(dir) =
        args.screenshot.as_ref().and_then(|p| p.parent()).filter(|d| !d.as_os_str().is_empty() && !d.is_dir())
    {
        return Err(ViewError::new(format!("--screenshot: folder {} does not exist", dir.display())));
    }
    if args.screenshot.is_some() && args.frames.is_none() && args.until_spp.is_none() {
        return Err(ViewError::new("--screenshot needs --frames N or --until-spp N".into()));
    }
    if let Some(n) = args.until_spp.filter(|&n| n > settings.spp) {
        return Err(ViewError::new(format!(
            "--until-spp {n}: the render stops at {} spp (raise it with --set spp={n})",
            settings.spp
        )));
    }
    let race = match &args.race {
        Some(list) => {
            let race = list
                .split(',')
                .filter(|item| !item.trim().is_empty())
                .map(crate::bench::config::resolve)
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| ViewError::new(format!("--race: {e}")))?;
            if race.len() < 2 {
                return Err(ViewError::new("--race: a race needs two configurations or more".into()));
            }
            race
        }
        None => Vec::new(),
    };
    Ok(Startup { args, scene, settings, settings_b, camera, view, fixed_size, reference, sources, out_dir, race })
}

/// Opens the inspector and runs until the window closes (or a headless run's `--frames` and
/// `--until-spp` are reached).
pub fn run(args: ViewArgs) -> Result<(), ViewError> {
    let startup = prepare(args)?;
    let event_loop = winit::event_loop::EventLoop::new()
        .map_err(|e| ViewError::new(format!("cannot connect to a display (X11 or Wayland): {e}")))?;
    let mut app = app::App::new(startup);
    event_loop.run_app(&mut app).map_err(|e| ViewError::new(format!("event loop: {e}")))?;
    app.result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn view_keys() {
        let mut v = ViewSettings::default();
        assert!(apply_view_key(&mut v, "view", "mis_audit").unwrap());
        assert!(apply_view_key(&mut v, "compare", "difference").unwrap());
        assert!(apply_view_key(&mut v, "render-scale", "0.5").unwrap());
        assert!(apply_view_key(&mut v, "overlay", "false").unwrap());
        assert_eq!(
            (v.layer, v.compare, v.render_scale, v.overlay),
            (Aov::MisAudit, CompareMode::Difference, 0.5, false)
        );
        assert!(!apply_view_key(&mut v, "integrator", "mis").unwrap());
        assert!(apply_view_key(&mut v, "render_scale", "0.3").is_err());
        assert!(apply_view_key(&mut v, "view", "nope").is_err());
    }
}
