//! Layers 1 and 2 (docs/architecture.md, "Layers"): the core everything else stands on —
//! content hashes, how a setting is declared, the image — and what is shared with the shaders:
//! the host ↔ shader layouts, the CPU twins of the sampling routines, the statistics.

// 1. core
pub mod hash;
pub mod image;
pub mod setting;
// 2. shared with the shaders, sampling, statistics
pub mod gpu_types;
pub mod sampling;
pub mod stats;
