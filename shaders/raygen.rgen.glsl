#version 460
// The integrator (lib/integrator.glsl) through the ray-tracing pipeline: traceRayEXT with the
// closest-hit and miss shaders. `--backend query` runs the same source as integrator.comp.glsl.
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

#include "lib/trace_pipeline.glsl"
#include "lib/integrator.glsl"

void main() {
#ifdef RESTIR
    // Launch 1 of a sample: the reservoirs; launch 2: spatial reuse, then the integrator.
    if (pass.restir_phase == RESTIR_PHASE_INITIAL) {
        restir_initial_phase(gl_LaunchIDEXT.xy + pass.pixel_offset);
        return;
    }
    if (pass.restir_phase == RESTIR_PHASE_SPATIAL) restir_spatial(gl_LaunchIDEXT.xy + pass.pixel_offset);
#endif
    integrate_pixel(gl_LaunchIDEXT.xy + pass.pixel_offset);
}
