//! Bottom- and top-level acceleration structures.
use super::{Buffer, Device, VkError};
use ash::vk;
use gpu_allocator::MemoryLocation;
use std::sync::Arc;

/// An acceleration structure and the buffer holding it; freed on drop.
pub struct AccelerationStructure {
    device: Arc<Device>,
    pub(crate) raw: vk::AccelerationStructureKHR,
    _storage: Buffer,
    address: u64,
}

impl AccelerationStructure {
    pub fn device_address(&self) -> u64 {
        self.address
    }

    /// Bytes of device memory the structure occupies.
    pub fn size_bytes(&self) -> u64 {
        self._storage.size()
    }
}

impl Drop for AccelerationStructure {
    fn drop(&mut self) {
        // SAFETY: builds and traces using it were waited for; the storage buffer is freed
        // after the handle (field order).
        unsafe { self.device.accel.destroy_acceleration_structure(self.raw, None) };
    }
}

/// One triangle mesh for a BLAS: tightly packed `vec3` positions and `uvec3` indices, both
/// created with `ACCELERATION_STRUCTURE_BUILD_INPUT_READ_ONLY_KHR` usage.
pub struct BlasGeometry<'a> {
    pub positions: &'a Buffer,
    pub vertex_count: u32,
    pub indices: &'a Buffer,
    pub triangle_count: u32,
    /// False for geometry with alpha-masked materials: its hits go through the any-hit
    /// shader (or the ray-query loop's test).
    pub opaque: bool,
}

/// One instance in the TLAS.
pub struct TlasInstance<'a> {
    pub blas: &'a AccelerationStructure,
    /// Row-major 3×4 object-to-world matrix.
    pub transform: [f32; 12],
    /// `gl_InstanceCustomIndexEXT` (24 bits).
    pub custom_index: u32,
    /// Single-sided: rays with `gl_RayFlagsCullBackFacingTrianglesEXT` pass its back faces
    /// (the counter-clockwise side in object space is the front, as glTF defines it, under
    /// mirroring transforms too: Vulkan decides facing in object space). Otherwise culling
    /// is disabled for it.
    pub cull_back_faces: bool,
}

fn create(
    device: &Arc<Device>,
    ty: vk::AccelerationStructureTypeKHR,
    size: u64,
    name: &str,
) -> Result<AccelerationStructure, VkError> {
    let storage = Buffer::new(
        device,
        size,
        vk::BufferUsageFlags::ACCELERATION_STRUCTURE_STORAGE_KHR,
        MemoryLocation::GpuOnly,
        name,
    )?;
    let info = vk::AccelerationStructureCreateInfoKHR::default().buffer(storage.raw).size(size).ty(ty);
    // SAFETY: the storage buffer has AS storage usage and at least `size` bytes.
    let raw = unsafe { device.accel.create_acceleration_structure(&info, None) }?;
    // SAFETY: `raw` is a live AS of this device.
    let address = unsafe {
        device.accel.get_acceleration_structure_device_address(
            &vk::AccelerationStructureDeviceAddressInfoKHR::default().acceleration_structure(raw),
        )
    };
    Ok(AccelerationStructure { device: device.clone(), raw, _storage: storage, address })
}

fn scratch(device: &Arc<Device>, size: u64) -> Result<Buffer, VkError> {
    let align = device.info.min_scratch_offset_alignment.max(1) as u64;
    Buffer::with_alignment(
        device,
        size,
        vk::BufferUsageFlags::STORAGE_BUFFER,
        MemoryLocation::GpuOnly,
        "AS scratch",
        align,
    )
}

fn triangle_geometry(g: &BlasGeometry) -> vk::AccelerationStructureGeometryKHR<'static> {
    let triangles = vk::AccelerationStructureGeometryTrianglesDataKHR::default()
        .vertex_format(vk::Format::R32G32B32_SFLOAT)
        .vertex_data(vk::DeviceOrHostAddressConstKHR { device_address: g.positions.address() })
        .vertex_stride(12)
        .max_vertex(g.vertex_count.saturating_sub(1))
        .index_type(vk::IndexType::UINT32)
        .index_data(vk::DeviceOrHostAddressConstKHR { device_address: g.indices.address() });
    vk::AccelerationStructureGeometryKHR::default()
        .geometry_type(vk::GeometryTypeKHR::TRIANGLES)
        .geometry(vk::AccelerationStructureGeometryDataKHR { triangles })
        .flags(if g.opaque { vk::GeometryFlagsKHR::OPAQUE } else { vk::GeometryFlagsKHR::empty() })
}

