#version 460
// The trace-only kernels (lib/trace_bench.glsl) through the ray-tracing pipeline.
#include "common.glsl"
#include "lib/rng.glsl"
#include "lib/sampling.glsl"
#include "lib/environment.glsl"
#include "lib/lights.glsl"

#include "lib/trace_pipeline.glsl"
#include "lib/trace_bench.glsl"

void main() {
    trace_kernel(gl_LaunchIDEXT.xy + pass.pixel_offset);
}
