//! A scene uploaded to the device: mesh buffers, one BLAS per mesh, the TLAS, the software
//! backend's BVH, materials and environment texels. Built once per scene; settings changes
//! (the backend too) never rebuild it.
use crate::gpu_types::{GpuInstance, GpuInstanceTransform, GpuLight, GpuMaterial};
use crate::lights::{EnvironmentDistribution, LightList};
use crate::materials::AlphaMode;
use crate::scene::bvh::TriangleBvh;
use crate::scene::texture::{Encoding, MipLevel, Texture, Wrap};
use crate::scene::{Environment, Scene};
use crate::vk::{
    build_blases, build_tlas, AccelerationStructure, BlasGeometry, Buffer, BufferUsage, Device, ImageLevel,
    SampledImage, Sampler, SamplerInfo, TlasInstance, VkError,
};
use ash::vk::{Format, SamplerAddressMode};
use glam::{Mat4, Vec3};
use std::collections::HashMap;
use std::sync::Arc;

struct MeshBuffers {
    positions: Buffer,
    indices: Buffer,
    normals: Option<Buffer>,
    uvs: Option<Buffer>,
    tangents: Option<Buffer>,
    material_ids: Buffer,
}

/// The scene's textures on the device (a 1×1 white one when it has none: Vulkan needs a
/// descriptor in every array slot): one image per mip chain (texture slots that share one,
/// an image read through several samplers, share its upload), and per slot its image and its
/// sampler.
pub struct GpuTextures {
    pub images: Vec<SampledImage>,
    pub samplers: Vec<Sampler>,
    /// Per texture slot, its index in `images`.
    pub image_of: Vec<usize>,
    /// Per texture slot, its index in `samplers`.
    pub sampler_of: Vec<usize>,
}

impl GpuTextures {
    fn upload(device: &Arc<Device>, textures: &[Texture]) -> Result<GpuTextures, VkError> {
        let white;
        let textures = if textures.is_empty() {
            white = [Texture::from_rgba8("white", 1, 1, vec![[255; 4]], Encoding::Linear, Default::default())];
            &white[..]
        } else {
            textures
        };
        let mut samplers = Vec::new();
        let mut by_info: HashMap<SamplerInfo, usize> = HashMap::new();
        let (mut images, mut image_of, mut sampler_of) = (Vec::new(), Vec::new(), Vec::new());
        // Slots that share a mip chain (one image under several samplers) share its upload.
        let mut by_chain: HashMap<*const MipLevel, usize> = HashMap::new();
        let address = |w: Wrap| match w {
            Wrap::Repeat => SamplerAddressMode::REPEAT,
            Wrap::ClampToEdge => SamplerAddressMode::CLAMP_TO_EDGE,
            Wrap::MirroredRepeat => SamplerAddressMode::MIRRORED_REPEAT,
        };
        for t in textures {
            let chain = t.levels.as_ptr();
            if let Some(&i) = by_chain.get(&chain) {
                image_of.push(i);
            } else {
                // sRGB textures go up decoded to linear half floats: the device then filters in
                // linear light as R8G8B8A8_SRGB would, without its decoder's error (lavapipe's is
                // up to 2 % near black; half floats keep 2^-11 relative everywhere).
                let decoded: Vec<Vec<[u16; 4]>> = match t.encoding {
                    Encoding::Srgb => {
                        t.levels.iter().map(|l| l.texels.iter().map(|&c| srgb_texel_to_half(c)).collect()).collect()
                    }
                    Encoding::Linear => Vec::new(),
                };
                let (format, levels): (Format, Vec<ImageLevel>) = match t.encoding {
                    Encoding::Srgb => (
                        Format::R16G16B16A16_SFLOAT,
                        t.levels
                            .iter()
                            .zip(&decoded)
                            .map(|(l, d)| ImageLevel {
                                width: l.width,
                                height: l.height,
                                texels: bytemuck::cast_slice(d),
                            })
                            .collect(),
                    ),
                    Encoding::Linear => (
                        Format::R8G8B8A8_UNORM,
                        t.levels
                            .iter()
                            .map(|l| ImageLevel {
                                width: l.width,
                                height: l.height,
                                texels: bytemuck::cast_slice(&l.texels),
                            })
                            .collect(),
                    ),
                };
                images.push(SampledImage::upload(device, format, &levels, &t.name)?);
                by_chain.insert(chain, images.len() - 1);
                image_of.push(images.len() - 1);
            }
            let info = SamplerInfo {
                nearest: t.sampler.nearest,
                mip_nearest: t.sampler.mip_nearest,
                level0_only: !t.sampler.mipmapped || t.levels.len() == 1,
                address_u: address(t.sampler.wrap_u),
                address_v: address(t.sampler.wrap_v),
            };
            let k = match by_info.get(&info) {
                Some(&k) => k,
                None => {
                    samplers.push(Sampler::new(device, info)?);
                    by_info.insert(info, samplers.len() - 1);
                    samplers.len() - 1
                }
            };
            sampler_of.push(k);
        }
        Ok(GpuTextures { images, samplers, image_of, sampler_of })
    }

