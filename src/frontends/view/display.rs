//! The display pass: draws one layer of the accumulation buffers (tone-mapped, false-coloured
//! or as colour; A alone, a split of A and B, or their relative difference) straight from the
//! device buffers into the swapchain image, and reads out the displayed scalar for the
//! false-colour range when asked (a few times a second, not per frame).
use crate::gpu_types::{display_binding, GpuDisplayParams, DISPLAY_BINDINGS};
use crate::render::{RenderError, Renderer};
use crate::shaders::{ShaderSources, Stage};
use crate::vk::{
    Buffer, BufferUsage, ComputePipeline, DescriptorLayout, DescriptorSet, Device, FullscreenPipeline, MemoryLocation,
    PipelineKind, PixelRect, Recorder, VkError,
};
use std::sync::Arc;

pub struct DisplayPass {
    device: Arc<Device>,
    set: DescriptorSet,
    scalar_set: DescriptorSet,
    pipeline: FullscreenPipeline,
    scalar_pipeline: ComputePipeline,
    scalars: Option<Buffer>,
}

impl DisplayPass {
    pub fn new(device: &Arc<Device>, color_format: ash::vk::Format) -> Result<DisplayPass, RenderError> {
        // The display shaders are the inspector's, not the scene's: always the embedded ones.
        let sources = ShaderSources::default();
        let bindings: Vec<_> = DISPLAY_BINDINGS.iter().map(|&(_, b, k)| (b, k)).collect();
        let push = std::mem::size_of::<GpuDisplayParams>() as u32;
        let layout = DescriptorLayout::for_pipeline(device, PipelineKind::Graphics, &bindings, push)?;
        let compute_layout = DescriptorLayout::for_pipeline(device, PipelineKind::Compute, &bindings, push)?;
        let vertex = sources.compile("display.vert.glsl", Stage::Vertex, &[])?;
        let fragment = sources.compile("display.frag.glsl", Stage::Fragment, &[])?;
        let compute = sources.compile("display_scalar.comp.glsl", Stage::Compute, &[])?;
        Ok(DisplayPass {
            device: device.clone(),
            // The fragment shader binds nothing; the set only completes the layout.
            set: DescriptorSet::new(&layout)?,
            scalar_set: DescriptorSet::new(&compute_layout)?,
            pipeline: FullscreenPipeline::new(&layout, &vertex, &fragment, color_format)?,
            scalar_pipeline: ComputePipeline::new(&compute_layout, &compute)?,
            scalars: None,
        })
    }

    fn scalar_buffer(&mut self, pixels: u64) -> Result<&Buffer, VkError> {
        let needed = pixels.max(1) * 4;
        if self.scalars.as_ref().is_none_or(|b| b.size() < needed) {
            let buffer = Buffer::new(
                &self.device,
                needed,
                BufferUsage::STORAGE_BUFFER,
                MemoryLocation::GpuToCpu,
                "display scalars",
            )?;
            self.scalar_set.write_buffer(display_binding::SCALARS, &buffer)?;
            self.scalars = Some(buffer);
        }
        Ok(self.scalars.as_ref().expect("made above"))
    }

    /// `params` with A's and B's buffer addresses (B = A outside compare mode).
    pub fn with_addresses(params: &GpuDisplayParams, a: &Renderer, b: Option<&Renderer>) -> GpuDisplayParams {
        let (acc_a, aov_a, _) = a.accumulation_addresses();
        let (acc_b, aov_b, _) = b.unwrap_or(a).accumulation_addresses();
        GpuDisplayParams { accumulation_a: acc_a, aov_a, accumulation_b: acc_b, aov_b, ..*params }
    }

    /// Records the image into `viewport` of the current rendering scope. `params` must carry
    /// the addresses of live accumulation buffers ([`DisplayPass::with_addresses`]).
    pub fn draw(&self, rec: &mut Recorder, params: &GpuDisplayParams, viewport: PixelRect) {
        rec.draw_fullscreen(&self.pipeline, &self.set, bytemuck::bytes_of(params), viewport);
    }

    /// The scalar `params` maps, per pixel of A's image (see `display_scalar.comp.glsl`).
    pub fn scalars(
        &mut self,
        a: &Renderer,
        b: Option<&Renderer>,
        params: &GpuDisplayParams,
    ) -> Result<Vec<f32>, VkError> {
        let params = Self::with_addresses(params, a, b);
        let pixels = params.image_size[0] as u64 * params.image_size[1] as u64;
        self.scalar_buffer(pixels)?;
        let scalars = self.scalars.as_ref().expect("made above");
        let (pipeline, set) = (&self.scalar_pipeline, &self.scalar_set);
        let groups = (pixels as u32).div_ceil(64);
        self.device.submit_and_wait(|rec| rec.dispatch(pipeline, set, bytemuck::bytes_of(&params), [groups, 1, 1]))?;
        let mut v: Vec<f32> = scalars.read()?;
        v.truncate(pixels as usize);
        Ok(v)
    }
}

#[cfg(test)]
mod tests {
    use crate::output::false_colour_range;

    #[test]
    fn range_is_zero_to_the_995th_percentile() {
        let v: Vec<f32> = (0..1000).map(|i| i as f32).chain([f32::NAN, f32::INFINITY]).collect();
        assert_eq!(false_colour_range(v.into_iter()), (0.0, 995.0));
        assert_eq!(false_colour_range([-2.0, 1.0].into_iter()), (-2.0, 1.0));
        assert_eq!(false_colour_range([0.0; 4].into_iter()), (0.0, 1.0));
    }
}
