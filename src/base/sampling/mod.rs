//! Sampling routines: the CPU twins of `shaders/lib/rng.glsl`, `shaders/lib/sampler.glsl` and
//! `shaders/lib/sampling.glsl`.
//!
//! Every technique is a pair (or triple): `sample_*` returns the value *and* its pdf, next to
//! `pdf_*` that evaluates the same pdf for a given value (and `invert_*` where it exists).
//! The measure is in the name: `_area` (per unit area), `_solid_angle` (per steradian).
//! The GLSL versions are line-for-line translations; `tests/shader_twins.rs` runs them on the
//! device and compares.
#![forbid(unsafe_code)]

pub mod chi2;
pub mod frame;
pub mod mis;
pub mod rng;
pub mod sobol;
pub mod spherical_triangle;
pub mod warp;