    /// (image, sampler) per texture slot, in order.
    pub fn bindings(&self) -> Vec<(&SampledImage, &Sampler)> {
        self.image_of.iter().zip(&self.sampler_of).map(|(&i, &s)| (&self.images[i], &self.samplers[s])).collect()
    }

    /// Texture slots (descriptors).
    pub fn len(&self) -> u32 {
        self.image_of.len() as u32
    }

    pub fn is_empty(&self) -> bool {
        self.image_of.is_empty()
    }
}

/// Fields drop in order: the TLAS before the BLASes it references, those before their inputs.
pub struct GpuScene {
    pub tlas: AccelerationStructure,
    _blases: Vec<AccelerationStructure>,
    _meshes: Vec<MeshBuffers>,
    pub instances: Buffer,
    pub materials: Buffer,
    pub environment: Buffer,
    pub lights: Buffer,
    pub light_alias: Buffer,
    pub light_tree_nodes: Buffer,
    pub light_tree_trails: Buffer,
    pub environment_cdf: Buffer,
    pub textures: GpuTextures,
    /// The software backend's tree (`scene::bvh`), its triangles and each instance's
    /// transforms (`--backend software`; the hardware backends never read them).
    pub bvh_nodes: Buffer,
    pub bvh_triangles: Buffer,
    pub instance_transforms: Buffer,
    _light_ids: Vec<Option<Buffer>>,
}

fn row_major_3x4(m: &Mat4) -> [f32; 12] {
    let r = |i: usize| [m.x_axis[i], m.y_axis[i], m.z_axis[i], m.w_axis[i]];
    let (a, b, c) = (r(0), r(1), r(2));
    [a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3], c[0], c[1], c[2], c[3]]
}

/// An instance's transform both ways, as mat4x3 columns (what the ray query reports).
fn instance_transform(m: &Mat4) -> GpuInstanceTransform {
    let inverse = m.inverse();
    let column = |m: &Mat4, i: usize| -> [f32; 3] { m.col(i).truncate().into() };
    GpuInstanceTransform {
        object_to_world_0: column(m, 0),
        object_to_world_1: column(m, 1),
        object_to_world_2: column(m, 2),
        object_to_world_3: column(m, 3),
        world_to_object_0: column(&inverse, 0),
        world_to_object_1: column(&inverse, 1),
        world_to_object_2: column(&inverse, 2),
        world_to_object_3: column(&inverse, 3),
    }
}