/// Builds one BLAS per geometry, all in one submission (fast trace), then compacts them:
/// each is copied into a structure of its compacted size (queried after the build), and the
/// build-sized originals are freed.
pub fn build_blases(device: &Arc<Device>, geometries: &[BlasGeometry]) -> Result<Vec<AccelerationStructure>, VkError> {
    let built = build_blases_uncompacted(device, geometries)?;
    compact(device, built)
}

/// Copies each structure into one of its compacted size (`ALLOW_COMPACTION` builds).
fn compact(device: &Arc<Device>, built: Vec<AccelerationStructure>) -> Result<Vec<AccelerationStructure>, VkError> {
    if built.is_empty() {
        return Ok(built);
    }
    let count = built.len() as u32;
    let info = vk::QueryPoolCreateInfo::default()
        .query_type(vk::QueryType::ACCELERATION_STRUCTURE_COMPACTED_SIZE_KHR)
        .query_count(count);
    // SAFETY: valid create info on a live device; destroyed below on every path.
    let pool = unsafe { device.raw.create_query_pool(&info, None) }?;
    let result = (|| {
        let handles: Vec<vk::AccelerationStructureKHR> = built.iter().map(|a| a.raw).collect();
        device.submit_and_wait(|rec| {
            // SAFETY: the pool has `count` queries, reset before they are written; every
            // structure was built with ALLOW_COMPACTION by a submission that completed.
            unsafe {
                rec.device.raw.cmd_reset_query_pool(rec.cmd, pool, 0, count);
                rec.device.accel.cmd_write_acceleration_structures_properties(
                    rec.cmd,
                    &handles,
                    vk::QueryType::ACCELERATION_STRUCTURE_COMPACTED_SIZE_KHR,
                    pool,
                    0,
                );
            }
        })?;
        let mut sizes = vec![0u64; built.len()];
        // SAFETY: the queries were written by the submission above, which completed; the
        // output holds `count` u64 values.
        unsafe {
            device.raw.get_query_pool_results(
                pool,
                0,
                &mut sizes,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )
        }?;
        let mut compacted = Vec::with_capacity(built.len());
        for (a, &size) in built.iter().zip(&sizes) {
            // A driver that reports no size (0) keeps the original.
            let size = if size == 0 { a.size_bytes() } else { size };
            compacted.push(create(device, vk::AccelerationStructureTypeKHR::BOTTOM_LEVEL, size, "BLAS (compacted)")?);
        }
        device.submit_and_wait(|rec| {
            for (src, dst) in built.iter().zip(&compacted) {
                let copy = vk::CopyAccelerationStructureInfoKHR::default()
                    .src(src.raw)
                    .dst(dst.raw)
                    .mode(vk::CopyAccelerationStructureModeKHR::COMPACT);
                // SAFETY: both structures are alive until the submission completes; `dst` has
                // at least the compacted size the device reported for `src`.
                unsafe { rec.device.accel.cmd_copy_acceleration_structure(rec.cmd, &copy) };
            }
            rec.barrier_all();
        })?;
        Ok(compacted)
    })();
    // SAFETY: the submissions using the pool completed.
    unsafe { device.raw.destroy_query_pool(pool, None) };
    result
}

/// The BLASes as built, before compaction (for measuring what compaction saves).
pub fn build_blases_uncompacted(
    device: &Arc<Device>,
    geometries: &[BlasGeometry],
) -> Result<Vec<AccelerationStructure>, VkError> {
    let geoms: Vec<[vk::AccelerationStructureGeometryKHR; 1]> =
        geometries.iter().map(|g| [triangle_geometry(g)]).collect();
    let mut structures = Vec::new();
    let mut scratches = Vec::new();
    let mut infos = Vec::new();
    for (g, geom) in geometries.iter().zip(&geoms) {
        let info = vk::AccelerationStructureBuildGeometryInfoKHR::default()
            .ty(vk::AccelerationStructureTypeKHR::BOTTOM_LEVEL)
            .flags(
                vk::BuildAccelerationStructureFlagsKHR::PREFER_FAST_TRACE
                    | vk::BuildAccelerationStructureFlagsKHR::ALLOW_COMPACTION,
            )
            .mode(vk::BuildAccelerationStructureModeKHR::BUILD)
            .geometries(geom);
        let mut sizes = vk::AccelerationStructureBuildSizesInfoKHR::default();
        // SAFETY: `info` describes valid geometry; `sizes` is an output.
        unsafe {
            device.accel.get_acceleration_structure_build_sizes(
                vk::AccelerationStructureBuildTypeKHR::DEVICE,
                &info,
                &[g.triangle_count],
                &mut sizes,
            )
        };
        let blas =
            create(device, vk::AccelerationStructureTypeKHR::BOTTOM_LEVEL, sizes.acceleration_structure_size, "BLAS")?;
        let scratch = scratch(device, sizes.build_scratch_size)?;
        infos.push(
            info.dst_acceleration_structure(blas.raw)
                .scratch_data(vk::DeviceOrHostAddressKHR { device_address: scratch.address() }),
        );
        structures.push(blas);
        scratches.push(scratch);
    }
    let ranges: Vec<[vk::AccelerationStructureBuildRangeInfoKHR; 1]> = geometries
        .iter()
        .map(|g| [vk::AccelerationStructureBuildRangeInfoKHR::default().primitive_count(g.triangle_count)])
        .collect();
    let range_refs: Vec<&[vk::AccelerationStructureBuildRangeInfoKHR]> = ranges.iter().map(|r| &r[..]).collect();
    if !infos.is_empty() {
        device.submit_and_wait(|rec| {
            // SAFETY: every input buffer, scratch buffer and destination AS is alive until
            // the submission completes; each build has its own scratch memory.
            unsafe { device.accel.cmd_build_acceleration_structures(rec.cmd, &infos, &range_refs) };
            rec.barrier_all();
        })?;
    }
    drop(scratches);
    Ok(structures)
}

