//! The egui overlay, drawn by egui-ash-renderer into the presenter's rendering scope.
use super::{Device, Recorder, VkError};
use ash::vk;
use egui_ash_renderer::allocator::DefaultAllocator;
use egui_ash_renderer::{DynamicRendering, Options, RenderMode, Renderer};
use std::mem::ManuallyDrop;
use std::sync::Arc;

/// egui's renderer on our device. Textures egui frees are released only after the frame that
/// last drew with them has finished (see [`Overlay::begin_frame`]).
pub struct Overlay {
    renderer: ManuallyDrop<Renderer<DefaultAllocator>>,
    pending_free: Vec<egui::TextureId>,
    device: Arc<Device>,
}

fn overlay_error(e: egui_ash_renderer::RendererError) -> VkError {
    VkError::Usage(format!("egui renderer: {e}"))
}

impl Overlay {
    /// `srgb_target`: the swapchain format encodes sRGB in hardware.
    pub fn new(device: &Arc<Device>, color_format: vk::Format, srgb_target: bool) -> Result<Overlay, VkError> {
        let renderer = Renderer::with_default_allocator(
            &device.instance,
            device.physical,
            device.raw.clone(),
            RenderMode::DynamicRendering(DynamicRendering {
                color_attachment_format: color_format,
                depth_attachment_format: None,
                stencil_attachment_format: None,
            }),
            Options { in_flight_frames: 1, srgb_framebuffer: srgb_target, ..Default::default() },
        )
        .map_err(overlay_error)?;
        Ok(Overlay { renderer: ManuallyDrop::new(renderer), pending_free: Vec::new(), device: device.clone() })
    }

    /// Applies egui's texture changes of this frame. Call after the previous frame finished
    /// (`Presenter::wait_for_previous_frame`): textures freed last frame are released here.
    pub fn begin_frame(&mut self, mut delta: egui::TexturesDelta) -> Result<(), VkError> {
        for id in self.pending_free.drain(..) {
            self.renderer.free_texture(id).map_err(overlay_error)?;
        }
        self.pending_free.extend(delta.free.drain());
        if !delta.set.is_empty() {
            let queue = self.device.queue.lock().expect("queue lock poisoned");
            let pool = self.device.command_pool.lock().expect("pool lock poisoned");
            for (id, deltas) in delta.set.drain() {
                for d in &deltas {
                    self.renderer.set_texture(*queue, *pool, id, d).map_err(overlay_error)?;
                }
            }
        }
        Ok(())
    }

    /// Records the overlay's triangles into the current rendering scope of `rec`.
    pub fn draw(
        &mut self,
        rec: &mut Recorder,
        extent: (u32, u32),
        pixels_per_point: f32,
        primitives: &[egui::ClippedPrimitive],
    ) -> Result<(), VkError> {
        self.renderer
            .cmd_draw(rec.cmd, vk::Extent2D { width: extent.0, height: extent.1 }, pixels_per_point, primitives)
            .map_err(overlay_error)
    }
}

impl Drop for Overlay {
    fn drop(&mut self) {
        // SAFETY: waiting for idle first, so no submission still uses the renderer's buffers,
        // images or pipeline; it is dropped once, here, before `device` is released.
        unsafe {
            let _ = self.device.raw.device_wait_idle();
            ManuallyDrop::drop(&mut self.renderer);
        }
    }
}
