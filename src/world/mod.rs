//! Layer 3 (docs/architecture.md, "Layers"): what is rendered — scenes and their loaders, the
//! materials with their BSDF twins, the lights with their samplers. No Vulkan.

pub mod lights;
pub mod materials;
pub mod scene;
