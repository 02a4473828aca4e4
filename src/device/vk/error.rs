use ash::vk;

/// How to get a ray-tracing capable Vulkan driver on Debian (Mesa's lavapipe, on the CPU).
pub const LAVAPIPE_HINT: &str = "To get Mesa's lavapipe (CPU ray tracing, Mesa >= 24.1) on Debian 12:\n  \
     echo 'deb http://deb.debian.org/debian bookworm-backports main' > /etc/apt/sources.list.d/backports.list\n  \
     apt-get update && apt-get install -t bookworm-backports mesa-vulkan-drivers && apt-get install libvulkan1";

/// Errors at the Vulkan boundary.
#[derive(Debug, thiserror::Error)]
pub enum VkError {
    #[error("cannot load the Vulkan loader (libvulkan.so.1): {0}\n{LAVAPIPE_HINT}")]
    Loader(String),
    #[error("no Vulkan device supports ray tracing.\n{0}\n{LAVAPIPE_HINT}")]
    NoRayTracingDevice(String),
    #[error("no ray-tracing device matches --device '{wanted}'. Devices:\n{available}")]
    DeviceNotFound { wanted: String, available: String },
    #[error("the Vulkan validation layer VK_LAYER_KHRONOS_validation is not installed (Debian: apt-get install vulkan-validationlayers)")]
    ValidationLayerMissing,
    #[error("Vulkan error: {0}")]
    Vk(#[from] vk::Result),
    #[error("GPU memory allocation failed: {0}")]
    Alloc(#[from] gpu_allocator::AllocationError),
    #[error("{0}")]
    Usage(String),
}

impl VkError {
    /// True when the machine has no usable device (exit code 2 in the CLI).
    pub fn is_no_device(&self) -> bool {
        matches!(self, VkError::Loader(_) | VkError::NoRayTracingDevice(_) | VkError::DeviceNotFound { .. })
    }
}
