//! The settings vocabulary shared by every way of setting them: `neelab render` flags,
//! settings files (`--settings FILE`), the inspector's `--set key=value`, and the command
//! lines and TOML snippets the inspector writes — one table of keys
//! ([`RenderSettings`]'s declaration and [`CameraOverride`]'s, `settings_struct!`), one parser,
//! so what the inspector copies is what `neelab render` reads. docs/settings.md lists the keys
//! ([`settings_markdown`] makes its table). A `-` in a key may be written `_` and vice versa.
use crate::render::RenderSettings;
use crate::scene::Camera;
use crate::setting::{KeyInfo, SettingsTable};
use glam::Vec3;
use std::path::Path;

crate::settings_struct! {
    /// Camera values set by keys, applied over the scene's camera (`None`: the scene's).
    #[derive(Debug, Clone, PartialEq)]
    pub struct CameraOverride {
        pub from: Option<Vec3> = None => key "camera_from", help "camera position x,y,z (overrides the scene's camera)";
        pub to: Option<Vec3> = None => key "camera_to", help "the point the camera looks at, x,y,z";
        pub up: Option<Vec3> = None => key "camera_up", help "camera up vector, x,y,z";
        pub vfov: Option<f32> = None => key "vfov", help "full vertical field of view, degrees";
    }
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

    /// Every value of `camera` set.
    pub fn all_of(camera: &Camera) -> CameraOverride {
        CameraOverride { from: Some(camera.from), to: Some(camera.to), up: Some(camera.up), vfov: Some(camera.vfov) }
    }

    pub fn is_empty(&self) -> bool {
        *self == CameraOverride::default()
    }
}

/// Every render key (settings, then camera) with what it takes, in table order.
pub fn render_keys() -> Vec<KeyInfo> {
    let mut out = RenderSettings::keys();
    CameraOverride::key_infos(&mut out);
    out
}

/// The keys' table of docs/settings.md, made from the declarations.
pub fn settings_markdown() -> String {
    let mut out = String::from("| key | value | default | what it does |\n|---|---|---|---|\n");
    let mut camera_keys = Vec::new();
    CameraOverride::key_infos(&mut camera_keys);
    let rows = RenderSettings::keys().into_iter().map(|k| {
        let default = format!("`{}`", k.default);
        (k, default)
    });
    for (k, default) in rows.chain(camera_keys.into_iter().map(|k| (k, "the scene's".to_string()))) {
        let aliases: String = k.aliases.iter().map(|a| format!(" (also read as `{a}`)")).collect();
        out.push_str(&format!("| `{}`{aliases} | {} | {default} | {} |\n", k.key, k.value, k.help.replace('|', "\\|")));
    }
    out
}

/// The name a settings value is written under (for code generic over the settings enums;
/// one enum's own `name()` says the same).
pub fn value_name<T: crate::setting::SettingValue>(v: T) -> String {
    v.format_setting()
}

/// The markers around the generated table in docs/settings.md.
pub const SETTINGS_TABLE_BEGIN: &str =
    "<!-- render keys: made by `cargo xtask settings-doc` from the declarations; do not edit -->";
pub const SETTINGS_TABLE_END: &str = "<!-- end of render keys -->";

/// `page` (docs/settings.md) with the table between the markers made anew.
pub fn with_settings_table(page: &str) -> Result<String, String> {
    let begin = page.find(SETTINGS_TABLE_BEGIN).ok_or("the page has no begin marker")? + SETTINGS_TABLE_BEGIN.len();
    let end = page[begin..].find(SETTINGS_TABLE_END).ok_or("the page has no end marker")? + begin;
    Ok(format!("{}\n{}{}", &page[..begin], settings_markdown(), &page[end..]))
}

/// A key with `-` and `_` made the same.
pub fn normalize_key(key: &str) -> String {
    key.trim().replace('-', "_")
}

/// Applies one `key = value`. `Ok(false)`: not a key of this module (the caller may know it).
pub fn apply_render_key(
    s: &mut RenderSettings,
    camera: &mut CameraOverride,
    key: &str,
    value: &str,
) -> Result<bool, String> {
    let key = normalize_key(key);
    Ok(s.apply_key(&key, value)? || camera.apply_key(&key, value)?)
}

/// `key=value` split at the first `=`.
pub fn split_assignment(text: &str) -> Result<(String, String), String> {
    let (k, v) = text.split_once('=').ok_or_else(|| format!("'{text}' is not key=value"))?;
    if k.trim().is_empty() {
        return Err(format!("'{text}' has no key"));
    }
    Ok((normalize_key(k), v.trim().to_string()))
}

/// Every key of `s` and `camera` with its value, in table order.
pub fn render_assignments(s: &RenderSettings, camera: &Camera) -> Vec<(&'static str, String)> {
    let mut out = Vec::new();
    s.assignments(&mut out);
    CameraOverride::all_of(camera).assignments(&mut out);
    out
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
    let mut assignments = Vec::new();
    s.toml_assignments(&mut assignments);
    CameraOverride::all_of(camera).toml_assignments(&mut assignments);
    for (key, value) in assignments {
        out.push_str(&format!("{key} = {value}\n"));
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
    use crate::lights::LightSamplerKind;
    use crate::render::{Integrator, TriangleSampling};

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
