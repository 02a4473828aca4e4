//! Descriptor layouts and sets, and ray-tracing pipelines with their shader binding tables.
use super::{AccelerationStructure, Buffer, Device, SampledImage, Sampler, VkError};
use crate::gpu_types::BindingKind;
use ash::vk;
use gpu_allocator::MemoryLocation;
use std::sync::Arc;

/// The descriptor-set layout and pipeline layout every shader variant shares.
pub struct DescriptorLayout {
    pub(crate) device: Arc<Device>,
    pub(crate) set_layout: vk::DescriptorSetLayout,
    pub(crate) pipeline_layout: vk::PipelineLayout,
    pub(crate) push_constant_size: u32,
    pub(crate) stages: vk::ShaderStageFlags,
    bindings: Vec<(u32, BindingKind)>,
    /// Length of the `BindingKind::Textures` array (at least 1).
    texture_count: u32,
}

fn descriptor_type(kind: BindingKind) -> vk::DescriptorType {
    match kind {
        BindingKind::AccelerationStructure => vk::DescriptorType::ACCELERATION_STRUCTURE_KHR,
        BindingKind::StorageBuffer => vk::DescriptorType::STORAGE_BUFFER,
        BindingKind::Textures => vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
    }
}

/// Which pipeline kind a [`DescriptorLayout`] serves (its bindings and push constants are
/// visible to every stage of that kind).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PipelineKind {
    /// raygen, miss, closest hit
    RayTracing,
    /// vertex + fragment
    Graphics,
    Compute,
}

impl PipelineKind {
    fn stages(self) -> vk::ShaderStageFlags {
        match self {
            // Compute too: the bench's ray-query kernels share the renderer's set.
            PipelineKind::RayTracing => {
                vk::ShaderStageFlags::RAYGEN_KHR
                    | vk::ShaderStageFlags::MISS_KHR
                    | vk::ShaderStageFlags::CLOSEST_HIT_KHR
                    | vk::ShaderStageFlags::ANY_HIT_KHR
                    | vk::ShaderStageFlags::COMPUTE
            }
            PipelineKind::Graphics => vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT,
            PipelineKind::Compute => vk::ShaderStageFlags::COMPUTE,
        }
    }
}

impl DescriptorLayout {
    /// One set (set 0) with `bindings`, visible to all ray-tracing stages, and a push-constant
    /// block of `push_constant_size` bytes.
    pub fn new(
        device: &Arc<Device>,
        bindings: &[(u32, BindingKind)],
        push_constant_size: u32,
    ) -> Result<Arc<DescriptorLayout>, VkError> {
        Self::for_pipeline(device, PipelineKind::RayTracing, bindings, push_constant_size)
    }

    /// As [`DescriptorLayout::new`], with `texture_count` (≥ 1) combined image samplers in
    /// the `BindingKind::Textures` binding, indexed non-uniformly by the shaders.
    pub fn with_textures(
        device: &Arc<Device>,
        bindings: &[(u32, BindingKind)],
        push_constant_size: u32,
        texture_count: u32,
    ) -> Result<Arc<DescriptorLayout>, VkError> {
        Self::create(device, PipelineKind::RayTracing, bindings, push_constant_size, texture_count.max(1))
    }

    /// As [`DescriptorLayout::new`], for pipelines of `kind`.
    pub fn for_pipeline(
        device: &Arc<Device>,
        kind: PipelineKind,
        bindings: &[(u32, BindingKind)],
        push_constant_size: u32,
    ) -> Result<Arc<DescriptorLayout>, VkError> {
        Self::create(device, kind, bindings, push_constant_size, 1)
    }

