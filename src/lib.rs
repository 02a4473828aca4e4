//! neelab: a Vulkan ray-tracing path tracer built to get next event estimation right.
//!
//! Layers, lowest first, each in its folder of src/ (docs/architecture.md, "Layers"; a module
//! uses its own layer and those below, never one above — tests/architecture.rs checks every path; only `vk` contains
//! `unsafe`):
//! 1. core (src/base/): [`hash`] (content hashes), [`setting`] (how a setting is declared, and the
//!    estimator's switches the shaders read), [`image`] (the image every layer passes around).
//! 2. shared with the shaders, sampling, statistics (src/base/): [`gpu_types`] (host ↔ shader structs,
//!    constants and binding indices, one definition), [`sampling`] (CPU twins of the shader
//!    library's sampling routines), [`stats`].
//! 3. scene (src/world/): [`scene`] (OBJ / glTF / TOML loading), [`materials`] (and their BSDF twins),
//!    [`lights`] (the light list, its samplers and the light tree).
//! 4. device (src/device/): [`vk`] (the thin Vulkan layer), [`shaders`] (GLSL → SPIR-V with feature defines).
//! 5. [`render`]: the progressive renderer, its settings and their vocabulary.
//! 6. [`output`]: EXR / PNG / stats files, sample ranges and their merge.
//! 7. frontends (src/frontends/): [`cli`] (the command line), [`bench`] (what accuracy costs in time), [`view`]
//!    (the interactive inspector).
// `!(x > 0.0)` is written on purpose throughout: unlike `x <= 0.0` it is true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

// The folders of src/ are the layers; each module keeps its path at the crate root
// (`crate::scene`, `crate::vk`, …) through these re-exports.
// 1–2. base: core, and what is shared with the shaders
pub mod base;
pub use base::{gpu_types, hash, image, sampling, setting, stats};
// 3. world
pub mod world;
pub use world::{lights, materials, scene};
// 4. device
pub mod device;
pub use device::{shaders, vk};
// 5. render
pub mod render;
// 6. output
pub mod output;
// 7. frontends
pub mod frontends;
pub use frontends::{bench, cli, view};
