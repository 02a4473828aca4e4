//! The Vulkan layer's paths that lavapipe would otherwise never take (its memory is all
//! host-visible): staging uploads and downloads, under validation.
mod common;

use common::device;
use neelab::vk::{Buffer, BufferUsage, MemoryLocation};

#[test]
fn staging_upload_and_download_round_trip() {
    let device = device();
    let data: Vec<u32> = (0..10_000u32).map(|i| i.wrapping_mul(2_654_435_761)).collect();
    let mut buffer = Buffer::new(
        &device,
        (data.len() * 4) as u64,
        BufferUsage::STORAGE_BUFFER | BufferUsage::TRANSFER_DST | BufferUsage::TRANSFER_SRC,
        MemoryLocation::GpuOnly,
        "staging test",
    )
    .unwrap();
    buffer.upload_via_staging(&data).unwrap();
    let back: Vec<u32> = buffer.read_via_staging().unwrap();
    assert_eq!(back, data);
    assert_ne!(buffer.address(), 0, "every buffer has a device address");
    assert_eq!(device.validation_error_count(), 0, "{:?}", device.validation().map(|v| v.messages()));
}

#[test]
fn device_reports_ray_tracing_properties() {
    let device = device();
    let info = &device.info;
    assert!(
        info.shader_group_handle_size >= 16 && info.shader_group_base_alignment >= info.shader_group_handle_alignment
    );
    assert!(info.max_ray_recursion_depth >= 1);
    assert!(!info.driver.is_empty() && !info.api_version.is_empty());
}
