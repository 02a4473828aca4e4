//! The settings vocabulary shared by every way of setting them: `neelab render` flags,
//! settings files (`--settings FILE`), the inspector's `--set key=value`, and the command
//! lines and TOML snippets the inspector writes — one list of keys, one parser, so what the
//! inspector copies is what `neelab render` reads.
//!
//! Keys (a `-` in a key may be written `_` and vice versa):
//! `width`, `height`, `spp`, `max_bounces`, `seed`, `integrator` (bsdf | nee | nee+bsdf | mis),
//! `light_sampler` (uniform | power | tree | restir), `restir_mode` (unbiased | biased),
//! `restir_weights` (z | balance), `restir_visibility` (reuse | shading), `restir_candidates`,
//! `restir_source` (uniform | power | tree), `restir_neighbours`, `restir_radius`,
//! `restir_history`, `restir_chain`,
//! `restir_secondary` (uniform | power | tree), `triangle_sampling` (area | solid-angle),
//! `mis_heuristic` (power | balance), `offset_mode` (error-bound | fixed | robust),
//! `shadow_offset`, `shadow_end` (exact | relative), `tmax_epsilon`, `samples_per_pass`,
//! `rr_start`, `debug_light_pdf_scale`, `backend` (auto | pipeline | query),
//! `sampler` (independent | sobol), `all_features`, `error_estimate`,
//! `camera_from`, `camera_to`, `camera_up` (x,y,z), `vfov` (degrees).
use crate::lights::LightSamplerKind;
use crate::render::{Backend, Integrator, OffsetMode, RenderSettings, ShadowEnd, TriangleSampling};
use crate::sampling::mis::MisHeuristic;
use crate::sampling::sobol::SamplerKind;
use crate::scene::Camera;
use clap::ValueEnum;
use glam::Vec3;
use std::path::Path;

/// The keys of this module with what they take (for help texts).
pub const RENDER_KEYS: &[(&str, &str)] = &[
    ("width", "pixels"),
    ("height", "pixels"),
    ("spp", "samples per pixel (the inspector's target)"),
    ("max_bounces", "scattering events per path"),
    ("seed", "random seed"),
    ("integrator", "bsdf | nee | nee+bsdf | mis"),
    ("light_sampler", "uniform | power | tree | restir"),
    ("triangle_sampling", "area | solid-angle"),
    ("mis_heuristic", "power | balance"),
    ("offset_mode", "error-bound | fixed | robust"),
    ("shadow_offset", "ray offset in world units (offset_mode fixed)"),
    ("shadow_end", "exact | relative"),
    ("tmax_epsilon", "shadow_end relative: shadow rays end at distance × (1 − ε)"),
    ("samples_per_pass", "samples per pixel per launch (neelab render)"),
    ("rr_start", "Russian roulette after this many scattering events"),
    ("debug_light_pdf_scale", "planted MIS bug: the BSDF-hit side uses S × the light pdf (1 = correct)"),
    ("all_features", "debugging: compile every scene feature in (true | false)"),
    ("error_estimate", "two independent halves of the samples, for a reference-free error estimate (true | false)"),
    ("backend", "auto | pipeline | query (ray queries in a compute shader)"),
    ("sampler", "independent | sobol (Owen-scrambled Sobol)"),
    ("restir_mode", "light_sampler restir: unbiased (weights with visibility) | biased (1/M)"),
    ("restir_weights", "light_sampler restir, unbiased: z (1/Z) | balance (targets as densities)"),
    (
        "restir_visibility",
        "light_sampler restir: reuse (reservoirs keep what their surface sees) | shading (one shadow ray, at shading)",
    ),
    ("restir_candidates", "light_sampler restir: initial candidates per pixel and sample"),
    ("restir_source", "light_sampler restir: uniform | power | tree, where the initial candidates come from"),
    ("restir_neighbours", "light_sampler restir: spatial neighbours (0 = none, at most 8)"),
    ("restir_radius", "light_sampler restir: spatial radius, pixels | auto (4 % of the smaller side)"),
    ("restir_history", "light_sampler restir: temporal history clamp × M (0 = no temporal reuse)"),
    ("restir_chain", "light_sampler restir: samples per independent chain"),
    ("restir_secondary", "light_sampler restir: uniform | power | tree at the later vertices"),
    ("camera_from", "x,y,z"),
    ("camera_to", "x,y,z"),
    ("camera_up", "x,y,z"),
    ("vfov", "full vertical field of view, degrees"),
];

