//! The per-render buffers the shaders reach by address: the accumulation (Welford mean and M2
//! per pixel), the AOVs', the error estimate's half, ReSTIR's reservoirs and primary hits —
//! each sized by the settings, a 16-byte stand-in where unused.
use super::*;

impl Renderer {
    /// One vec4 per pixel and shader-side AOV (at least one, as Vulkan needs a buffer).
    pub(super) fn make_aov_accumulation(device: &Arc<Device>, s: &RenderSettings) -> Result<Buffer, VkError> {
        let slots = crate::render::aov::slots(&s.aovs).len().max(1) as u64;
        let size = s.width as u64 * s.height as u64 * 16 * slots;
        Buffer::new(
            device,
            size,
            BufferUsage::STORAGE_BUFFER | BufferUsage::TRANSFER_DST | BufferUsage::TRANSFER_SRC,
            MemoryLocation::GpuOnly,
            "AOV accumulation",
        )
    }

    /// Three planes of reservoirs per pixel under ReSTIR (initial and temporal, spatial, the
    /// history the next sample reuses), nothing otherwise.
    pub(super) fn make_reservoirs(device: &Arc<Device>, s: &RenderSettings) -> Result<Buffer, VkError> {
        let size = if s.uses_restir() {
            3 * s.width as u64 * s.height as u64 * std::mem::size_of::<crate::gpu_types::GpuReservoir>() as u64
        } else {
            16
        };
        Buffer::new(
            device,
            size,
            BufferUsage::STORAGE_BUFFER | BufferUsage::TRANSFER_SRC,
            MemoryLocation::GpuOnly,
            "reservoirs",
        )
    }

    /// One camera-ray hit per pixel under ReSTIR, nothing otherwise.
    pub(super) fn make_primary_hits(device: &Arc<Device>, s: &RenderSettings) -> Result<Buffer, VkError> {
        let size = if s.uses_restir() {
            s.width as u64 * s.height as u64 * std::mem::size_of::<crate::gpu_types::GpuPathPayload>() as u64
        } else {
            16
        };
        Buffer::new(device, size, BufferUsage::STORAGE_BUFFER, MemoryLocation::GpuOnly, "ReSTIR primary hits")
    }

    /// `error_estimate`: one vec4 per pixel (half 0's running mean of L, its n).
    pub(super) fn make_half_accumulation(device: &Arc<Device>, s: &RenderSettings) -> Result<Buffer, VkError> {
        let size = if s.error_estimate { s.width as u64 * s.height as u64 * 16 } else { 16 };
        Buffer::new(
            device,
            size,
            BufferUsage::STORAGE_BUFFER | BufferUsage::TRANSFER_DST | BufferUsage::TRANSFER_SRC,
            MemoryLocation::GpuOnly,
            "half accumulation",
        )
    }

    pub(super) fn make_accumulation(device: &Arc<Device>, s: &RenderSettings) -> Result<Buffer, VkError> {
        // Two vec4 per pixel (Welford): (running mean of L, n) and (M2 of L, non-finite count).
        let size = s.width as u64 * s.height as u64 * 32;
        Buffer::new(
            device,
            size,
            BufferUsage::STORAGE_BUFFER | BufferUsage::TRANSFER_DST | BufferUsage::TRANSFER_SRC,
            MemoryLocation::GpuOnly,
            "accumulation",
        )
    }

    /// Clears accumulation and totals.
    pub(super) fn clear_accumulation(&mut self) -> Result<(), RenderError> {
        let (accumulation, aovs, light_stats) = (&self.accumulation, &self.aov_accumulation, &self.light_stats);
        let half = &self.half_accumulation;
        self.device.submit_and_wait(|rec| {
            rec.fill_buffer(accumulation, 0);
            rec.fill_buffer(half, 0);
            rec.fill_buffer(aovs, 0);
            rec.fill_buffer(light_stats, 0);
        })?;
        self.totals = RenderTotals::default();
        self.row_cursor = 0;
        Ok(())
    }
}