/// Builds the TLAS over `instances` (two-sided ones never culled, single-sided ones culled by
/// rays that ask for it).
pub fn build_tlas(device: &Arc<Device>, instances: &[TlasInstance]) -> Result<AccelerationStructure, VkError> {
    let raw_instances: Vec<vk::AccelerationStructureInstanceKHR> = instances
        .iter()
        .map(|i| vk::AccelerationStructureInstanceKHR {
            transform: vk::TransformMatrixKHR { matrix: i.transform },
            instance_custom_index_and_mask: vk::Packed24_8::new(i.custom_index, 0xFF),
            instance_shader_binding_table_record_offset_and_flags: vk::Packed24_8::new(
                0,
                if i.cull_back_faces {
                    0
                } else {
                    vk::GeometryInstanceFlagsKHR::TRIANGLE_FACING_CULL_DISABLE.as_raw() as u8
                },
            ),
            acceleration_structure_reference: vk::AccelerationStructureReferenceKHR {
                device_handle: i.blas.device_address(),
            },
        })
        .collect();
    // SAFETY: AccelerationStructureInstanceKHR is a plain #[repr(C)] struct of 64 bytes
    // without padding (the union member is a u64); reading it as bytes is sound.
    let bytes: &[u8] = unsafe {
        std::slice::from_raw_parts(raw_instances.as_ptr() as *const u8, std::mem::size_of_val(raw_instances.as_slice()))
    };
    let instance_buffer = Buffer::from_slice(
        device,
        bytes,
        vk::BufferUsageFlags::ACCELERATION_STRUCTURE_BUILD_INPUT_READ_ONLY_KHR,
        "TLAS instances",
    )?;
    let geom = [vk::AccelerationStructureGeometryKHR::default()
        .geometry_type(vk::GeometryTypeKHR::INSTANCES)
        .geometry(vk::AccelerationStructureGeometryDataKHR {
            instances: vk::AccelerationStructureGeometryInstancesDataKHR::default()
                .array_of_pointers(false)
                .data(vk::DeviceOrHostAddressConstKHR { device_address: instance_buffer.address() }),
        })];
    let info = vk::AccelerationStructureBuildGeometryInfoKHR::default()
        .ty(vk::AccelerationStructureTypeKHR::TOP_LEVEL)
        .flags(vk::BuildAccelerationStructureFlagsKHR::PREFER_FAST_TRACE)
        .mode(vk::BuildAccelerationStructureModeKHR::BUILD)
        .geometries(&geom);
    let count = instances.len() as u32;
    let mut sizes = vk::AccelerationStructureBuildSizesInfoKHR::default();
    // SAFETY: valid build info; `sizes` is an output.
    unsafe {
        device.accel.get_acceleration_structure_build_sizes(
            vk::AccelerationStructureBuildTypeKHR::DEVICE,
            &info,
            &[count],
            &mut sizes,
        )
    };
    let tlas = create(device, vk::AccelerationStructureTypeKHR::TOP_LEVEL, sizes.acceleration_structure_size, "TLAS")?;
    let scratch = scratch(device, sizes.build_scratch_size)?;
    let info = info
        .dst_acceleration_structure(tlas.raw)
        .scratch_data(vk::DeviceOrHostAddressKHR { device_address: scratch.address() });
    let range = [vk::AccelerationStructureBuildRangeInfoKHR::default().primitive_count(count)];
    device.submit_and_wait(|rec| {
        // SAFETY: instance buffer, scratch and destination are alive until completion; the
        // referenced BLASes are borrowed by `instances` for this call and outlive it.
        unsafe { device.accel.cmd_build_acceleration_structures(rec.cmd, &[info], &[&range]) };
        rec.barrier_all();
    })?;
    Ok(tlas)
}
