//! Layer 4 (docs/architecture.md, "Layers"): the device — the thin Vulkan layer (the only
//! `unsafe`) and the shader compiler.

pub mod shaders;
pub mod vk;