/// Camera values set by keys, applied over the scene's camera.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CameraOverride {
    pub from: Option<Vec3>,
    pub to: Option<Vec3>,
    pub up: Option<Vec3>,
    pub vfov: Option<f32>,
}

impl CameraOverride {
    pub fn apply(&self, base: &Camera) -> Camera {
        Camera {
            from: self.from.unwrap_or(base.from),
            to: self.to.unwrap_or(base.to),
            up: self.up.unwrap_or(base.up),
            vfov: self.vfov.unwrap_or(base.vfov),
        }
    }

    pub fn is_empty(&self) -> bool {
        *self == CameraOverride::default()
    }
}

/// A key with `-` and `_` made the same.
pub fn normalize_key(key: &str) -> String {
    key.trim().replace('-', "_")
}

fn finite(key: &str, value: &str) -> Result<f32, String> {
    let v: f32 = value.trim().parse().map_err(|_| format!("{key}: '{value}' is not a number"))?;
    if !v.is_finite() {
        return Err(format!("{key}: {value} is not finite"));
    }
    Ok(v)
}

fn count(key: &str, value: &str) -> Result<u32, String> {
    value.trim().parse().map_err(|_| format!("{key}: '{value}' is not a non-negative integer"))
}

fn choice<T: ValueEnum>(key: &str, value: &str) -> Result<T, String> {
    T::from_str(value.trim(), true).map_err(|_| {
        let names: Vec<String> = T::value_variants()
            .iter()
            .filter_map(|v| v.to_possible_value())
            .map(|p| p.get_name().to_string())
            .collect();
        format!("{key}: '{value}' is not one of {}", names.join(", "))
    })
}

fn boolean(key: &str, value: &str) -> Result<bool, String> {
    match value.trim() {
        "true" => Ok(true),
        "false" => Ok(false),
        _ => Err(format!("{key}: '{value}' is not true or false")),
    }
}

fn vector(key: &str, value: &str) -> Result<Vec3, String> {
    let parts: Vec<&str> = value.trim().trim_matches(|c| c == '[' || c == ']').split(',').collect();
    if parts.len() != 3 {
        return Err(format!("{key}: '{value}' is not three numbers x,y,z"));
    }
    Ok(Vec3::new(finite(key, parts[0])?, finite(key, parts[1])?, finite(key, parts[2])?))
}

/// The name clap gives an enum value (what the CLI accepts).
pub fn value_name<T: ValueEnum>(v: T) -> String {
    v.to_possible_value().map(|p| p.get_name().to_string()).unwrap_or_default()
}

