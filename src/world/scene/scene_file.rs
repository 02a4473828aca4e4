//! The TOML scene file (schema and conventions: docs/scenes.md). Unknown keys are
//! errors, so a typo never silently renders something else.
use super::{Camera, DirectionalLight, Environment, PointLight, RenderConfig, Scene, SceneError, SpotLight};
use crate::materials::MaterialKind;
use glam::Vec3;
use serde::{Deserialize, Deserializer};
use std::path::Path;

/// A vector of exactly N numbers: TOML arrays of another length are errors, never truncated.
fn exactly<'de, D: Deserializer<'de>, T: Deserialize<'de> + Copy + Default, const N: usize>(
    d: D,
) -> Result<[T; N], D::Error> {
    let v: Vec<T> = Vec::deserialize(d)?;
    <[T; N]>::try_from(v.as_slice())
        .map_err(|_| serde::de::Error::custom(format!("expected an array of {N} numbers, found {}", v.len())))
}

fn exactly_opt<'de, D: Deserializer<'de>, T: Deserialize<'de> + Copy + Default, const N: usize>(
    d: D,
) -> Result<Option<[T; N]>, D::Error> {
    exactly::<D, T, N>(d).map(Some)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    camera: Option<CameraSection>,
    render: Option<RenderSection>,
    #[serde(default)]
    mesh: Vec<MeshSection>,
    #[serde(default)]
    light: Vec<LightSection>,
    environment: Option<EnvironmentSection>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraSection {
    // Positions are read as f64 and rebased on the render origin (Scene::origin).
    #[serde(deserialize_with = "exactly")]
    from: [f64; 3],
    #[serde(deserialize_with = "exactly")]
    to: [f64; 3],
    #[serde(default = "default_up", deserialize_with = "exactly")]
    up: [f32; 3],
    vfov: f32,
}

fn default_up() -> [f32; 3] {
    [0.0, 1.0, 0.0]
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RenderSection {
    width: Option<u32>,
    height: Option<u32>,
    spp: Option<u32>,
    max_bounces: Option<u32>,
    seed: Option<u32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MeshSection {
    path: String,
    #[serde(default, deserialize_with = "exactly_opt")]
    emission: Option<[f32; 3]>,
    #[serde(default, deserialize_with = "exactly_opt")]
    albedo: Option<[f32; 3]>,
    #[serde(default, deserialize_with = "exactly_opt")]
    mirror: Option<[f32; 3]>,
}

#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
enum LightSection {
    Point {
        #[serde(deserialize_with = "exactly")]
        position: [f64; 3],
        #[serde(deserialize_with = "exactly")]
        intensity: [f32; 3],
    },
    /// Extension: a spot light as KHR_lights_punctual defines it (angles in degrees).
    Spot {
        #[serde(deserialize_with = "exactly")]
        position: [f64; 3],
        #[serde(deserialize_with = "exactly")]
        direction: [f32; 3],
        #[serde(deserialize_with = "exactly")]
        intensity: [f32; 3],
        inner_angle: f32,
        outer_angle: f32,
    },
    /// Extension: a directional light; `direction` is the way the light travels.
    Directional {
        #[serde(deserialize_with = "exactly")]
        direction: [f32; 3],
        #[serde(deserialize_with = "exactly")]
        irradiance: [f32; 3],
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EnvironmentSection {
    path: Option<String>,
    #[serde(default, deserialize_with = "exactly_opt")]
    color: Option<[f32; 3]>,
    #[serde(default = "one")]
    scale: f32,
}

fn one() -> f32 {
    1.0
}

fn finite(path: &Path, what: &str, v: [f32; 3]) -> Result<Vec3, SceneError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(Vec3::from_array(v))
    } else {
        Err(SceneError::new(path, format!("{what} is not finite: {v:?}")))
    }
}

/// A position of the file, finite, in render coordinates (rebased on the scene's origin).
fn position(scene: &Scene, path: &Path, what: &str, v: [f64; 3]) -> Result<Vec3, SceneError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(scene.to_render(glam::DVec3::from_array(v)))
    } else {
        Err(SceneError::new(path, format!("{what} is not finite: {v:?}")))
    }
}

fn non_negative(path: &Path, what: &str, v: [f32; 3]) -> Result<Vec3, SceneError> {
    let v = finite(path, what, v)?;
    if v.min_element() < 0.0 {
        return Err(SceneError::new(path, format!("{what} is negative: {v:?}")));
    }
    Ok(v)
}

/// A reflectance: every component in [0, 1] (above 1 a surface would create energy).
fn reflectance(path: &Path, what: &str, v: [f32; 3]) -> Result<Vec3, SceneError> {
    let v = non_negative(path, what, v)?;
    if v.max_element() > 1.0 {
        return Err(SceneError::new(path, format!("{what} must be in [0, 1] (a reflectance), got {v:?}")));
    }
    Ok(v)
}

pub fn load(path: &Path) -> Result<Scene, SceneError> {
    let text = super::input::read_text_bounded(path, "TOML scene", super::input::MAX_SCENE_FILE_BYTES)?;
    let file: SceneFile = toml::from_str(&text).map_err(|e| {
        let at = e.span().map(|s| {
            let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
            format!("line {line}: ")
        });
        SceneError::new(path, format!("{}{}", at.unwrap_or_default(), e.message()))
    })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut scene = Scene::empty(path);

    if let Some(r) = file.render {
        scene.render =
            RenderConfig { width: r.width, height: r.height, spp: r.spp, max_bounces: r.max_bounces, seed: r.seed };
    }

    for (i, m) in file.mesh.iter().enumerate() {
        let what = |k: &str| format!("mesh[{i}].{k}");
        if m.albedo.is_some() && m.mirror.is_some() {
            return Err(SceneError::new(
                path,
                format!("mesh[{i}] ({}): `albedo` and `mirror` exclude each other", m.path),
            ));
        }
        let mesh_path = dir.join(&m.path);
        if !mesh_path.exists() {
            return Err(SceneError::new(path, format!("mesh[{i}]: file not found: {}", mesh_path.display())));
        }
        let materials = scene.add_model_file(&mesh_path).map_err(|e| e.referenced_by(path, &format!("mesh[{i}]")))?;
        // Overrides apply to every triangle of this file: its materials are its own copies.
        let emission = m.emission.map(|e| non_negative(path, &what("emission"), e)).transpose()?;
        let albedo = m.albedo.map(|a| reflectance(path, &what("albedo"), a)).transpose()?;
        let mirror = m.mirror.map(|a| reflectance(path, &what("mirror"), a)).transpose()?;
        // Faces without a material get a default material that must be overridden too.
        for mat in &mut scene.materials[materials] {
            if let Some(e) = emission {
                mat.emission = e;
            }
            if let Some(a) = albedo {
                mat.kind = MaterialKind::Lambert;
                mat.base_color = a;
            }
            if let Some(r) = mirror {
                mat.kind = MaterialKind::Mirror;
                mat.specular = r;
            }
        }
    }

    // After the meshes, which fix the render origin the camera and lights are rebased on.
    if let Some(c) = file.camera {
        let camera = Camera {
            from: position(&scene, path, "camera.from", c.from)?,
            to: position(&scene, path, "camera.to", c.to)?,
            up: finite(path, "camera.up", c.up)?,
            vfov: c.vfov,
        };
        if !(c.vfov > 0.0 && c.vfov < 180.0) {
            return Err(SceneError::new(path, format!("camera.vfov must be in (0, 180) degrees, got {}", c.vfov)));
        }
        if camera.basis().is_none() {
            return Err(SceneError::new(path, "camera: `from` equals `to`, or `up` is parallel to the view direction"));
        }
        scene.camera = Some(camera);
    }
    for (i, l) in file.light.into_iter().enumerate() {
        let what = |k: &str| format!("light[{i}].{k}");
        match l {
            LightSection::Point { position: p, intensity } => scene.point_lights.push(PointLight {
                position: position(&scene, path, &what("position"), p)?,
                intensity: non_negative(path, &what("intensity"), intensity)?,
            }),
            LightSection::Spot { position: p, direction, intensity, inner_angle, outer_angle } => {
                let direction = finite(path, &what("direction"), direction)?
                    .try_normalize()
                    .ok_or_else(|| SceneError::new(path, format!("{} is zero", what("direction"))))?;
                if !(0.0 <= inner_angle && inner_angle < outer_angle && outer_angle <= 90.0) {
                    return Err(SceneError::new(
                        path,
                        format!("light[{i}]: need 0 <= inner_angle < outer_angle <= 90 degrees"),
                    ));
                }
                scene.spot_lights.push(SpotLight {
                    position: position(&scene, path, &what("position"), p)?,
                    direction,
                    intensity: non_negative(path, &what("intensity"), intensity)?,
                    inner_cone_angle: inner_angle.to_radians(),
                    outer_cone_angle: outer_angle.to_radians(),
                })
            }
            LightSection::Directional { direction, irradiance } => scene.directional_lights.push(DirectionalLight {
                direction: finite(path, &what("direction"), direction)?
                    .try_normalize()
                    .ok_or_else(|| SceneError::new(path, format!("{} is zero", what("direction"))))?,
                irradiance: non_negative(path, &what("irradiance"), irradiance)?,
            }),
        }
    }

    if let Some(env) = file.environment {
        if !(env.scale.is_finite() && env.scale > 0.0) {
            return Err(SceneError::new(path, format!("environment.scale must be finite and > 0, got {}", env.scale)));
        }
        scene.environment = match (env.path, env.color) {
            (Some(_), Some(_)) => {
                return Err(SceneError::new(path, "environment: `path` and `color` exclude each other"))
            }
            (None, None) => return Err(SceneError::new(path, "environment: needs `path` (lat-long EXR) or `color`")),
            (None, Some(c)) => {
                let radiance = non_negative(path, "environment.color", c)? * env.scale;
                if !radiance.is_finite() {
                    return Err(SceneError::new(
                        path,
                        format!("environment.color × scale overflows f32: {c:?} × {}", env.scale),
                    ));
                }
                Environment::Color(radiance)
            }
            (Some(p), None) => {
                let map = super::load_environment_exr(&dir.join(p), &mut scene.stats.warnings)
                    .map_err(|e| e.referenced_by(path, "environment.path"))?;
                let brightest = map.texels.iter().fold(0.0f32, |m, t| m.max(t.max_element()));
                if !(brightest * env.scale).is_finite() {
                    return Err(SceneError::new(
                        path,
                        format!("environment: the brightest texel ({brightest}) × scale {} overflows f32", env.scale),
                    ));
                }
                Environment::Map { map, scale: env.scale }
            }
        };
    }
    Ok(scene)
}
