//! Materials as the scene describes them, and their BSDFs (CPU twins of `shaders/lib/bsdf.glsl`).
#![forbid(unsafe_code)]

pub mod bsdf;

use crate::gpu_types::{
    GpuMaterial, MATERIAL_DIELECTRIC, MATERIAL_LAMBERT, MATERIAL_METAL_ROUGH, MATERIAL_MIRROR, NO_TEXTURE,
};
pub use crate::scene::texture::{TextureRef, UvTransform};
use glam::Vec3;

/// The smallest GGX α used (declared with the shaders' constants).
pub use crate::gpu_types::MIN_GGX_ALPHA;

/// Index of refraction where a file gives none (glTF's KHR_materials_ior default; OBJ `illum`
/// 7 without `Ni`).
pub const DEFAULT_IOR: f32 = 1.5;

/// The largest absorption coefficient σ of a medium (per world unit; KHR_materials_volume):
/// 1e30, light gone within 1e-30 units. Beyond it σ·distance overflows f32 on the way to
/// exp(−σ·distance); such a value is refused at load (the material and field named).
pub const MAX_ABSORPTION: f64 = 1e30;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MaterialKind {
    /// Diffuse with albedo `base_color`.
    Lambert,
    /// Perfect specular reflection with reflectance `specular` (OBJ `illum` 3 or 5).
    Mirror,
    /// glTF metallic-roughness: GGX specular (α = roughness²) with Schlick Fresnel over a
    /// Lambert base, mixed by `metallic` (glTF 2.0 spec, Appendix B). With
    /// KHR_materials_transmission, the share `transmission` of the dielectric base is a smooth
    /// dielectric of index `ior` (roughness does not blur it: see docs/benchmarks/notebook-2026-12.md "Glass").
    MetalRough,
    /// Smooth dielectric (glass): exact Fresnel reflection tinted by `specular` and refraction
    /// tinted by `transmittance`, index `ior` behind the front face and 1 in front of it (OBJ
    /// `illum` 7 with `Ni`, `Ks`, `Tf`; a glTF material with transmission 1 and metallic 0).
    Dielectric,
}

