//! Compute pipelines and the fullscreen graphics pipeline the inspector draws its image with
//! (dynamic rendering, no vertex input: the vertex shader makes one triangle covering the
//! viewport).
use super::pipeline::ShaderModules;
use super::{DescriptorLayout, DescriptorSet, Device, Recorder, VkError};
use ash::vk;
use std::sync::Arc;

/// A compute pipeline over a [`DescriptorLayout`] made for `PipelineKind::Compute`.
pub struct ComputePipeline {
    device: Arc<Device>,
    raw: vk::Pipeline,
    layout: Arc<DescriptorLayout>,
}

impl ComputePipeline {
    pub fn new(layout: &Arc<DescriptorLayout>, spirv: &[u32]) -> Result<ComputePipeline, VkError> {
        let device = &layout.device;
        let modules = ShaderModules::new(device, &[(spirv, vk::ShaderStageFlags::COMPUTE)])?;
        let info =
            vk::ComputePipelineCreateInfo::default().stage(modules.stage_infos()[0]).layout(layout.pipeline_layout);
        // SAFETY: the stage and layout are valid and alive for the call.
        let created = unsafe { device.raw.create_compute_pipelines(vk::PipelineCache::null(), &[info], None) };
        drop(modules);
        let raw = created.map_err(|(_, e)| VkError::from(e))?[0];
        Ok(ComputePipeline { device: device.clone(), raw, layout: layout.clone() })
    }
}

impl Drop for ComputePipeline {
    fn drop(&mut self) {
        // SAFETY: every dispatch with it was waited for.
        unsafe { self.device.raw.destroy_pipeline(self.raw, None) };
    }
}

/// A pipeline drawing one fullscreen triangle into a colour attachment of `color_format`
/// (dynamic rendering; viewport and scissor are dynamic).
pub struct FullscreenPipeline {
    device: Arc<Device>,
    raw: vk::Pipeline,
    layout: Arc<DescriptorLayout>,
}

impl FullscreenPipeline {
    pub fn new(
        layout: &Arc<DescriptorLayout>,
        vertex: &[u32],
        fragment: &[u32],
        color_format: vk::Format,
    ) -> Result<FullscreenPipeline, VkError> {
        let device = &layout.device;
        let modules = ShaderModules::new(
            device,
            &[(vertex, vk::ShaderStageFlags::VERTEX), (fragment, vk::ShaderStageFlags::FRAGMENT)],
        )?;
        let stages = modules.stage_infos();
        let vertex_input = vk::PipelineVertexInputStateCreateInfo::default();
        let input_assembly =
            vk::PipelineInputAssemblyStateCreateInfo::default().topology(vk::PrimitiveTopology::TRIANGLE_LIST);
        let viewport = vk::PipelineViewportStateCreateInfo::default().viewport_count(1).scissor_count(1);
        let raster = vk::PipelineRasterizationStateCreateInfo::default()
            .polygon_mode(vk::PolygonMode::FILL)
            .cull_mode(vk::CullModeFlags::NONE)
            .line_width(1.0);
        let multisample =
            vk::PipelineMultisampleStateCreateInfo::default().rasterization_samples(vk::SampleCountFlags::TYPE_1);
        let attachments =
            [vk::PipelineColorBlendAttachmentState::default().color_write_mask(vk::ColorComponentFlags::RGBA)];
        let blend = vk::PipelineColorBlendStateCreateInfo::default().attachments(&attachments);
        let dynamic_states = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
        let dynamic = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic_states);
        let formats = [color_format];
        let mut rendering = vk::PipelineRenderingCreateInfoKHR::default().color_attachment_formats(&formats);
        let info = vk::GraphicsPipelineCreateInfo::default()
            .stages(&stages)
            .vertex_input_state(&vertex_input)
            .input_assembly_state(&input_assembly)
            .viewport_state(&viewport)
            .rasterization_state(&raster)
            .multisample_state(&multisample)
            .color_blend_state(&blend)
            .dynamic_state(&dynamic)
            .layout(layout.pipeline_layout)
            .push_next(&mut rendering);
        // SAFETY: every referenced struct is alive for the call; the device was opened with
        // dynamic rendering whenever it presents (the only use of this pipeline).
        let created = unsafe { device.raw.create_graphics_pipelines(vk::PipelineCache::null(), &[info], None) };
        drop(modules);
        let raw = created.map_err(|(_, e)| VkError::from(e))?[0];
        Ok(FullscreenPipeline { device: device.clone(), raw, layout: layout.clone() })
    }
}

