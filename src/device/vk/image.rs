//! Sampled 2D images (textures) with their mip chains and views, and samplers.
use super::{Buffer, Device, VkError};
use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;
use std::sync::Arc;

/// One mip level's tightly packed texels, rows top to bottom.
pub struct ImageLevel<'a> {
    pub width: u32,
    pub height: u32,
    pub texels: &'a [u8],
}

/// A device-local RGBA8 or RGBA16F image in SHADER_READ_ONLY_OPTIMAL layout with a view of all its
/// levels; freed on drop.
pub struct SampledImage {
    device: Arc<Device>,
    raw: vk::Image,
    pub(crate) view: vk::ImageView,
    allocation: Option<Allocation>,
}

impl SampledImage {
    /// Uploads `levels` (level 0 first, each half the size of the one before) as an image of
    /// `format` (R8G8B8A8_UNORM: 4 bytes a texel, R16G16B16A16_SFLOAT: 8) through a staging
    /// buffer.
    pub fn upload(
        device: &Arc<Device>,
        format: vk::Format,
        levels: &[ImageLevel],
        name: &str,
    ) -> Result<SampledImage, VkError> {
        let Some(first) = levels.first() else {
            return Err(VkError::Usage(format!("texture {name}: no levels")));
        };
        let texel_bytes = match format {
            vk::Format::R16G16B16A16_SFLOAT => 8,
            vk::Format::R8G8B8A8_UNORM | vk::Format::R8G8B8A8_SRGB => 4,
            other => return Err(VkError::Usage(format!("texture {name}: format {other:?} is not supported"))),
        };
        for l in levels {
            if l.texels.len() != l.width as usize * l.height as usize * texel_bytes {
                return Err(VkError::Usage(format!("texture {name}: a level's size does not match its texels")));
            }
        }
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(format)
            .extent(vk::Extent3D { width: first.width, height: first.height, depth: 1 })
            .mip_levels(levels.len() as u32)
            .array_layers(1)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: valid create info on a live device; destroyed in Drop.
        let raw = unsafe { device.raw.create_image(&info, None) }?;
        let mut image = SampledImage { device: device.clone(), raw, view: vk::ImageView::null(), allocation: None };
        // SAFETY: `raw` is a live image of this device.
        let requirements = unsafe { device.raw.get_image_memory_requirements(raw) };
        let allocation = device.allocator.lock().expect("allocator lock poisoned").allocate(&AllocationCreateDesc {
            name,
            requirements,
            location: MemoryLocation::GpuOnly,
            linear: false,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        })?;
        // SAFETY: the allocation satisfies `requirements` and is bound once, before any use.
        unsafe { device.raw.bind_image_memory(raw, allocation.memory(), allocation.offset()) }?;
        image.allocation = Some(allocation);

        // All levels in one staging buffer, each at a 16-byte-aligned offset (Vulkan needs a
        // multiple of the texel size, 4).
        let mut offsets = Vec::with_capacity(levels.len());
        let mut bytes: Vec<u8> = Vec::new();
        for l in levels {
            bytes.resize(bytes.len().next_multiple_of(16), 0);
            offsets.push(bytes.len() as u64);
            bytes.extend_from_slice(l.texels);
        }
        let mut staging = Buffer::new(
            device,
            bytes.len() as u64,
            vk::BufferUsageFlags::TRANSFER_SRC,
            MemoryLocation::CpuToGpu,
            name,
        )?;
        staging.write(&bytes)?;
        let range = vk::ImageSubresourceRange::default()
            .aspect_mask(vk::ImageAspectFlags::COLOR)
            .base_mip_level(0)
            .level_count(levels.len() as u32)
            .base_array_layer(0)
            .layer_count(1);
        let regions: Vec<vk::BufferImageCopy> = levels
            .iter()
            .zip(&offsets)
            .enumerate()
            .map(|(k, (l, &offset))| {
                vk::BufferImageCopy::default()
                    .buffer_offset(offset)
                    .image_subresource(
                        vk::ImageSubresourceLayers::default()
                            .aspect_mask(vk::ImageAspectFlags::COLOR)
                            .mip_level(k as u32)
                            .base_array_layer(0)
                            .layer_count(1),
                    )
                    .image_extent(vk::Extent3D { width: l.width, height: l.height, depth: 1 })
            })
            .collect();
        device.submit_and_wait(|rec| {
            let to_transfer = [vk::ImageMemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::empty())
                .dst_access_mask(vk::AccessFlags::TRANSFER_WRITE)
                .old_layout(vk::ImageLayout::UNDEFINED)
                .new_layout(vk::ImageLayout::TRANSFER_DST_OPTIMAL)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .image(raw)
                .subresource_range(range)];
            let to_shader = [vk::ImageMemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::TRANSFER_WRITE)
                .dst_access_mask(vk::AccessFlags::SHADER_READ)
                .old_layout(vk::ImageLayout::TRANSFER_DST_OPTIMAL)
                .new_layout(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .image(raw)
                .subresource_range(range)];
            // SAFETY: the image and staging buffer live through the submission (the closure
            // borrows them and submit_and_wait returns after the GPU finished); the regions
            // lie within both (sizes checked above), and the barriers move the whole image
            // from UNDEFINED to TRANSFER_DST and then to SHADER_READ_ONLY.
            unsafe {
                rec.device.raw.cmd_pipeline_barrier(
                    rec.cmd,
                    vk::PipelineStageFlags::TOP_OF_PIPE,
                    vk::PipelineStageFlags::TRANSFER,
                    vk::DependencyFlags::empty(),
                    &[],
                    &[],
                    &to_transfer,
                );
                rec.device.raw.cmd_copy_buffer_to_image(
                    rec.cmd,
                    staging.raw,
                    raw,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    &regions,
                );
                rec.device.raw.cmd_pipeline_barrier(
                    rec.cmd,
                    vk::PipelineStageFlags::TRANSFER,
                    vk::PipelineStageFlags::ALL_COMMANDS,
                    vk::DependencyFlags::empty(),
                    &[],
                    &[],
                    &to_shader,
                );
            }
        })?;
        let view_info = vk::ImageViewCreateInfo::default()
            .image(raw)
            .view_type(vk::ImageViewType::TYPE_2D)
            .format(format)
            .subresource_range(range);
        // SAFETY: a view of a live image with its own format and subresources; destroyed in
        // Drop before the image.
        image.view = unsafe { device.raw.create_image_view(&view_info, None) }?;
        Ok(image)
    }
}

