//! Materials as the scene describes them, and their BSDFs (CPU twins of `shaders/lib/bsdf.glsl`).
#![forbid(unsafe_code)]

pub mod bsdf;

use crate::gpu_types::{GpuMaterial, MATERIAL_LAMBERT, MATERIAL_METAL_ROUGH, MATERIAL_MIRROR};
use glam::Vec3;

/// The smallest GGX α used: below it the NDF's peak no longer fits comfortably in f32
/// (D(h = n) = 1/(π α²)); a rougher-than-asked highlight by < 1e-3 is invisible.
pub const MIN_GGX_ALPHA: f32 = 1e-3;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MaterialKind {
    /// Diffuse with albedo `base_color`.
    Lambert,
    /// Perfect specular reflection with reflectance `specular` (OBJ `illum` 3 or 5).
    Mirror,
    /// glTF metallic-roughness: GGX specular (α = roughness²) with Schlick Fresnel over a
    /// Lambert base, mixed by `metallic` (glTF 2.0 spec, Appendix B).
    MetalRough,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    pub name: String,
    pub kind: MaterialKind,
    pub base_color: Vec3,
    /// Emitted radiance on the front side (W·sr⁻¹·m⁻²).
    pub emission: Vec3,
    pub specular: Vec3,
    pub roughness: f32,
    pub metallic: f32,
}

impl Material {
    pub fn lambert(name: impl Into<String>, albedo: Vec3) -> Self {
        Material {
            name: name.into(),
            kind: MaterialKind::Lambert,
            base_color: albedo,
            emission: Vec3::ZERO,
            specular: Vec3::ZERO,
            roughness: 1.0,
            metallic: 0.0,
        }
    }

    pub fn mirror(name: impl Into<String>, reflectance: Vec3) -> Self {
        Material {
            kind: MaterialKind::Mirror,
            specular: reflectance,
            base_color: Vec3::ZERO,
            ..Material::lambert(name, Vec3::ZERO)
        }
    }

    pub fn is_emissive(&self) -> bool {
        self.emission.max_element() > 0.0
    }

    /// GGX α = roughness², clamped to [`MIN_GGX_ALPHA`].
    pub fn alpha(&self) -> f32 {
        (self.roughness * self.roughness).clamp(MIN_GGX_ALPHA, 1.0)
    }

    pub fn bsdf(&self) -> bsdf::Bsdf {
        match self.kind {
            MaterialKind::Lambert => bsdf::Bsdf::Lambert { albedo: self.base_color },
            MaterialKind::Mirror => bsdf::Bsdf::Mirror { reflectance: self.specular },
            MaterialKind::MetalRough => {
                bsdf::Bsdf::MetalRough { base_color: self.base_color, metallic: self.metallic, alpha: self.alpha() }
            }
        }
    }

    pub fn to_gpu(&self) -> GpuMaterial {
        GpuMaterial {
            base_color: self.base_color.to_array(),
            kind: match self.kind {
                MaterialKind::Lambert => MATERIAL_LAMBERT,
                MaterialKind::Mirror => MATERIAL_MIRROR,
                MaterialKind::MetalRough => MATERIAL_METAL_ROUGH,
            },
            emission: self.emission.to_array(),
            alpha: self.alpha(),
            specular: self.specular.to_array(),
            metallic: self.metallic,
        }
    }
}