/// Where a material is solid (glTF alphaMode).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AlphaMode {
    Opaque,
    /// Holes where `base_alpha` × the base-colour texture's alpha is below `cutoff`: rays,
    /// shadow rays included, pass through them (glTF MASK; BLEND is read as MASK at 0.5).
    Mask {
        cutoff: f32,
    },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    pub name: String,
    pub kind: MaterialKind,
    pub base_color: Vec3,
    /// Emitted radiance on the front side (W·sr⁻¹·m⁻²).
    pub emission: Vec3,
    /// Reflectance of the delta lobes: mirror, and the dielectric's reflection tint.
    pub specular: Vec3,
    pub roughness: f32,
    pub metallic: f32,
    /// Dielectric: the transmission tint (OBJ `Tf`).
    pub transmittance: Vec3,
    /// Index of refraction behind the front face (dielectrics and transmissive metal/rough).
    pub ior: f32,
    /// Metal/rough: KHR_materials_transmission's factor (0 = opaque).
    pub transmission: f32,
    /// Absorption coefficient σa (per world unit, per channel) of the medium behind the
    /// front face (KHR_materials_volume: −ln(attenuationColor) / attenuationDistance): a ray
    /// that crossed it to the back face is attenuated by exp(−σa·distance).
    pub absorption: Vec3,
    /// Multiplies `base_color` (glTF baseColorTexture, OBJ `map_Kd`; sRGB) — for glass,
    /// `transmittance`.
    pub base_color_texture: Option<TextureRef>,
    /// glTF metallicRoughnessTexture (linear): G multiplies roughness, B metallic.
    pub metal_rough_texture: Option<TextureRef>,
    /// Tangent-space normal map (glTF normalTexture, OBJ `norm`; linear), scaled in x and y
    /// by `normal_scale`.
    pub normal_texture: Option<TextureRef>,
    pub normal_scale: f32,
    /// Multiplies `emission` (glTF emissiveTexture, OBJ `map_Ke`; sRGB).
    pub emissive_texture: Option<TextureRef>,
    pub alpha_mode: AlphaMode,
    /// glTF baseColorFactor's alpha (what `AlphaMode::Mask` compares, with the texture's).
    pub base_alpha: f32,
    /// False: back faces are invisible (glTF doubleSided false). OBJ materials, glass and
    /// transmissive materials (volume boundaries, which KHR_materials_volume says doubleSided
    /// does not affect) are double-sided.
    pub double_sided: bool,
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
            transmittance: Vec3::ZERO,
            ior: DEFAULT_IOR,
            transmission: 0.0,
            absorption: Vec3::ZERO,
            base_color_texture: None,
            metal_rough_texture: None,
            normal_texture: None,
            normal_scale: 1.0,
            emissive_texture: None,
            alpha_mode: AlphaMode::Opaque,
            base_alpha: 1.0,
            double_sided: true,
        }
    }

    /// A smooth dielectric of index `ior` behind the front face.
    pub fn dielectric(name: impl Into<String>, ior: f32, reflectance: Vec3, transmittance: Vec3) -> Self {
        Material {
            kind: MaterialKind::Dielectric,
            specular: reflectance,
            transmittance,
            ior,
            ..Material::lambert(name, Vec3::ZERO)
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

    /// The BSDF seen from the front side (`from_front`) or the back: they differ only for
    /// transmission, whose relative index is `ior` from the front and 1/`ior` from the back.
    pub fn bsdf(&self, from_front: bool) -> bsdf::Bsdf {
        let eta = if from_front { self.ior } else { 1.0 / self.ior };
        match self.kind {
            MaterialKind::Lambert => bsdf::Bsdf::Lambert { albedo: self.base_color },
            MaterialKind::Mirror => bsdf::Bsdf::Mirror { reflectance: self.specular },
            MaterialKind::MetalRough => bsdf::Bsdf::MetalRough {
                base_color: self.base_color,
                metallic: self.metallic,
                alpha: self.alpha(),
                transmission: self.transmission,
                eta,
            },
            MaterialKind::Dielectric => {
                bsdf::Bsdf::Dielectric { eta, reflectance: self.specular, transmittance: self.transmittance }
            }
        }
    }

    /// True when the material has only delta lobes: NEE is skipped there.
    pub fn is_delta(&self) -> bool {
        self.bsdf(true).is_delta()
    }

    pub fn to_gpu(&self) -> GpuMaterial {
        let slot = |t: &Option<TextureRef>| match t {
            Some(r) => (r.texture, r.transform.rows()),
            None => (NO_TEXTURE, UvTransform::default().rows()),
        };
        let (base_color_texture, base_color_uv) = slot(&self.base_color_texture);
        let (metal_rough_texture, metal_rough_uv) = slot(&self.metal_rough_texture);
        let (normal_texture, normal_uv) = slot(&self.normal_texture);
        let (emissive_texture, emissive_uv) = slot(&self.emissive_texture);
        GpuMaterial {
            base_color: self.base_color.to_array(),
            kind: match self.kind {
                MaterialKind::Lambert => MATERIAL_LAMBERT,
                MaterialKind::Mirror => MATERIAL_MIRROR,
                MaterialKind::MetalRough => MATERIAL_METAL_ROUGH,
                MaterialKind::Dielectric => MATERIAL_DIELECTRIC,
            },
            emission: self.emission.to_array(),
            alpha: self.alpha(),
            specular: self.specular.to_array(),
            metallic: self.metallic,
            transmittance: self.transmittance.to_array(),
            ior: self.ior,
            transmission: self.transmission,
            absorption: self.absorption.to_array(),
            base_color_texture,
            metal_rough_texture,
            normal_texture,
            emissive_texture,
            base_color_uv_u: base_color_uv[0],
            normal_scale: self.normal_scale,
            base_color_uv_v: base_color_uv[1],
            roughness: self.roughness,
            metal_rough_uv_u: metal_rough_uv[0],
            alpha_cutoff: match self.alpha_mode {
                AlphaMode::Opaque => -1.0,
                AlphaMode::Mask { cutoff } => cutoff,
            },
            metal_rough_uv_v: metal_rough_uv[1],
            base_alpha: self.base_alpha,
            normal_uv_u: normal_uv[0],
            _reserved3: 0,
            normal_uv_v: normal_uv[1],
            _reserved4: 0,
            emissive_uv_u: emissive_uv[0],
            _reserved5: 0,
            emissive_uv_v: emissive_uv[1],
            _reserved6: 0,
        }
    }
}
