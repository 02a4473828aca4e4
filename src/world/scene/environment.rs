//! Lat-long environment maps (conventions in docs/scenes.md): row 0 is +Y,
//! u = fract(atan2(d.x, −d.z) / 2π), v = acos(d.y) / π, piecewise constant per texel.
use super::SceneError;
use glam::Vec3;
use std::f32::consts::PI;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, PartialEq)]
pub struct EnvironmentMap {
    pub path: PathBuf,
    pub width: u32,
    pub height: u32,
    /// Row-major linear RGB radiance, row 0 = +Y.
    pub texels: Vec<Vec3>,
}

impl EnvironmentMap {
    /// (u, v) ∈ [0,1)² of a unit direction. Twin of `env_direction_to_uv` in the shaders.
    pub fn direction_to_uv(d: Vec3) -> (f32, f32) {
        let u = (d.x.atan2(-d.z) / (2.0 * PI)).rem_euclid(1.0);
        let v = d.y.clamp(-1.0, 1.0).acos() / PI;
        (u, v)
    }

    /// The texel that covers direction `d`.
    pub fn lookup(&self, d: Vec3) -> Vec3 {
        let (u, v) = Self::direction_to_uv(d);
        let i = ((u * self.width as f32) as u32).min(self.width - 1);
        let j = ((v * self.height as f32) as u32).min(self.height - 1);
        self.texels[(j * self.width + i) as usize]
    }
}

/// Loads the first RGB(A) layer of an EXR. Non-finite texels are an error (naming the texel);
/// negative ones (filter ringing in some HDRIs) are clamped to 0 with a warning.
pub fn load_environment_exr(path: &Path, warnings: &mut Vec<String>) -> Result<EnvironmentMap, SceneError> {
    if !path.exists() {
        return Err(SceneError::new(path, "environment map not found"));
    }
    let (width, height, texels) = super::input::read_rgb_exr(path, "environment map (EXR)")?;
    let mut texels: Vec<Vec3> = texels.into_iter().map(Vec3::from_array).collect();
    let (width, height) = (width as u32, height as u32);
    if width == 0 || height == 0 {
        return Err(SceneError::new(path, "environment map is empty"));
    }
    if let Some(k) = texels.iter().position(|t| !t.is_finite()) {
        return Err(SceneError::new(
            path,
            format!("texel ({}, {}) is not finite: {:?}", k as u32 % width, k as u32 / width, texels[k]),
        ));
    }
    let negative = texels.iter().filter(|t| t.min_element() < 0.0).count();
    if negative > 0 {
        warnings.push(format!("{}: {negative} texels with negative values clamped to 0", path.display()));
        texels.iter_mut().for_each(|t| *t = t.max(Vec3::ZERO));
    }
    Ok(EnvironmentMap { path: path.to_path_buf(), width, height, texels })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uv_convention() {
        let close = |a: (f32, f32), b: (f32, f32)| (a.0 - b.0).abs() < 1e-6 && (a.1 - b.1).abs() < 1e-6;
        assert!(close(EnvironmentMap::direction_to_uv(-Vec3::Z), (0.0, 0.5)));
        assert!(close(EnvironmentMap::direction_to_uv(Vec3::X), (0.25, 0.5)));
        assert!(close(EnvironmentMap::direction_to_uv(Vec3::Z), (0.5, 0.5)));
        assert!(close(EnvironmentMap::direction_to_uv(-Vec3::X), (0.75, 0.5)));
        assert!(EnvironmentMap::direction_to_uv(Vec3::Y).1.abs() < 1e-6);
        assert!((EnvironmentMap::direction_to_uv(-Vec3::Y).1 - 1.0).abs() < 1e-6);
    }
}