impl GpuScene {
    pub fn upload(device: &Arc<Device>, scene: &Scene, light_list: &LightList) -> Result<GpuScene, VkError> {
        let geometry_usage =
            BufferUsage::STORAGE_BUFFER | BufferUsage::ACCELERATION_STRUCTURE_BUILD_INPUT_READ_ONLY_KHR;
        let mut meshes = Vec::new();
        for m in &scene.meshes {
            meshes.push(MeshBuffers {
                positions: Buffer::from_slice(device, &m.positions, geometry_usage, &format!("{} positions", m.name))?,
                indices: Buffer::from_slice(device, &m.indices, geometry_usage, &format!("{} indices", m.name))?,
                normals: m
                    .normals
                    .as_ref()
                    .map(|n| Buffer::from_slice(device, n, BufferUsage::STORAGE_BUFFER, &format!("{} normals", m.name)))
                    .transpose()?,
                uvs: m
                    .uvs
                    .as_ref()
                    .map(|t| Buffer::from_slice(device, t, BufferUsage::STORAGE_BUFFER, &format!("{} uvs", m.name)))
                    .transpose()?,
                tangents: m
                    .tangents
                    .as_ref()
                    .map(|t| {
                        Buffer::from_slice(device, t, BufferUsage::STORAGE_BUFFER, &format!("{} tangents", m.name))
                    })
                    .transpose()?,
                material_ids: Buffer::from_slice(
                    device,
                    &m.material_ids,
                    BufferUsage::STORAGE_BUFFER,
                    &format!("{} material ids", m.name),
                )?,
            });
        }
        let geometries: Vec<BlasGeometry> = meshes
            .iter()
            .zip(&scene.meshes)
            .map(|(b, m)| BlasGeometry {
                positions: &b.positions,
                vertex_count: m.positions.len() as u32,
                indices: &b.indices,
                triangle_count: m.indices.len() as u32,
                opaque: !m.material_ids.iter().any(|&k| scene.materials[k as usize].alpha_mode != AlphaMode::Opaque),
            })
            .collect();
        let blases = build_blases(device, &geometries)?;

        let tlas_instances: Vec<TlasInstance> = scene
            .instances
            .iter()
            .enumerate()
            .map(|(i, inst)| TlasInstance {
                blas: &blases[inst.mesh],
                transform: row_major_3x4(&inst.transform),
                custom_index: i as u32,
                cull_back_faces: scene.meshes[inst.mesh].is_single_sided(&scene.materials),
            })
            .collect();
        let tlas = build_tlas(device, &tlas_instances)?;

        let light_ids: Vec<Option<Buffer>> = light_list
            .triangle_light_ids
            .iter()
            .map(|ids| {
                (!ids.is_empty())
                    .then(|| Buffer::from_slice(device, ids, BufferUsage::STORAGE_BUFFER, "light ids"))
                    .transpose()
            })
            .collect::<Result<_, _>>()?;
        let gpu_instances: Vec<GpuInstance> = scene
            .instances
            .iter()
            .zip(&light_ids)
            .map(|(inst, ids)| {
                let b = &meshes[inst.mesh];
                GpuInstance {
                    positions: b.positions.address(),
                    indices: b.indices.address(),
                    normals: b.normals.as_ref().map_or(0, |n| n.address()),
                    material_ids: b.material_ids.address(),
                    light_ids: ids.as_ref().map_or(0, |b| b.address()),
                    uvs: b.uvs.as_ref().map_or(0, |t| t.address()),
                    tangents: b.tangents.as_ref().map_or(0, |t| t.address()),
                    triangle_count: scene.meshes[inst.mesh].indices.len() as u32,
                    _reserved: 0,
                }
            })
            .collect();
        let instances = Buffer::from_slice(device, &gpu_instances, BufferUsage::STORAGE_BUFFER, "instances")?;
        let gpu_materials: Vec<GpuMaterial> = scene.materials.iter().map(|m| m.to_gpu()).collect();
        let materials = Buffer::from_slice(device, &gpu_materials, BufferUsage::STORAGE_BUFFER, "materials")?;
        let texels: Vec<Vec3> = match &scene.environment {
            Environment::Map { map, .. } => map.texels.clone(),
            Environment::Color(_) => vec![Vec3::ZERO],
        };
        let environment = Buffer::from_slice(device, &texels, BufferUsage::STORAGE_BUFFER, "environment texels")?;
        let gpu_lights: Vec<GpuLight> = light_list.lights.iter().map(|l| l.to_gpu()).collect();
        let lights = Buffer::from_slice(device, &gpu_lights, BufferUsage::STORAGE_BUFFER, "lights")?;
        let selection = light_list.selection();
        let light_alias =
            Buffer::from_slice(device, &selection.table, BufferUsage::STORAGE_BUFFER, "light alias table")?;
        let tree = selection.tree.as_ref().expect("LightList::selection builds the tree");
        let light_tree_nodes = Buffer::from_slice(device, &tree.nodes, BufferUsage::STORAGE_BUFFER, "light tree")?;
        let light_tree_trails =
            Buffer::from_slice(device, &tree.trails, BufferUsage::STORAGE_BUFFER, "light tree trails")?;
        // Marginal CDF over rows, then the conditional CDF of each row.
        let env_cdf: Vec<f32> = match &light_list.environment {
            Some(EnvironmentDistribution::Map { marginal_cdf, conditional_cdf, .. }) => {
                marginal_cdf.iter().chain(conditional_cdf).copied().collect()
            }
            _ => vec![0.0, 1.0],
        };
        let environment_cdf = Buffer::from_slice(device, &env_cdf, BufferUsage::STORAGE_BUFFER, "environment CDF")?;
        let textures = GpuTextures::upload(device, &scene.textures)?;
        let bvh = TriangleBvh::build(scene);
        let bvh_nodes = Buffer::from_slice(device, &bvh.nodes, BufferUsage::STORAGE_BUFFER, "software BVH nodes")?;
        let bvh_triangles =
            Buffer::from_slice(device, &bvh.triangles, BufferUsage::STORAGE_BUFFER, "software BVH triangles")?;
        let transforms: Vec<GpuInstanceTransform> =
            scene.instances.iter().map(|i| instance_transform(&i.transform)).collect();
        // A buffer may not be empty: a scene without instances gets one identity.
        let transforms = if transforms.is_empty() { vec![instance_transform(&Mat4::IDENTITY)] } else { transforms };
        let instance_transforms =
            Buffer::from_slice(device, &transforms, BufferUsage::STORAGE_BUFFER, "instance transforms")?;
        Ok(GpuScene {
            bvh_nodes,
            bvh_triangles,
            instance_transforms,
            textures,
            tlas,
            _blases: blases,
            _meshes: meshes,
            instances,
            materials,
            environment,
            lights,
            light_alias,
            light_tree_nodes,
            light_tree_trails,
            environment_cdf,
            _light_ids: light_ids,
        })
    }

