#version 460
// The trace-only kernels (lib/trace_bench.glsl) through ray queries in a compute shader: the
// same rays, the closest hit rebuilt by lib/hit.glsl as the closest-hit shader does.
#define RAY_QUERY_KERNEL 1
#include "common.glsl"
#include "lib/rng.glsl"
#include "lib/sampling.glsl"
#include "lib/environment.glsl"
#include "lib/lights.glsl"
#include "lib/hit.glsl"

#ifdef SOFTWARE_TRAVERSAL
#include "lib/trace_software.glsl"
#else
#include "lib/trace_query.glsl"
#endif
#include "lib/trace_bench.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

void main() {
    if (any(greaterThanEqual(gl_GlobalInvocationID.xy, uvec2(pass.launch_size)))) return;
    trace_kernel(gl_GlobalInvocationID.xy + pass.pixel_offset);
}
