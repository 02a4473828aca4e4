//! One-shot command recording and submission. The recorder borrows every resource it
//! records, and `submit_and_wait` returns only after the GPU finished, so no resource can be
//! freed while in use.
use super::{Buffer, DescriptorSet, Device, RayTracingPipeline, VkError};
use ash::vk;

/// Records commands into one command buffer (see [`Device::submit_and_wait`]).
pub struct Recorder<'a> {
    pub(crate) device: &'a Device,
    pub(crate) cmd: vk::CommandBuffer,
}

impl Recorder<'_> {
    pub fn copy_buffer(&mut self, src: &Buffer, dst: &Buffer, size: u64) {
        let region = [vk::BufferCopy::default().size(size.min(src.size()).min(dst.size()))];
        // SAFETY: both buffers are alive for the whole submission (borrowed by the closure).
        unsafe { self.device.raw.cmd_copy_buffer(self.cmd, src.raw, dst.raw, &region) };
        self.barrier_all();
    }

    /// Copies `size` bytes from `src` at `src_offset` to `dst` at `dst_offset`.
    pub fn copy_buffer_region(&mut self, src: &Buffer, src_offset: u64, dst: &Buffer, dst_offset: u64, size: u64) {
        assert!(src_offset + size <= src.size() && dst_offset + size <= dst.size(), "copy out of range");
        let region = [vk::BufferCopy::default().src_offset(src_offset).dst_offset(dst_offset).size(size)];
        // SAFETY: both buffers are alive for the whole submission and the region is in range.
        unsafe { self.device.raw.cmd_copy_buffer(self.cmd, src.raw, dst.raw, &region) };
        self.barrier_all();
    }

    /// Sets every 32-bit word of `buffer` to `value`.
    pub fn fill_buffer(&mut self, buffer: &Buffer, value: u32) {
        // SAFETY: the buffer has TRANSFER_DST usage (callers create it so) and stays alive.
        unsafe { self.device.raw.cmd_fill_buffer(self.cmd, buffer.raw, 0, vk::WHOLE_SIZE, value) };
        self.barrier_all();
    }

    /// A full memory barrier: every earlier write is visible to every later access. Passes
    /// here are few and large, so finer barriers would buy nothing measurable.
    pub fn barrier_all(&mut self) {
        let barrier = [vk::MemoryBarrier::default()
            .src_access_mask(vk::AccessFlags::MEMORY_WRITE)
            .dst_access_mask(vk::AccessFlags::MEMORY_READ | vk::AccessFlags::MEMORY_WRITE)];
        // SAFETY: a pipeline barrier with valid masks inside a recording command buffer.
        unsafe {
            self.device.raw.cmd_pipeline_barrier(
                self.cmd,
                vk::PipelineStageFlags::ALL_COMMANDS,
                vk::PipelineStageFlags::ALL_COMMANDS,
                vk::DependencyFlags::empty(),
                &barrier,
                &[],
                &[],
            )
        };
    }

    /// Launches `pipeline` over `width × height` with descriptor set `set` and push constants.
    pub fn trace_rays(
        &mut self,
        pipeline: &RayTracingPipeline,
        set: &DescriptorSet,
        push_constants: &[u8],
        width: u32,
        height: u32,
    ) {
        let d = self.device;
        // SAFETY: the pipeline, its layout and the set are alive for the submission; the set
        // was made from the same layout as the pipeline; the push-constant range matches the
        // layout (checked in `RayTracingPipeline::push_constant_size`).
        unsafe {
            d.raw.cmd_bind_pipeline(self.cmd, vk::PipelineBindPoint::RAY_TRACING_KHR, pipeline.raw);
            d.raw.cmd_bind_descriptor_sets(
                self.cmd,
                vk::PipelineBindPoint::RAY_TRACING_KHR,
                pipeline.layout.pipeline_layout,
                0,
                &[set.raw],
                &[],
            );
            assert_eq!(push_constants.len() as u32, pipeline.layout.push_constant_size, "push constant size");
            if !push_constants.is_empty() {
                d.raw.cmd_push_constants(
                    self.cmd,
                    pipeline.layout.pipeline_layout,
                    pipeline.layout.stages,
                    0,
                    push_constants,
                );
            }
            let [raygen, miss, hit, callable] = &pipeline.regions;
            d.rt.cmd_trace_rays(self.cmd, raygen, miss, hit, callable, width, height, 1);
        }
        self.barrier_all();
    }
}

impl Device {
    /// Records with `record`, submits, and waits for completion.
    pub fn submit_and_wait<R>(&self, record: impl FnOnce(&mut Recorder) -> R) -> Result<R, VkError> {
        let pool = self.command_pool.lock().expect("pool lock poisoned");
        let alloc = vk::CommandBufferAllocateInfo::default()
            .command_pool(*pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the pool is externally synchronised by its mutex, held until the buffer is
        // freed; the fence wait guarantees the GPU finished before the buffer is freed.
        unsafe {
            let cmd = self.raw.allocate_command_buffers(&alloc)?[0];
            let result = (|| {
                self.raw.begin_command_buffer(
                    cmd,
                    &vk::CommandBufferBeginInfo::default().flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
                )?;
                let mut rec = Recorder { device: self, cmd };
                let out = record(&mut rec);
                self.raw.end_command_buffer(cmd)?;
                let fence = self.raw.create_fence(&vk::FenceCreateInfo::default(), None)?;
                let cmds = [cmd];
                let submit = [vk::SubmitInfo::default().command_buffers(&cmds)];
                let submitted = {
                    let queue = self.queue.lock().expect("queue lock poisoned");
                    self.raw.queue_submit(*queue, &submit, fence)
                };
                let waited = submitted.and_then(|_| self.raw.wait_for_fences(&[fence], true, u64::MAX));
                self.raw.destroy_fence(fence, None);
                waited?;
                Ok(out)
            })();
            self.raw.free_command_buffers(*pool, &[cmd]);
            result
        }
    }
}