impl Drop for SampledImage {
    fn drop(&mut self) {
        // SAFETY: every submission waits for completion, so the GPU no longer uses the image;
        // the view goes first, then the image, then its memory.
        unsafe {
            if self.view != vk::ImageView::null() {
                self.device.raw.destroy_image_view(self.view, None);
            }
            self.device.raw.destroy_image(self.raw, None);
        }
        if let Some(a) = self.allocation.take() {
            let _ = self.device.allocator.lock().map(|mut al| al.free(a));
        }
    }
}

/// How a [`Sampler`] filters and wraps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SamplerInfo {
    pub nearest: bool,
    pub mip_nearest: bool,
    /// Only level 0 is ever read (max LOD 0).
    pub level0_only: bool,
    pub address_u: vk::SamplerAddressMode,
    pub address_v: vk::SamplerAddressMode,
}

/// A sampler; freed on drop.
pub struct Sampler {
    device: Arc<Device>,
    pub(crate) raw: vk::Sampler,
}

impl Sampler {
    pub fn new(device: &Arc<Device>, s: SamplerInfo) -> Result<Sampler, VkError> {
        let filter = if s.nearest { vk::Filter::NEAREST } else { vk::Filter::LINEAR };
        let info = vk::SamplerCreateInfo::default()
            .mag_filter(filter)
            // Minification uses the same filter: the LOD picks the level, and within a level
            // a nearest magnification filter means the author wants texels, not blends.
            .min_filter(filter)
            .mipmap_mode(if s.mip_nearest { vk::SamplerMipmapMode::NEAREST } else { vk::SamplerMipmapMode::LINEAR })
            .address_mode_u(s.address_u)
            .address_mode_v(s.address_v)
            .address_mode_w(vk::SamplerAddressMode::REPEAT)
            .min_lod(0.0)
            .max_lod(if s.level0_only { 0.0 } else { vk::LOD_CLAMP_NONE });
        // SAFETY: valid create info on a live device; destroyed in Drop.
        let raw = unsafe { device.raw.create_sampler(&info, None) }?;
        Ok(Sampler { device: device.clone(), raw })
    }
}

impl Drop for Sampler {
    fn drop(&mut self) {
        // SAFETY: no pending work uses the sampler (submissions wait).
        unsafe { self.device.raw.destroy_sampler(self.raw, None) };
    }
}