impl Drop for FullscreenPipeline {
    fn drop(&mut self) {
        // SAFETY: every draw with it was waited for.
        unsafe { self.device.raw.destroy_pipeline(self.raw, None) };
    }
}

/// A rectangle in framebuffer pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelRect {
    pub x: i32,
    pub y: i32,
    pub width: u32,
    pub height: u32,
}

impl Recorder<'_> {
    fn push(&mut self, layout: &DescriptorLayout, set: &DescriptorSet, bind: vk::PipelineBindPoint, push: &[u8]) {
        assert_eq!(push.len() as u32, layout.push_constant_size, "push constant size");
        // SAFETY: the set was made from `layout` and is alive for the submission; the push
        // range matches the layout.
        unsafe {
            self.device.raw.cmd_bind_descriptor_sets(self.cmd, bind, layout.pipeline_layout, 0, &[set.raw], &[]);
            if !push.is_empty() {
                self.device.raw.cmd_push_constants(self.cmd, layout.pipeline_layout, layout.stages, 0, push);
            }
        }
    }

    /// Runs `pipeline` over `groups` workgroups, then a full barrier.
    pub fn dispatch(&mut self, pipeline: &ComputePipeline, set: &DescriptorSet, push: &[u8], groups: [u32; 3]) {
        // SAFETY: the pipeline is alive for the submission.
        unsafe { self.device.raw.cmd_bind_pipeline(self.cmd, vk::PipelineBindPoint::COMPUTE, pipeline.raw) };
        self.push(&pipeline.layout, set, vk::PipelineBindPoint::COMPUTE, push);
        // SAFETY: a dispatch inside a recording command buffer with a bound compute pipeline.
        unsafe { self.device.raw.cmd_dispatch(self.cmd, groups[0], groups[1], groups[2]) };
        self.barrier_all();
    }

    /// Draws the fullscreen triangle of `pipeline` into `viewport` (inside a rendering scope
    /// begun by the presenter).
    pub fn draw_fullscreen(
        &mut self,
        pipeline: &FullscreenPipeline,
        set: &DescriptorSet,
        push: &[u8],
        viewport: PixelRect,
    ) {
        let vp = [vk::Viewport {
            x: viewport.x as f32,
            y: viewport.y as f32,
            width: viewport.width as f32,
            height: viewport.height as f32,
            min_depth: 0.0,
            max_depth: 1.0,
        }];
        let scissor = [vk::Rect2D {
            offset: vk::Offset2D { x: viewport.x, y: viewport.y },
            extent: vk::Extent2D { width: viewport.width, height: viewport.height },
        }];
        // SAFETY: the pipeline is alive for the submission and its dynamic state is set here.
        unsafe {
            self.device.raw.cmd_bind_pipeline(self.cmd, vk::PipelineBindPoint::GRAPHICS, pipeline.raw);
            self.device.raw.cmd_set_viewport(self.cmd, 0, &vp);
            self.device.raw.cmd_set_scissor(self.cmd, 0, &scissor);
        }
        self.push(&pipeline.layout, set, vk::PipelineBindPoint::GRAPHICS, push);
        // SAFETY: three vertices, generated in the vertex shader from gl_VertexIndex.
        unsafe { self.device.raw.cmd_draw(self.cmd, 3, 1, 0, 0) };
    }
}