    /// What the scene occupies on the device.
    pub fn memory(&self) -> SceneMemory {
        let mesh_bytes: u64 = self
            ._meshes
            .iter()
            .map(|m| {
                m.positions.size()
                    + m.indices.size()
                    + m.normals.as_ref().map_or(0, |n| n.size())
                    + m.uvs.as_ref().map_or(0, |n| n.size())
                    + m.tangents.as_ref().map_or(0, |n| n.size())
                    + m.material_ids.size()
            })
            .sum::<u64>()
            + self._light_ids.iter().flatten().map(|b| b.size()).sum::<u64>();
        SceneMemory {
            blas_bytes: self._blases.iter().map(|b| b.size_bytes()).sum(),
            tlas_bytes: self.tlas.size_bytes() + self.instances.size(),
            software_bvh_bytes: self.bvh_nodes.size() + self.bvh_triangles.size() + self.instance_transforms.size(),
            geometry_bytes: mesh_bytes,
            light_bytes: self.lights.size()
                + self.light_alias.size()
                + self.light_tree_nodes.size()
                + self.light_tree_trails.size(),
        }
    }
}

/// Bytes a scene occupies on the device (`GpuScene::memory`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct SceneMemory {
    pub blas_bytes: u64,
    /// The TLAS and the per-instance records.
    pub tlas_bytes: u64,
    /// The software backend's tree, triangles and instance transforms.
    pub software_bvh_bytes: u64,
    /// Vertex, index, normal, material-id and light-id buffers.
    pub geometry_bytes: u64,
    /// The light list and its alias table.
    pub light_bytes: u64,
}

/// An sRGB texel as linear RGBA half floats (alpha is linear already).
fn srgb_texel_to_half(c: [u8; 4]) -> [u16; 4] {
    use crate::scene::texture::srgb_to_linear;
    let v = |x: u8| x as f32 / 255.0;
    [
        f32_to_f16(srgb_to_linear(v(c[0]))),
        f32_to_f16(srgb_to_linear(v(c[1]))),
        f32_to_f16(srgb_to_linear(v(c[2]))),
        f32_to_f16(v(c[3])),
    ]
}

/// IEEE binary16 of `x` in [0, 1], rounded to nearest even.
fn f32_to_f16(x: f32) -> u16 {
    debug_assert!((0.0..=1.0).contains(&x));
    if x <= 0.0 {
        return 0;
    }
    let bits = x.to_bits();
    let exp = ((bits >> 23) & 0xff) as i32 - 127;
    if exp < -14 {
        // Subnormal: units of 2^-24 (1024 of them is the smallest normal, 0x0400).
        return (x * 16_777_216.0).round() as u16;
    }
    let mut half_exp = (exp + 15) as u32;
    let mant = bits & 0x7f_ffff;
    let mut mant10 = mant >> 13;
    let rest = mant & 0x1fff;
    if rest > 0x1000 || (rest == 0x1000 && mant10 & 1 == 1) {
        mant10 += 1;
        if mant10 == 0x400 {
            mant10 = 0;
            half_exp += 1;
        }
    }
    ((half_exp << 10) | mant10) as u16
}

#[cfg(test)]
mod tests {
    use super::f32_to_f16;

    #[test]
    fn half_floats_round_to_nearest() {
        assert_eq!(f32_to_f16(1.0), 0x3c00);
        assert_eq!(f32_to_f16(0.5), 0x3800);
        assert_eq!(f32_to_f16(2f32.powi(-14)), 0x0400, "smallest normal");
        assert_eq!(f32_to_f16(2f32.powi(-24)), 0x0001, "smallest subnormal");
        // ½ + 2^-12 lies halfway between ½ and ½ + 2^-11: ties to even (½); ½ + 3·2^-12
        // lies halfway between two odd/even neighbours and goes up to the even one.
        assert_eq!(f32_to_f16(0.5 + 2f32.powi(-12)), 0x3800);
        assert_eq!(f32_to_f16(0.5 + 3.0 * 2f32.powi(-12)), 0x3802);
        // Every value decodes back within half an ulp (2^-11 relative).
        for k in 1..=1000 {
            let x = k as f32 / 1000.0;
            let h = f32_to_f16(x);
            let (e, m) = ((h >> 10) as i32, (h & 0x3ff) as f32);
            let back = if e == 0 { m * 2f32.powi(-24) } else { (1.0 + m / 1024.0) * 2f32.powi(e - 15) };
            assert!((back - x).abs() <= x * 2f32.powi(-11) * 1.0001, "{x} → {h:#x} → {back}");
        }
    }
}