    fn create(
        device: &Arc<Device>,
        kind: PipelineKind,
        bindings: &[(u32, BindingKind)],
        push_constant_size: u32,
        texture_count: u32,
    ) -> Result<Arc<DescriptorLayout>, VkError> {
        let stages = kind.stages();
        let count = |kind: BindingKind| if kind == BindingKind::Textures { texture_count } else { 1 };
        let vk_bindings: Vec<vk::DescriptorSetLayoutBinding> = bindings
            .iter()
            .map(|&(b, kind)| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(b)
                    .descriptor_type(descriptor_type(kind))
                    .descriptor_count(count(kind))
                    .stage_flags(stages)
            })
            .collect();
        // SAFETY: valid create infos on a live device; destroyed in Drop.
        unsafe {
            let set_layout = device.raw.create_descriptor_set_layout(
                &vk::DescriptorSetLayoutCreateInfo::default().bindings(&vk_bindings),
                None,
            )?;
            let ranges = [vk::PushConstantRange::default().stage_flags(stages).offset(0).size(push_constant_size)];
            let layouts = [set_layout];
            let mut info = vk::PipelineLayoutCreateInfo::default().set_layouts(&layouts);
            if push_constant_size > 0 {
                info = info.push_constant_ranges(&ranges);
            }
            let pipeline_layout = match device.raw.create_pipeline_layout(&info, None) {
                Ok(l) => l,
                Err(e) => {
                    device.raw.destroy_descriptor_set_layout(set_layout, None);
                    return Err(e.into());
                }
            };
            Ok(Arc::new(DescriptorLayout {
                device: device.clone(),
                set_layout,
                pipeline_layout,
                push_constant_size,
                stages,
                bindings: bindings.to_vec(),
                texture_count,
            }))
        }
    }
}

impl Drop for DescriptorLayout {
    fn drop(&mut self) {
        // SAFETY: pipelines and sets using the layouts hold an Arc to this, so none is alive.
        unsafe {
            self.device.raw.destroy_pipeline_layout(self.pipeline_layout, None);
            self.device.raw.destroy_descriptor_set_layout(self.set_layout, None);
        }
    }
}

/// One descriptor set of a [`DescriptorLayout`], with its own pool.
pub struct DescriptorSet {
    device: Arc<Device>,
    pool: vk::DescriptorPool,
    pub(crate) raw: vk::DescriptorSet,
    layout: Arc<DescriptorLayout>,
}

impl DescriptorSet {
    pub fn new(layout: &Arc<DescriptorLayout>) -> Result<DescriptorSet, VkError> {
        let device = &layout.device;
        let mut sizes: Vec<vk::DescriptorPoolSize> = Vec::new();
        for &(_, kind) in &layout.bindings {
            let ty = descriptor_type(kind);
            let n = if kind == BindingKind::Textures { layout.texture_count } else { 1 };
            match sizes.iter_mut().find(|s| s.ty == ty) {
                Some(s) => s.descriptor_count += n,
                None => sizes.push(vk::DescriptorPoolSize { ty, descriptor_count: n }),
            }
        }
        // SAFETY: valid create/allocate infos; the pool outlives the set (both freed in Drop).
        unsafe {
            let pool = device.raw.create_descriptor_pool(
                &vk::DescriptorPoolCreateInfo::default().max_sets(1).pool_sizes(&sizes),
                None,
            )?;
            let layouts = [layout.set_layout];
            let raw = match device.raw.allocate_descriptor_sets(
                &vk::DescriptorSetAllocateInfo::default().descriptor_pool(pool).set_layouts(&layouts),
            ) {
                Ok(s) => s[0],
                Err(e) => {
                    device.raw.destroy_descriptor_pool(pool, None);
                    return Err(e.into());
                }
            };
            Ok(DescriptorSet { device: device.clone(), pool, raw, layout: layout.clone() })
        }
    }

    fn check(&self, binding: u32, kind: BindingKind) -> Result<(), VkError> {
        if self.layout.bindings.contains(&(binding, kind)) {
            Ok(())
        } else {
            Err(VkError::Usage(format!("binding {binding} is not a {kind:?} of this layout")))
        }
    }

    /// Points storage-buffer `binding` at all of `buffer`. The caller keeps `buffer` alive as
    /// long as it traces with this set.
    pub fn write_buffer(&mut self, binding: u32, buffer: &Buffer) -> Result<(), VkError> {
        self.check(binding, BindingKind::StorageBuffer)?;
        let info = [vk::DescriptorBufferInfo::default().buffer(buffer.raw).offset(0).range(vk::WHOLE_SIZE)];
        let write = vk::WriteDescriptorSet::default()
            .dst_set(self.raw)
            .dst_binding(binding)
            .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
            .buffer_info(&info);
        // SAFETY: the set is not in use by pending GPU work (submissions wait), the binding
        // exists with this type, and `buffer` is a live storage buffer.
        unsafe { self.device.raw.update_descriptor_sets(&[write], &[]) };
        Ok(())
    }

