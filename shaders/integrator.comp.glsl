#version 460
// The integrator (lib/integrator.glsl) through ray queries in a compute shader
// (`--backend query`): the same source as raygen.rgen.glsl, the closest hit rebuilt by
// lib/hit.glsl exactly as the closest-hit shader builds it.
#define RAY_QUERY_KERNEL 1
#include "common.glsl"
#include "lib/rng.glsl"
#include "lib/sampler.glsl"
#include "lib/sampling.glsl"
#include "lib/bsdf.glsl"
#include "lib/environment.glsl"
#include "lib/lights.glsl"
#include "lib/mis.glsl"
#include "lib/aov.glsl"
#include "lib/probe.glsl"

#include "lib/hit.glsl"
#ifdef SOFTWARE_TRAVERSAL
#include "lib/trace_software.glsl"
#else
#include "lib/trace_query.glsl"
#endif
#include "lib/integrator.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

void main() {
    // The dispatch rounds up to whole 8×8 groups: skip the pixels past the launch.
    if (any(greaterThanEqual(gl_GlobalInvocationID.xy, uvec2(pass.launch_size)))) return;
#ifdef RESTIR
    // Launch 1 of a sample: the reservoirs; launch 2: spatial reuse, then the integrator.
    if (pass.restir_phase == RESTIR_PHASE_INITIAL) {
        restir_initial_phase(gl_GlobalInvocationID.xy + pass.pixel_offset);
        return;
    }
    if (pass.restir_phase == RESTIR_PHASE_SPATIAL) restir_spatial(gl_GlobalInvocationID.xy + pass.pixel_offset);
#endif
    integrate_pixel(gl_GlobalInvocationID.xy + pass.pixel_offset);
}