/// Applies one `key = value`. `Ok(false)`: not a key of this module (the caller may know it).
pub fn apply_render_key(
    s: &mut RenderSettings,
    camera: &mut CameraOverride,
    key: &str,
    value: &str,
) -> Result<bool, String> {
    let key = normalize_key(key);
    let k = key.as_str();
    match k {
        "width" => s.width = count(k, value)?,
        "height" => s.height = count(k, value)?,
        "spp" => s.spp = count(k, value)?,
        "max_bounces" => s.max_bounces = count(k, value)?,
        "seed" => s.seed = count(k, value)?,
        "samples_per_pass" => s.samples_per_pass = count(k, value)?,
        "rr_start" => s.rr_start_bounce = count(k, value)?,
        "integrator" => s.integrator = choice::<Integrator>(k, value)?,
        "light_sampler" => s.light_sampler = choice::<LightSamplerKind>(k, value)?,
        "triangle_sampling" => s.triangle_sampling = choice::<TriangleSampling>(k, value)?,
        "mis_heuristic" => s.mis_heuristic = choice::<MisHeuristic>(k, value)?,
        "offset_mode" => s.offset_mode = choice::<OffsetMode>(k, value)?,
        "shadow_end" => s.shadow_end = choice::<ShadowEnd>(k, value)?,
        "backend" => s.backend = choice::<Backend>(k, value)?,
        "sampler" => s.sampler = choice::<SamplerKind>(k, value)?,
        "restir_mode" => s.restir.mode = choice::<crate::render::RestirMode>(k, value)?,
        "restir_weights" => s.restir.weights = choice::<crate::render::RestirWeights>(k, value)?,
        "restir_visibility" => s.restir.visibility = choice::<crate::render::RestirVisibility>(k, value)?,
        "restir_candidates" => s.restir.candidates = count(k, value)?,
        "restir_source" => s.restir.source = choice::<LightSamplerKind>(k, value)?,
        "restir_neighbours" => s.restir.neighbours = count(k, value)?,
        "restir_radius" => s.restir.radius = if value == "auto" { None } else { Some(finite(k, value)?) },
        "restir_history" => s.restir.history = count(k, value)?,
        "restir_chain" => s.restir.chain = count(k, value)?,
        "restir_secondary" => s.restir.secondary = choice::<LightSamplerKind>(k, value)?,
        "shadow_offset" => s.ray_offset = finite(k, value)?,
        "tmax_epsilon" => s.tmax_epsilon = finite(k, value)?,
        "debug_light_pdf_scale" => s.debug_light_pdf_scale = finite(k, value)?,
        "all_features" => s.all_features = boolean(k, value)?,
        "error_estimate" => s.error_estimate = boolean(k, value)?,
        "camera_from" => camera.from = Some(vector(k, value)?),
        "camera_to" => camera.to = Some(vector(k, value)?),
        "camera_up" => camera.up = Some(vector(k, value)?),
        "vfov" => camera.vfov = Some(finite(k, value)?),
        _ => return Ok(false),
    }
    Ok(true)
}

/// `key=value` split at the first `=`.
pub fn split_assignment(text: &str) -> Result<(String, String), String> {
    let (k, v) = text.split_once('=').ok_or_else(|| format!("'{text}' is not key=value"))?;
    if k.trim().is_empty() {
        return Err(format!("'{text}' has no key"));
    }
    Ok((normalize_key(k), v.trim().to_string()))
}

/// Every key of `s` and `camera` with its value, in `RENDER_KEYS` order.
pub fn render_assignments(s: &RenderSettings, camera: &Camera) -> Vec<(&'static str, String)> {
    let v = |x: Vec3| format!("{:?},{:?},{:?}", x.x, x.y, x.z);
    vec![
        ("width", s.width.to_string()),
        ("height", s.height.to_string()),
        ("spp", s.spp.to_string()),
        ("max_bounces", s.max_bounces.to_string()),
        ("seed", s.seed.to_string()),
        ("integrator", value_name(s.integrator)),
        ("light_sampler", value_name(s.light_sampler)),
        ("triangle_sampling", value_name(s.triangle_sampling)),
        ("mis_heuristic", value_name(s.mis_heuristic)),
        ("offset_mode", value_name(s.offset_mode)),
        ("shadow_offset", format!("{:?}", s.ray_offset)),
        ("shadow_end", value_name(s.shadow_end)),
        ("tmax_epsilon", format!("{:?}", s.tmax_epsilon)),
        ("samples_per_pass", s.samples_per_pass.to_string()),
        ("rr_start", s.rr_start_bounce.to_string()),
        ("debug_light_pdf_scale", format!("{:?}", s.debug_light_pdf_scale)),
        ("backend", value_name(s.backend)),
        ("sampler", value_name(s.sampler)),
        ("error_estimate", s.error_estimate.to_string()),
        ("restir_mode", value_name(s.restir.mode)),
        ("restir_weights", value_name(s.restir.weights)),
        ("restir_visibility", value_name(s.restir.visibility)),
        ("restir_candidates", s.restir.candidates.to_string()),
        ("restir_source", value_name(s.restir.source)),
        ("restir_neighbours", s.restir.neighbours.to_string()),
        ("restir_radius", s.restir.radius.map_or("auto".to_string(), |r| format!("{r:?}"))),
        ("restir_history", s.restir.history.to_string()),
        ("restir_chain", s.restir.chain.to_string()),
        ("restir_secondary", value_name(s.restir.secondary)),
        ("camera_from", v(camera.from)),
        ("camera_to", v(camera.to)),
        ("camera_up", v(camera.up)),
        ("vfov", format!("{:?}", camera.vfov)),
    ]
}