    /// Fills texture-array `binding` with `textures` (image, sampler), exactly as many as the
    /// layout's texture count. The caller keeps them alive as long as it traces with this set.
    pub fn write_textures(&mut self, binding: u32, textures: &[(&SampledImage, &Sampler)]) -> Result<(), VkError> {
        self.check(binding, BindingKind::Textures)?;
        if textures.len() != self.layout.texture_count as usize {
            return Err(VkError::Usage(format!(
                "{} textures for a layout of {}",
                textures.len(),
                self.layout.texture_count
            )));
        }
        let infos: Vec<vk::DescriptorImageInfo> = textures
            .iter()
            .map(|(image, sampler)| {
                vk::DescriptorImageInfo::default()
                    .image_view(image.view)
                    .sampler(sampler.raw)
                    .image_layout(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)
            })
            .collect();
        let write = vk::WriteDescriptorSet::default()
            .dst_set(self.raw)
            .dst_binding(binding)
            .dst_array_element(0)
            .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
            .image_info(&infos);
        // SAFETY: as in `write_buffer`; every view is of a live image in
        // SHADER_READ_ONLY_OPTIMAL layout, every sampler live, and the count fits the binding.
        unsafe { self.device.raw.update_descriptor_sets(&[write], &[]) };
        Ok(())
    }

    /// Points acceleration-structure `binding` at `tlas`.
    pub fn write_acceleration_structure(&mut self, binding: u32, tlas: &AccelerationStructure) -> Result<(), VkError> {
        self.check(binding, BindingKind::AccelerationStructure)?;
        let handles = [tlas.raw];
        let mut as_info = vk::WriteDescriptorSetAccelerationStructureKHR::default().acceleration_structures(&handles);
        // ash does not derive descriptor_count from the pushed struct: set it by hand.
        let mut write = vk::WriteDescriptorSet::default()
            .dst_set(self.raw)
            .dst_binding(binding)
            .descriptor_type(vk::DescriptorType::ACCELERATION_STRUCTURE_KHR)
            .push_next(&mut as_info);
        write.descriptor_count = 1;
        // SAFETY: as in `write_buffer`; `tlas` is a live top-level AS.
        unsafe { self.device.raw.update_descriptor_sets(&[write], &[]) };
        Ok(())
    }
}

impl Drop for DescriptorSet {
    fn drop(&mut self) {
        // SAFETY: no pending work uses the set; destroying the pool frees it.
        unsafe { self.device.raw.destroy_descriptor_pool(self.pool, None) };
    }
}

/// Shader modules of one pipeline under construction, destroyed when dropped (they are only
/// needed while the pipeline is created).
pub(crate) struct ShaderModules<'a> {
    device: &'a Device,
    modules: Vec<(vk::ShaderModule, vk::ShaderStageFlags)>,
}

impl<'a> ShaderModules<'a> {
    pub(crate) fn new(device: &'a Device, codes: &[(&[u32], vk::ShaderStageFlags)]) -> Result<Self, VkError> {
        let mut out = ShaderModules { device, modules: Vec::new() };
        for &(code, stage) in codes {
            // SAFETY: `code` is SPIR-V produced (and validated) by glslang. On an early return
            // `out` drops and destroys the modules made so far.
            let module =
                unsafe { device.raw.create_shader_module(&vk::ShaderModuleCreateInfo::default().code(code), None) }?;
            out.modules.push((module, stage));
        }
        Ok(out)
    }

    /// One stage create info per module, entry point `main`.
    pub(crate) fn stage_infos(&self) -> Vec<vk::PipelineShaderStageCreateInfo<'static>> {
        self.modules
            .iter()
            .map(|&(module, stage)| {
                vk::PipelineShaderStageCreateInfo::default().stage(stage).module(module).name(c"main")
            })
            .collect()
    }
}

impl Drop for ShaderModules<'_> {
    fn drop(&mut self) {
        for &(m, _) in &self.modules {
            // SAFETY: modules are only referenced while a pipeline is created, which is over.
            unsafe { self.device.raw.destroy_shader_module(m, None) };
        }
    }
}

