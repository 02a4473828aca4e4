//! Presenting to a window: the swapchain (recreated when the window's size changes, skipped
//! while it is zero), one frame in flight, and screenshots of exactly what was presented.
use super::{Buffer, Device, Recorder, VkError};
use ash::vk;
use gpu_allocator::MemoryLocation;
use std::sync::Arc;

/// The pixels of a presented frame, RGBA8 (sRGB-encoded, as the window shows them), row 0 at the top.
#[derive(Debug, Clone, PartialEq)]
pub struct Screenshot {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

/// What a call to [`Presenter::present`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameStatus {
    Presented,
    /// Nothing to draw into: the window has zero size (minimised) or the swapchain was out
    /// of date and is rebuilt on the next call.
    Skipped,
}

struct SwapchainImages {
    raw: vk::SwapchainKHR,
    images: Vec<vk::Image>,
    views: Vec<vk::ImageView>,
    /// One per image: a present waits on the semaphore of its image, which is only signalled
    /// again once that image has been re-acquired (so the previous wait is over).
    render_finished: Vec<vk::Semaphore>,
    extent: vk::Extent2D,
    transfer_src: bool,
}

/// The swapchain of the device's window surface and the per-frame synchronisation.
pub struct Presenter {
    device: Arc<Device>,
    loader: ash::khr::swapchain::Device,
    surface_loader: ash::khr::surface::Instance,
    surface: vk::SurfaceKHR,
    format: vk::SurfaceFormatKHR,
    swapchain: Option<SwapchainImages>,
    wanted: vk::Extent2D,
    stale: bool,
    pool: vk::CommandPool,
    cmd: vk::CommandBuffer,
    image_available: vk::Semaphore,
    in_flight: vk::Fence,
}

/// Colour formats in order of preference: UNORM, so that the display shader and the overlay
/// encode sRGB themselves (egui blends in gamma space); sRGB formats as a fallback.
const FORMATS: [vk::Format; 4] =
    [vk::Format::B8G8R8A8_UNORM, vk::Format::R8G8B8A8_UNORM, vk::Format::B8G8R8A8_SRGB, vk::Format::R8G8B8A8_SRGB];

