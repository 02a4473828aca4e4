//! neelab: a Vulkan ray-tracing path tracer built to get next event estimation right.
//!
//! Layers (each its own module; only `vk` contains `unsafe`):
//! - [`vk`]: the thin Vulkan layer (device, memory, acceleration structures, pipelines).
//! - [`gpu_types`]: host ↔ shader shared structs and binding indices (one definition).
//! - [`shaders`]: GLSL sources and their compilation to SPIR-V (glslang) with feature defines.
//! - [`scene`]: OBJ / glTF / TOML loading; [`materials`]: materials and BSDF twins;
//!   [`sampling`]: sampling routines (CPU twins of the shader library).
//! - [`render`]: the progressive renderer over those; [`output`]: EXR / PNG / stats files.
//! - [`view`]: the interactive inspector (window, overlay, probe); [`cli`]: the command line.
//! - [`bench`]: what accuracy costs in time — the measurement and report of `neelab bench`
//!   and `cargo xtask bench`.
// `!(x > 0.0)` is written on purpose throughout: unlike `x <= 0.0` it is true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod bench;
pub mod cli;
pub mod gpu_types;
pub mod hash;
pub mod lights;
pub mod materials;
pub mod output;
pub mod render;
pub mod sampling;
pub mod scene;
pub mod setting;
pub mod shaders;
pub mod stats;
pub mod view;
pub mod vk;
