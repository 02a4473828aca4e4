//! The thin Vulkan layer: instance and device, memory (gpu-allocator), buffers, acceleration
//! structures, descriptor sets, ray-tracing pipelines with their shader binding tables, and
//! command submission. This is the only module with `unsafe`; every block says why it is
//! sound. Every resource is `{ raw handle, description, allocation }`, holds an
//! `Arc<Device>` and frees itself in `Drop`; the GPU is idle by then because every submission
//! here waits for its fence before returning.

mod accel;
mod buffer;
mod commands;
mod device;
mod error;
mod graphics;
mod image;
mod overlay;
mod pipeline;
mod present;
mod query;

pub use accel::{
    build_blases, build_blases_uncompacted, build_tlas, AccelerationStructure, BlasGeometry, TlasInstance,
};
pub use buffer::Buffer;
pub use commands::Recorder;
pub use device::{list_devices, Device, DeviceInfo, DeviceOptions, DeviceSummary, PresentTarget, ValidationLog};
pub use error::VkError;
pub use graphics::{ComputePipeline, FullscreenPipeline, PixelRect};
pub use image::{ImageLevel, SampledImage, Sampler, SamplerInfo};
pub use overlay::Overlay;
pub use pipeline::{DescriptorLayout, DescriptorSet, PipelineKind, RayTracingPipeline, RayTracingShaders, SbtLayout};
pub use present::{FrameStatus, Presenter, Screenshot};
pub use query::TimestampQueries;

pub use ash::vk::BufferUsageFlags as BufferUsage;
pub use gpu_allocator::MemoryLocation;