/// SPIR-V of the stages of one ray-tracing pipeline: one raygen, misses in order (miss index
/// i = `misses[i]`), one hit group with a closest-hit shader.
pub struct RayTracingShaders<'a> {
    pub raygen: &'a [u32],
    pub misses: &'a [&'a [u32]],
    pub closest_hit: &'a [u32],
    /// In the hit group with the closest-hit shader, for non-opaque geometry.
    pub any_hit: Option<&'a [u32]>,
}

/// A ray-tracing pipeline and its shader binding table.
pub struct RayTracingPipeline {
    device: Arc<Device>,
    pub(crate) raw: vk::Pipeline,
    pub(crate) layout: Arc<DescriptorLayout>,
    _sbt: Buffer,
    pub(crate) regions: [vk::StridedDeviceAddressRegionKHR; 4],
}

fn align_up(x: u64, a: u64) -> u64 {
    x.div_ceil(a) * a
}

/// Where the groups go in a shader binding table: raygen region, miss region (`miss_count`
/// records), hit region, each starting at a multiple of the base alignment, records
/// `handle_stride` apart. Computed from the device's properties only (lavapipe: 32/16/32;
/// NVIDIA: 32/32/64), never from constants.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SbtLayout {
    pub handle_size: u64,
    pub handle_stride: u64,
    pub base_alignment: u64,
    pub raygen_size: u64,
    pub miss_size: u64,
    pub hit_size: u64,
}

impl SbtLayout {
    pub fn new(handle_size: u32, handle_alignment: u32, base_alignment: u32, miss_count: u32) -> SbtLayout {
        let handle_size = handle_size as u64;
        let handle_stride = align_up(handle_size, handle_alignment.max(1) as u64);
        let base = base_alignment.max(1) as u64;
        SbtLayout {
            handle_size,
            handle_stride,
            base_alignment: base,
            raygen_size: align_up(handle_stride, base),
            miss_size: align_up(handle_stride * miss_count as u64, base),
            hit_size: align_up(handle_stride, base),
        }
    }

    pub fn total_size(&self) -> u64 {
        self.raygen_size + self.miss_size + self.hit_size
    }
}

