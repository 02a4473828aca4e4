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

/// BLAS compaction: the compacted structure of a 100k-triangle heightfield is no larger than
/// the one built (lavapipe reports its build size as the compacted size — its builder sizes
/// exactly — so there it saves nothing; GPU drivers report less), and the golden suite, bit
/// for bit on its blessing device, shows compacted structures trace the same.
#[test]
fn compaction_never_grows_a_blas() {
    use neelab::vk::{build_blases, build_blases_uncompacted, BlasGeometry};
    let device = device();
    let usage = BufferUsage::STORAGE_BUFFER | BufferUsage::ACCELERATION_STRUCTURE_BUILD_INPUT_READ_ONLY_KHR;
    let n = 224usize; // 2 × 223² ≈ 100k triangles
    let positions: Vec<[f32; 3]> = (0..n * n)
        .map(|k| {
            let (i, j) = ((k % n) as f32, (k / n) as f32);
            [i, (i * 0.37).sin() + (j * 0.21).cos(), j]
        })
        .collect();
    let mut indices: Vec<[u32; 3]> = Vec::new();
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let k = (j * n + i) as u32;
            indices.push([k, k + 1, k + n as u32]);
            indices.push([k + 1, k + 1 + n as u32, k + n as u32]);
        }
    }
    let p = Buffer::from_slice(&device, &positions, usage, "positions").unwrap();
    let ix = Buffer::from_slice(&device, &indices, usage, "indices").unwrap();
    let geometry = [BlasGeometry {
        positions: &p,
        vertex_count: positions.len() as u32,
        indices: &ix,
        triangle_count: indices.len() as u32,
        opaque: true,
    }];
    let built = build_blases_uncompacted(&device, &geometry).unwrap();
    let compacted = build_blases(&device, &geometry).unwrap();
    let (a, b) = (built[0].size_bytes(), compacted[0].size_bytes());
    eprintln!("BLAS of {} triangles: {a} bytes built, {b} compacted", indices.len());
    assert!(b <= a && b > 0, "compaction grew the structure: {a} → {b}");
    assert_eq!(device.validation_error_count(), 0);
}