/// Quotes `text` for a POSIX shell when it needs it.
pub fn shell_quote(text: &str) -> String {
    let plain = !text.is_empty() && text.chars().all(|c| c.is_ascii_alphanumeric() || "_./-+,=:@".contains(c));
    if plain {
        text.to_string()
    } else {
        format!("'{}'", text.replace('\'', "'\\''"))
    }
}

/// The `neelab render` command line that renders `scene` with exactly `s` from `camera`.
pub fn render_command_line(scene: &Path, s: &RenderSettings, camera: &Camera) -> String {
    let mut out = format!("neelab render {}", shell_quote(&scene.display().to_string()));
    for (key, value) in render_assignments(s, camera) {
        let flag = key.replace('_', "-");
        // A switch (`--error-estimate`) is a flag without a value: present when true.
        match value.as_str() {
            "true" => out.push_str(&format!(" --{flag}")),
            "false" => {}
            _ => out.push_str(&format!(" --{flag} {}", shell_quote(&value))),
        }
    }
    out
}

/// The settings text a range's EXR carries (`neelab_settings`): the settings file of `s` and
/// `camera` without the range's own sample count and the seed (`neelab_seed` holds it) — every
/// range of one render has the same.
pub fn range_settings_text(s: &RenderSettings, camera: &Camera) -> String {
    settings_toml(s, camera)
        .lines()
        .filter(|l| !l.starts_with("spp ") && !l.starts_with("seed ") && !l.starts_with('#'))
        .collect::<Vec<_>>()
        .join("\n")
}

/// A settings file (`--settings FILE`) holding exactly `s` and `camera`.
pub fn settings_toml(s: &RenderSettings, camera: &Camera) -> String {
    let mut out = String::from(
        "# neelab settings: `neelab render SCENE --settings FILE` or `neelab view SCENE --settings FILE`\n",
    );
    for (key, value) in render_assignments(s, camera) {
        let toml_value = match key {
            "integrator" | "light_sampler" | "triangle_sampling" | "mis_heuristic" | "offset_mode" | "shadow_end"
            | "restir_mode" | "restir_weights" | "restir_visibility" | "restir_source" | "restir_secondary"
            | "backend" | "sampler" => {
                format!("\"{value}\"")
            }
            "restir_radius" if value == "auto" => format!("\"{value}\""),
            "camera_from" | "camera_to" | "camera_up" => format!("[{}]", value.replace(',', ", ")),
            _ => value,
        };
        out.push_str(&format!("{key} = {toml_value}\n"));
    }
    out
}