impl RayTracingPipeline {
    /// Builds the pipeline (recursion depth 1: shadow and bounce rays are traced from raygen)
    /// and its SBT, laid out from the device's handle size and alignments.
    pub fn new(layout: &Arc<DescriptorLayout>, shaders: &RayTracingShaders) -> Result<RayTracingPipeline, VkError> {
        let device = &layout.device;
        let mut codes: Vec<(&[u32], vk::ShaderStageFlags)> = vec![(shaders.raygen, vk::ShaderStageFlags::RAYGEN_KHR)];
        codes.extend(shaders.misses.iter().map(|m| (*m, vk::ShaderStageFlags::MISS_KHR)));
        codes.push((shaders.closest_hit, vk::ShaderStageFlags::CLOSEST_HIT_KHR));
        if let Some(any_hit) = shaders.any_hit {
            codes.push((any_hit, vk::ShaderStageFlags::ANY_HIT_KHR));
        }

        let modules = ShaderModules::new(device, &codes)?;
        let stages = modules.stage_infos();
        let general = |i: u32| {
            vk::RayTracingShaderGroupCreateInfoKHR::default()
                .ty(vk::RayTracingShaderGroupTypeKHR::GENERAL)
                .general_shader(i)
                .closest_hit_shader(vk::SHADER_UNUSED_KHR)
                .any_hit_shader(vk::SHADER_UNUSED_KHR)
                .intersection_shader(vk::SHADER_UNUSED_KHR)
        };
        let miss_count = shaders.misses.len() as u32;
        let mut groups = vec![general(0)];
        groups.extend((0..miss_count).map(|i| general(1 + i)));
        groups.push(
            vk::RayTracingShaderGroupCreateInfoKHR::default()
                .ty(vk::RayTracingShaderGroupTypeKHR::TRIANGLES_HIT_GROUP)
                .general_shader(vk::SHADER_UNUSED_KHR)
                .closest_hit_shader(1 + miss_count)
                .any_hit_shader(if shaders.any_hit.is_some() { 2 + miss_count } else { vk::SHADER_UNUSED_KHR })
                .intersection_shader(vk::SHADER_UNUSED_KHR),
        );
        let info = vk::RayTracingPipelineCreateInfoKHR::default()
            .stages(&stages)
            .groups(&groups)
            .max_pipeline_ray_recursion_depth(1)
            .layout(layout.pipeline_layout);
        // SAFETY: stages, groups and layout are valid and alive for the call.
        let created = unsafe {
            device.rt.create_ray_tracing_pipelines(
                vk::DeferredOperationKHR::null(),
                vk::PipelineCache::null(),
                &[info],
                None,
            )
        };
        drop(modules);
        let raw = created.map_err(|(_, e)| VkError::from(e))?[0];

        let make_sbt = || -> Result<(Buffer, [vk::StridedDeviceAddressRegionKHR; 4]), VkError> {
            let info = &device.info;
            let layout = SbtLayout::new(
                info.shader_group_handle_size,
                info.shader_group_handle_alignment,
                info.shader_group_base_alignment,
                miss_count,
            );
            let (handle_size, handle_stride, base) = (layout.handle_size, layout.handle_stride, layout.base_alignment);
            let group_count = groups.len() as u32;
            // SAFETY: `raw` is a live pipeline with `group_count` groups.
            let handles = unsafe {
                device.rt.get_ray_tracing_shader_group_handles(
                    raw,
                    0,
                    group_count,
                    (handle_size * group_count as u64) as usize,
                )
            }?;
            let (raygen_size, miss_size, hit_size) = (layout.raygen_size, layout.miss_size, layout.hit_size);
            let mut table = vec![0u8; layout.total_size() as usize];
            let handle = |g: usize| &handles[g * handle_size as usize..(g + 1) * handle_size as usize];
            let mut put = |offset: u64, g: usize| {
                table[offset as usize..(offset + handle_size) as usize].copy_from_slice(handle(g))
            };
            put(0, 0);
            for m in 0..miss_count as u64 {
                put(raygen_size + m * handle_stride, 1 + m as usize);
            }
            put(raygen_size + miss_size, 1 + miss_count as usize);
            let mut sbt = Buffer::with_alignment(
                device,
                table.len() as u64,
                vk::BufferUsageFlags::SHADER_BINDING_TABLE_KHR,
                MemoryLocation::CpuToGpu,
                "shader binding table",
                base,
            )?;
            sbt.write(&table)?;
            let a = sbt.address();
            let region =
                |address, stride, size| vk::StridedDeviceAddressRegionKHR { device_address: address, stride, size };
            let regions = [
                region(a, raygen_size, raygen_size),
                region(a + raygen_size, handle_stride, miss_size),
                region(a + raygen_size + miss_size, handle_stride, hit_size),
                vk::StridedDeviceAddressRegionKHR::default(),
            ];
            Ok((sbt, regions))
        };
        match make_sbt() {
            Ok((sbt, regions)) => {
                Ok(RayTracingPipeline { device: device.clone(), raw, layout: layout.clone(), _sbt: sbt, regions })
            }
            Err(e) => {
                // SAFETY: the pipeline was never used.
                unsafe { device.raw.destroy_pipeline(raw, None) };
                Err(e)
            }
        }
    }
}

impl Drop for RayTracingPipeline {
    fn drop(&mut self) {
        // SAFETY: traces with it were waited for.
        unsafe { self.device.raw.destroy_pipeline(self.raw, None) };
    }
}

#[cfg(test)]
mod tests {
    use super::SbtLayout;

    #[test]
    fn sbt_layouts_of_known_devices() {
        // lavapipe: handle 32, handle alignment 16, base 32.
        let l = SbtLayout::new(32, 16, 32, 2);
        assert_eq!((l.handle_stride, l.raygen_size, l.miss_size, l.hit_size), (32, 32, 64, 32));
        // NVIDIA: handle 32, handle alignment 32, base 64.
        let n = SbtLayout::new(32, 32, 64, 2);
        assert_eq!((n.handle_stride, n.raygen_size, n.miss_size, n.hit_size), (32, 64, 64, 64));
        // AMD-like: handle 32, base 64, three misses.
        let a = SbtLayout::new(32, 32, 64, 3);
        assert_eq!((a.miss_size, a.total_size()), (128, 256));
        // Every region starts at a multiple of the base alignment.
        for s in [l, n, a] {
            assert_eq!(s.raygen_size % s.base_alignment, 0);
            assert_eq!((s.raygen_size + s.miss_size) % s.base_alignment, 0);
        }
    }
}