impl Presenter {
    /// A presenter for the window the device was opened with (`DeviceOptions::window`).
    pub fn new(device: &Arc<Device>, width: u32, height: u32) -> Result<Presenter, VkError> {
        let (surface_loader, surface) = device
            .surface
            .as_ref()
            .map(|(l, s)| (l.clone(), *s))
            .ok_or_else(|| VkError::Usage("the device was not opened for a window".into()))?;
        // SAFETY: the surface and physical device are live (owned by `device`).
        let formats = unsafe { surface_loader.get_physical_device_surface_formats(device.physical, surface) }?;
        let format = FORMATS
            .iter()
            .find_map(|f| formats.iter().find(|s| s.format == *f && s.color_space == vk::ColorSpaceKHR::SRGB_NONLINEAR))
            .or(formats.first())
            .copied()
            .ok_or_else(|| VkError::Usage("the window surface offers no colour format".into()))?;
        let loader = ash::khr::swapchain::Device::new(&device.instance, &device.raw);
        // SAFETY: create infos are valid; every object is destroyed in Drop (a failure part
        // way leaks nothing the device's own Drop would not reclaim: they are only created
        // once, at start-up, and the error ends the program).
        let (pool, cmd, image_available, in_flight) = unsafe {
            let pool = device.raw.create_command_pool(
                &vk::CommandPoolCreateInfo::default()
                    .queue_family_index(device.queue_family)
                    .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER),
                None,
            )?;
            let cmd = device.raw.allocate_command_buffers(
                &vk::CommandBufferAllocateInfo::default()
                    .command_pool(pool)
                    .level(vk::CommandBufferLevel::PRIMARY)
                    .command_buffer_count(1),
            )?[0];
            let image_available = device.raw.create_semaphore(&vk::SemaphoreCreateInfo::default(), None)?;
            let in_flight =
                device.raw.create_fence(&vk::FenceCreateInfo::default().flags(vk::FenceCreateFlags::SIGNALED), None)?;
            (pool, cmd, image_available, in_flight)
        };
        Ok(Presenter {
            device: device.clone(),
            loader,
            surface_loader,
            surface,
            format,
            swapchain: None,
            wanted: vk::Extent2D { width, height },
            stale: true,
            pool,
            cmd,
            image_available,
            in_flight,
        })
    }

    /// The colour format of the swapchain images (what pipelines drawing into them target).
    pub fn format(&self) -> vk::Format {
        self.format.format
    }

    /// Whether the format encodes sRGB in hardware (then shaders write linear values).
    pub fn is_srgb_format(&self) -> bool {
        matches!(self.format.format, vk::Format::B8G8R8A8_SRGB | vk::Format::R8G8B8A8_SRGB)
    }

    /// The window's new size in pixels; the swapchain follows on the next frame.
    pub fn resize(&mut self, width: u32, height: u32) {
        if (width, height) != (self.wanted.width, self.wanted.height) {
            self.wanted = vk::Extent2D { width, height };
            self.stale = true;
        }
    }

    /// Waits until the previous frame's commands are done (its resources may be reused).
    pub fn wait_for_previous_frame(&self) -> Result<(), VkError> {
        // SAFETY: the fence is live; waiting has no other requirement.
        unsafe { self.device.raw.wait_for_fences(&[self.in_flight], true, u64::MAX) }?;
        Ok(())
    }

    fn destroy_swapchain(&mut self) {
        if let Some(old) = self.swapchain.take() {
            // SAFETY: the device is idle (callers wait), so no image, view or semaphore of the
            // old swapchain is in use.
            unsafe {
                for &v in &old.views {
                    self.device.raw.destroy_image_view(v, None);
                }
                for &s in &old.render_finished {
                    self.device.raw.destroy_semaphore(s, None);
                }
                self.loader.destroy_swapchain(old.raw, None);
            }
        }
    }

    /// (Re)creates the swapchain at the wanted size. Returns false when the surface has zero
    /// size (nothing can be presented).
    fn rebuild(&mut self) -> Result<bool, VkError> {
        let d = self.device.clone();
        // SAFETY: queries of a live surface on its physical device.
        let caps = unsafe { self.surface_loader.get_physical_device_surface_capabilities(d.physical, self.surface) }?;
        let extent = if caps.current_extent.width != u32::MAX {
            caps.current_extent
        } else {
            vk::Extent2D {
                width: self.wanted.width.clamp(caps.min_image_extent.width, caps.max_image_extent.width),
                height: self.wanted.height.clamp(caps.min_image_extent.height, caps.max_image_extent.height),
            }
        };
        if extent.width == 0 || extent.height == 0 {
            return Ok(false);
        }
        // SAFETY: as above.
        let modes = unsafe { self.surface_loader.get_physical_device_surface_present_modes(d.physical, self.surface) }?;
        // Mailbox never blocks the render loop on vsync; FIFO is always there.
        let mode = if modes.contains(&vk::PresentModeKHR::MAILBOX) {
            vk::PresentModeKHR::MAILBOX
        } else {
            vk::PresentModeKHR::FIFO
        };
        let transfer_src = caps.supported_usage_flags.contains(vk::ImageUsageFlags::TRANSFER_SRC);
        let mut usage = vk::ImageUsageFlags::COLOR_ATTACHMENT;
        if transfer_src {
            usage |= vk::ImageUsageFlags::TRANSFER_SRC;
        }
        let mut count = caps.min_image_count + 1;
        if caps.max_image_count > 0 {
            count = count.min(caps.max_image_count);
        }
        let alpha = [
            vk::CompositeAlphaFlagsKHR::OPAQUE,
            vk::CompositeAlphaFlagsKHR::INHERIT,
            vk::CompositeAlphaFlagsKHR::PRE_MULTIPLIED,
            vk::CompositeAlphaFlagsKHR::POST_MULTIPLIED,
        ]
        .into_iter()
        .find(|a| caps.supported_composite_alpha.contains(*a))
        .unwrap_or(vk::CompositeAlphaFlagsKHR::OPAQUE);
        // SAFETY: waiting for idle before replacing the swapchain: nothing uses its images.
        unsafe { d.raw.device_wait_idle() }?;
        let old = self.swapchain.as_ref().map_or(vk::SwapchainKHR::null(), |s| s.raw);
        let info = vk::SwapchainCreateInfoKHR::default()
            .surface(self.surface)
            .min_image_count(count)
            .image_format(self.format.format)
            .image_color_space(self.format.color_space)
            .image_extent(extent)
            .image_array_layers(1)
            .image_usage(usage)
            .image_sharing_mode(vk::SharingMode::EXCLUSIVE)
            .pre_transform(caps.current_transform)
            .composite_alpha(alpha)
            .present_mode(mode)
            .clipped(true)
            .old_swapchain(old);
        // SAFETY: the create info is valid for this surface (from its capabilities); the old
        // swapchain is retired by this call and destroyed below, while the device is idle.
        let raw = unsafe { self.loader.create_swapchain(&info, None) }?;
        self.destroy_swapchain();
        // SAFETY: `raw` is live; views and semaphores are destroyed with it.
        let (images, views, render_finished) = unsafe {
            let images = self.loader.get_swapchain_images(raw)?;
            let mut views = Vec::new();
            let mut semaphores = Vec::new();
            for &image in &images {
                views.push(
                    d.raw.create_image_view(
                        &vk::ImageViewCreateInfo::default()
                            .image(image)
                            .view_type(vk::ImageViewType::TYPE_2D)
                            .format(self.format.format)
                            .subresource_range(color_range()),
                        None,
                    )?,
                );
                semaphores.push(d.raw.create_semaphore(&vk::SemaphoreCreateInfo::default(), None)?);
            }
            (images, views, semaphores)
        };
        self.swapchain = Some(SwapchainImages { raw, images, views, render_finished, extent, transfer_src });
        self.stale = false;
        Ok(true)
    }

    /// Draws one frame: clears the next swapchain image to `clear`, lets `record` draw into it
    /// (inside a dynamic-rendering scope over the whole image, whose size it is given) and
    /// presents it. With `screenshot`, also returns the presented pixels (waiting for them).
    pub fn present(
        &mut self,
        clear: [f32; 4],
        screenshot: bool,
        record: impl FnOnce(&mut Recorder, (u32, u32)),
    ) -> Result<(FrameStatus, Option<Screenshot>), VkError> {
        if self.wanted.width == 0 || self.wanted.height == 0 {
            return Ok((FrameStatus::Skipped, None));
        }
        self.wait_for_previous_frame()?;
        let current = self.swapchain.as_ref().map(|s| s.extent);
        if (self.stale || current != Some(self.wanted)) && !self.rebuild()? {
            return Ok((FrameStatus::Skipped, None));
        }
        let sc = self.swapchain.as_ref().expect("rebuilt above");
        // SAFETY: the swapchain and semaphore are live; the semaphore is unsignalled (the
        // last submission waiting on it completed: we waited for its fence).
        let acquired =
            unsafe { self.loader.acquire_next_image(sc.raw, u64::MAX, self.image_available, vk::Fence::null()) };
        let index = match acquired {
            Ok((i, suboptimal)) => {
                self.stale |= suboptimal;
                i as usize
            }
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => {
                self.stale = true;
                return Ok((FrameStatus::Skipped, None));
            }
            Err(e) => return Err(e.into()),
        };
        let (image, view, extent, finished) = (sc.images[index], sc.views[index], sc.extent, sc.render_finished[index]);
        let shot = if screenshot && sc.transfer_src {
            Some(Buffer::new(
                &self.device,
                extent.width as u64 * extent.height as u64 * 4,
                vk::BufferUsageFlags::TRANSFER_DST,
                MemoryLocation::GpuToCpu,
                "screenshot",
            )?)
        } else {
            None
        };
        let d = &self.device;
        let dynamic_rendering = d.dynamic_rendering.as_ref().expect("a presenting device has dynamic rendering");
        // SAFETY: the command buffer is not in use (the fence wait above); every handle
        // recorded is alive until the fence of this submission signals, which the next frame
        // (or the screenshot read below, or Drop) waits for.
        unsafe {
            d.raw.reset_fences(&[self.in_flight])?;
            d.raw.reset_command_buffer(self.cmd, vk::CommandBufferResetFlags::empty())?;
            d.raw.begin_command_buffer(
                self.cmd,
                &vk::CommandBufferBeginInfo::default().flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
            )?;
            image_barrier(
                d,
                self.cmd,
                image,
                (vk::ImageLayout::UNDEFINED, vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL),
                (vk::AccessFlags::empty(), vk::AccessFlags::COLOR_ATTACHMENT_WRITE),
                (vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT, vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT),
            );
            let attachments = [vk::RenderingAttachmentInfoKHR::default()
                .image_view(view)
                .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
                .load_op(vk::AttachmentLoadOp::CLEAR)
                .store_op(vk::AttachmentStoreOp::STORE)
                .clear_value(vk::ClearValue { color: vk::ClearColorValue { float32: clear } })];
            let rendering = vk::RenderingInfoKHR::default()
                .render_area(vk::Rect2D { offset: vk::Offset2D::default(), extent })
                .layer_count(1)
                .color_attachments(&attachments);
            dynamic_rendering.cmd_begin_rendering(self.cmd, &rendering);
            let mut rec = Recorder { device: d, cmd: self.cmd };
            record(&mut rec, (extent.width, extent.height));
            dynamic_rendering.cmd_end_rendering(self.cmd);
            let to_present = (vk::ImageLayout::PRESENT_SRC_KHR, vk::AccessFlags::empty());
            match &shot {
                Some(buffer) => {
                    image_barrier(
                        d,
                        self.cmd,
                        image,
                        (vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL, vk::ImageLayout::TRANSFER_SRC_OPTIMAL),
                        (vk::AccessFlags::COLOR_ATTACHMENT_WRITE, vk::AccessFlags::TRANSFER_READ),
                        (vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT, vk::PipelineStageFlags::TRANSFER),
                    );
                    let region = vk::BufferImageCopy::default()
                        .image_subresource(vk::ImageSubresourceLayers {
                            aspect_mask: vk::ImageAspectFlags::COLOR,
                            mip_level: 0,
                            base_array_layer: 0,
                            layer_count: 1,
                        })
                        .image_extent(vk::Extent3D { width: extent.width, height: extent.height, depth: 1 });
                    d.raw.cmd_copy_image_to_buffer(
                        self.cmd,
                        image,
                        vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                        buffer.raw,
                        &[region],
                    );
                    image_barrier(
                        d,
                        self.cmd,
                        image,
                        (vk::ImageLayout::TRANSFER_SRC_OPTIMAL, to_present.0),
                        (vk::AccessFlags::TRANSFER_READ, to_present.1),
                        (vk::PipelineStageFlags::TRANSFER, vk::PipelineStageFlags::BOTTOM_OF_PIPE),
                    );
                }
                None => image_barrier(
                    d,
                    self.cmd,
                    image,
                    (vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL, to_present.0),
                    (vk::AccessFlags::COLOR_ATTACHMENT_WRITE, to_present.1),
                    (vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT, vk::PipelineStageFlags::BOTTOM_OF_PIPE),
                ),
            }
            d.raw.end_command_buffer(self.cmd)?;
            let waits = [self.image_available];
            let stages = [vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT];
            let cmds = [self.cmd];
            let signals = [finished];
            let submit = [vk::SubmitInfo::default()
                .wait_semaphores(&waits)
                .wait_dst_stage_mask(&stages)
                .command_buffers(&cmds)
                .signal_semaphores(&signals)];
            let queue = d.queue.lock().expect("queue lock poisoned");
            d.raw.queue_submit(*queue, &submit, self.in_flight)?;
            let swapchains = [self.swapchain.as_ref().expect("present").raw];
            let indices = [index as u32];
            let present =
                vk::PresentInfoKHR::default().wait_semaphores(&signals).swapchains(&swapchains).image_indices(&indices);
            match self.loader.queue_present(*queue, &present) {
                Ok(suboptimal) => self.stale |= suboptimal,
                Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => self.stale = true,
                Err(e) => return Err(e.into()),
            }
        }
        let screenshot = match shot {
            Some(buffer) => {
                self.wait_for_previous_frame()?;
                let mut rgba: Vec<u8> = buffer.read()?;
                rgba.truncate(extent.width as usize * extent.height as usize * 4);
                if matches!(self.format.format, vk::Format::B8G8R8A8_UNORM | vk::Format::B8G8R8A8_SRGB) {
                    for px in rgba.chunks_exact_mut(4) {
                        px.swap(0, 2);
                    }
                }
                Some(Screenshot { width: extent.width, height: extent.height, rgba })
            }
            None if screenshot => {
                return Err(VkError::Usage("the window surface does not allow reading back its images".into()))
            }
            None => None,
        };
        Ok((FrameStatus::Presented, screenshot))
    }
}