/// The `key = value` pairs of a settings file, in file order, as strings for
/// [`apply_render_key`] (and the inspector's own keys). Errors name the file and key.
pub fn read_settings_file(path: &Path) -> Result<Vec<(String, String)>, String> {
    let text = crate::scene::input::read_text_bounded(path, "settings file", crate::scene::input::MAX_SCENE_FILE_BYTES)
        .map_err(|e| e.to_string())?;
    let table: toml::Table = text.parse().map_err(|e| format!("{}: {e}", path.display()))?;
    let mut out = Vec::new();
    for (key, value) in table {
        let text = match &value {
            toml::Value::String(s) => s.clone(),
            toml::Value::Integer(i) => i.to_string(),
            toml::Value::Float(f) => f.to_string(),
            toml::Value::Boolean(b) => b.to_string(),
            toml::Value::Array(items) => {
                let parts: Result<Vec<String>, String> = items
                    .iter()
                    .map(|i| match i {
                        toml::Value::Integer(n) => Ok(n.to_string()),
                        toml::Value::Float(f) => Ok(f.to_string()),
                        _ => Err(format!("{}: {key}: array elements must be numbers", path.display())),
                    })
                    .collect();
                parts?.join(",")
            }
            _ => return Err(format!("{}: {key}: unsupported value {value}", path.display())),
        };
        out.push((normalize_key(&key), text));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> Camera {
        Camera { from: Vec3::new(0.1, 1.0, 3.9), to: Vec3::new(0.0, 1.0, 0.0), up: Vec3::Y, vfov: 38.5 }
    }

    #[test]
    fn keys_apply_and_refuse_bad_values() {
        let mut s = RenderSettings::default();
        let mut c = CameraOverride::default();
        assert!(apply_render_key(&mut s, &mut c, "integrator", "nee+bsdf").unwrap());
        assert!(apply_render_key(&mut s, &mut c, "light-sampler", "uniform").unwrap());
        assert!(apply_render_key(&mut s, &mut c, "tmax_epsilon", "1e-5").unwrap());
        assert!(apply_render_key(&mut s, &mut c, "camera_from", "1,2,3").unwrap());
        assert_eq!(
            (s.integrator, s.light_sampler, s.tmax_epsilon),
            (Integrator::NeeBsdf, LightSamplerKind::Uniform, 1e-5)
        );
        assert_eq!(c.from, Some(Vec3::new(1.0, 2.0, 3.0)));
        assert!(!apply_render_key(&mut s, &mut c, "exposure", "1").unwrap(), "not a render key");
        for (k, v) in [("integrator", "path"), ("spp", "-1"), ("shadow_offset", "nan"), ("camera_to", "1,2")] {
            let e = apply_render_key(&mut s, &mut c, k, v).unwrap_err();
            assert!(e.contains(k), "{e}");
        }
        assert_eq!(split_assignment("b.integrator = mis").unwrap(), ("b.integrator".into(), "mis".into()));
        assert!(split_assignment("integrator").is_err());
    }

    /// What the inspector writes reads back as the same settings and camera.
    #[test]
    fn settings_files_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.toml");
        let mut c = CameraOverride::default();
        // The ReSTIR radius both ways: auto (a quoted string) and pixels (a number).
        for radius in [Some(7.5), None] {
            let s = RenderSettings {
                integrator: Integrator::Nee,
                triangle_sampling: TriangleSampling::SolidAngle,
                ray_offset: 3.5e-5,
                seed: 7,
                restir: crate::render::RestirSettings {
                    source: LightSamplerKind::Tree,
                    secondary: LightSamplerKind::Power,
                    candidates: 5,
                    weights: crate::render::RestirWeights::Balance,
                    visibility: crate::render::RestirVisibility::Shading,
                    radius,
                    ..Default::default()
                },
                ..Default::default()
            };
            std::fs::write(&path, settings_toml(&s, &camera())).unwrap();
            let mut back = RenderSettings {
                restir: crate::render::RestirSettings { radius: Some(3.0), ..Default::default() },
                ..Default::default()
            };
            c = CameraOverride::default();
            for (k, v) in read_settings_file(&path).unwrap() {
                assert!(apply_render_key(&mut back, &mut c, &k, &v).unwrap(), "{k}");
            }
            assert_eq!(back, s);
        }
        assert_eq!(c.apply(&Camera::framing((Vec3::ZERO, Vec3::ONE))), camera());
        std::fs::write(&path, "integrator = 3\n[camera]\nx = 1\n").unwrap();
        let mut t = RenderSettings::default();
        let e = read_settings_file(&path)
            .and_then(|kv| kv.iter().try_for_each(|(k, v)| apply_render_key(&mut t, &mut c, k, v).map(|_| ())))
            .unwrap_err();
        assert!(e.contains("integrator") || e.contains("camera"), "{e}");
    }

    #[test]
    fn quoting() {
        assert_eq!(shell_quote("a/b.toml"), "a/b.toml");
        assert_eq!(shell_quote("my scene's.toml"), "'my scene'\\''s.toml'");
        assert_eq!(shell_quote("nee+bsdf"), "nee+bsdf");
    }
}
