//! A scene uploaded to the device: mesh buffers, one BLAS per mesh, the TLAS, materials and
//! environment texels. Built once per scene; settings changes never rebuild it.
use crate::gpu_types::{GpuInstance, GpuLight, GpuMaterial};
use crate::lights::{EnvironmentDistribution, LightList};
use crate::scene::{Environment, Scene};
use crate::vk::{
    build_blases, build_tlas, AccelerationStructure, BlasGeometry, Buffer, BufferUsage, Device, TlasInstance, VkError,
};
use glam::{Mat4, Vec3};
use std::sync::Arc;

struct MeshBuffers {
    positions: Buffer,
    indices: Buffer,
    normals: Option<Buffer>,
    material_ids: Buffer,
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
    _light_ids: Vec<Option<Buffer>>,
}

fn row_major_3x4(m: &Mat4) -> [f32; 12] {
    let r = |i: usize| [m.x_axis[i], m.y_axis[i], m.z_axis[i], m.w_axis[i]];
    let (a, b, c) = (r(0), r(1), r(2));
    [a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3], c[0], c[1], c[2], c[3]]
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
        Ok(GpuScene {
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
                    + m.material_ids.size()
            })
            .sum::<u64>()
            + self._light_ids.iter().flatten().map(|b| b.size()).sum::<u64>();
        SceneMemory {
            blas_bytes: self._blases.iter().map(|b| b.size_bytes()).sum(),
            tlas_bytes: self.tlas.size_bytes() + self.instances.size(),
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
    /// Vertex, index, normal, material-id and light-id buffers.
    pub geometry_bytes: u64,
    /// The light list and its alias table.
    pub light_bytes: u64,
}
