//! Buffers with gpu-allocator memory.
use super::{Device, VkError};
use ash::vk;
use bytemuck::Pod;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;
use std::sync::Arc;

/// A buffer and its memory; freed on drop.
pub struct Buffer {
    device: Arc<Device>,
    pub(crate) raw: vk::Buffer,
    allocation: Option<Allocation>,
    size: u64,
    address: u64,
    name: String,
}

impl Buffer {
    /// A buffer of `size` bytes (at least 16: Vulkan forbids empty buffers). Shader device
    /// address usage is added to every buffer: the shaders and AS builds reach data by address.
    pub fn new(
        device: &Arc<Device>,
        size: u64,
        usage: vk::BufferUsageFlags,
        location: MemoryLocation,
        name: &str,
    ) -> Result<Buffer, VkError> {
        Self::with_alignment(device, size, usage, location, name, 1)
    }

    /// As [`Buffer::new`], with the memory (and so the device address) aligned to `alignment`.
    pub fn with_alignment(
        device: &Arc<Device>,
        size: u64,
        usage: vk::BufferUsageFlags,
        location: MemoryLocation,
        name: &str,
        alignment: u64,
    ) -> Result<Buffer, VkError> {
        let size = size.max(16);
        let usage = usage | vk::BufferUsageFlags::SHADER_DEVICE_ADDRESS;
        let info = vk::BufferCreateInfo::default().size(size).usage(usage).sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: valid create info on a live device; the buffer is destroyed in Drop.
        let raw = unsafe { device.raw.create_buffer(&info, None) }?;
        // SAFETY: `raw` is a live buffer of this device.
        let mut requirements = unsafe { device.raw.get_buffer_memory_requirements(raw) };
        requirements.alignment = requirements.alignment.max(alignment);
        let allocation = device.allocator.lock().expect("allocator lock poisoned").allocate(&AllocationCreateDesc {
            name,
            requirements,
            location,
            linear: true,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        });
        let allocation = match allocation {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: the buffer has no memory bound and is not in use.
                unsafe { device.raw.destroy_buffer(raw, None) };
                return Err(e.into());
            }
        };
        // SAFETY: the allocation satisfies `requirements` (gpu-allocator guarantees it) and
        // is bound once, before any use.
        let bound = unsafe { device.raw.bind_buffer_memory(raw, allocation.memory(), allocation.offset()) };
        let mut buffer =
            Buffer { device: device.clone(), raw, allocation: Some(allocation), size, address: 0, name: name.into() };
        bound?;
        // SAFETY: the buffer has SHADER_DEVICE_ADDRESS usage and bound memory.
        buffer.address =
            unsafe { device.raw.get_buffer_device_address(&vk::BufferDeviceAddressInfo::default().buffer(raw)) };
        Ok(buffer)
    }

    /// A device-local buffer holding `data` (through a staging copy when the memory is not
    /// host-visible). `TRANSFER_DST` is added to `usage`.
    pub fn from_slice<T: Pod>(
        device: &Arc<Device>,
        data: &[T],
        usage: vk::BufferUsageFlags,
        name: &str,
    ) -> Result<Buffer, VkError> {
        let bytes: &[u8] = bytemuck::cast_slice(data);
        let mut buffer = Buffer::new(
            device,
            bytes.len() as u64,
            usage | vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuOnly,
            name,
        )?;
        if buffer.is_host_visible() {
            buffer.write(data)?;
        } else {
            buffer.upload_via_staging(data)?;
        }
        Ok(buffer)
    }

    /// Copies `data` to the start of the buffer through a host-visible staging buffer (the
    /// path for device-local memory that is not mappable, as on discrete GPUs; public so
    /// tests exercise it on devices where all memory is mappable). Needs `TRANSFER_DST`.
    pub fn upload_via_staging<T: Pod>(&mut self, data: &[T]) -> Result<(), VkError> {
        let bytes: &[u8] = bytemuck::cast_slice(data);
        if bytes.is_empty() {
            return Ok(());
        }
        let device = self.device.clone();
        let mut staging = Buffer::new(
            &device,
            bytes.len() as u64,
            vk::BufferUsageFlags::TRANSFER_SRC,
            MemoryLocation::CpuToGpu,
            "staging upload",
        )?;
        staging.write(data)?;
        device.submit_and_wait(|rec| rec.copy_buffer(&staging, self, bytes.len() as u64))
    }

    /// The contents through a host-visible staging buffer (see [`Buffer::upload_via_staging`]).
    /// Needs `TRANSFER_SRC`.
    pub fn read_via_staging<T: Pod>(&self) -> Result<Vec<T>, VkError> {
        let staging = Buffer::new(
            &self.device,
            self.size,
            vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuToCpu,
            "staging download",
        )?;
        self.device.submit_and_wait(|rec| rec.copy_buffer(self, &staging, self.size))?;
        staging.read()
    }

    /// Whether the memory is mapped (host-visible) so `write`/`read` work directly.
    pub fn is_host_visible(&self) -> bool {
        self.allocation.as_ref().is_some_and(|a| a.mapped_ptr().is_some())
    }

    /// Copies `data` to the start of a host-visible buffer.
    pub fn write<T: Pod>(&mut self, data: &[T]) -> Result<(), VkError> {
        let bytes: &[u8] = bytemuck::cast_slice(data);
        let name = self.name.clone();
        let slice = self
            .allocation
            .as_mut()
            .and_then(|a| a.mapped_slice_mut())
            .ok_or_else(|| VkError::Usage(format!("buffer '{name}' is not host-visible")))?;
        if bytes.len() > slice.len() {
            return Err(VkError::Usage(format!(
                "buffer '{name}': {} bytes do not fit in {}",
                bytes.len(),
                slice.len()
            )));
        }
        slice[..bytes.len()].copy_from_slice(bytes);
        Ok(())
    }

    /// The contents as `T`s (host-visible buffers: directly; others: through a staging copy).
    /// The caller must have waited for the GPU writes (every submission here waits).
    pub fn read<T: Pod>(&self) -> Result<Vec<T>, VkError> {
        let count = self.size as usize / std::mem::size_of::<T>();
        if let Some(slice) = self.allocation.as_ref().and_then(|a| a.mapped_slice()) {
            return Ok(bytemuck::pod_collect_to_vec(&slice[..count * std::mem::size_of::<T>()]));
        }
        self.read_via_staging()
    }

    /// Elements `first .. first + count` of the buffer as `T`s (see [`Buffer::read`]); a
    /// range past the end is an error.
    pub fn read_range<T: Pod>(&self, first: usize, count: usize) -> Result<Vec<T>, VkError> {
        let t = std::mem::size_of::<T>();
        let (start, len) = (first * t, count * t);
        if (start + len) as u64 > self.size {
            return Err(VkError::Usage(format!(
                "buffer '{}': bytes {start}..{} are past its {} bytes",
                self.name,
                start + len,
                self.size
            )));
        }
        if let Some(slice) = self.allocation.as_ref().and_then(|a| a.mapped_slice()) {
            return Ok(bytemuck::pod_collect_to_vec(&slice[start..start + len]));
        }
        let staging = Buffer::new(
            &self.device,
            len as u64,
            vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuToCpu,
            "staging download",
        )?;
        self.device.submit_and_wait(|rec| rec.copy_buffer_region(self, start as u64, &staging, 0, len as u64))?;
        let mut out: Vec<T> = staging.read()?;
        out.truncate(count);
        Ok(out)
    }

    pub fn size(&self) -> u64 {
        self.size
    }

    /// The buffer device address (for `GpuInstance` and AS build inputs).
    pub fn address(&self) -> u64 {
        self.address
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        // SAFETY: every submission that used this buffer was waited for before it returned,
        // so the GPU no longer accesses it; the memory is freed after the buffer.
        unsafe { self.device.raw.destroy_buffer(self.raw, None) };
        if let Some(a) = self.allocation.take() {
            let _ = self.device.allocator.lock().map(|mut al| al.free(a));
        }
    }
}