fn color_range() -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange {
        aspect_mask: vk::ImageAspectFlags::COLOR,
        base_mip_level: 0,
        level_count: 1,
        base_array_layer: 0,
        layer_count: 1,
    }
}

/// A layout transition of a whole colour image.
///
/// # Safety
/// `cmd` is recording and `image` is alive until the submission completes.
unsafe fn image_barrier(
    device: &Device,
    cmd: vk::CommandBuffer,
    image: vk::Image,
    (old, new): (vk::ImageLayout, vk::ImageLayout),
    (src_access, dst_access): (vk::AccessFlags, vk::AccessFlags),
    (src_stage, dst_stage): (vk::PipelineStageFlags, vk::PipelineStageFlags),
) {
    let barrier = [vk::ImageMemoryBarrier::default()
        .old_layout(old)
        .new_layout(new)
        .src_access_mask(src_access)
        .dst_access_mask(dst_access)
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .image(image)
        .subresource_range(color_range())];
    // SAFETY: guaranteed by the caller.
    unsafe {
        device.raw.cmd_pipeline_barrier(cmd, src_stage, dst_stage, vk::DependencyFlags::empty(), &[], &[], &barrier)
    };
}

impl Drop for Presenter {
    fn drop(&mut self) {
        // SAFETY: waiting for idle first: no submission uses the swapchain, semaphores, fence
        // or command buffer any more.
        unsafe {
            let _ = self.device.raw.device_wait_idle();
            self.destroy_swapchain();
            self.device.raw.destroy_semaphore(self.image_available, None);
            self.device.raw.destroy_fence(self.in_flight, None);
            self.device.raw.destroy_command_pool(self.pool, None);
        }
    }
}
