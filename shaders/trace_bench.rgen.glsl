#version 460
// The trace-only kernels (lib/trace_bench.glsl) through the ray-tracing pipeline.
#include "common.glsl"
#include "lib/rng.glsl"
#include "lib/sampling.glsl"
#include "lib/environment.glsl"
#include "lib/lights.glsl"

layout(location = PAYLOAD_PATH) rayPayloadEXT PathPayload payload;
layout(location = PAYLOAD_SHADOW) rayPayloadEXT uint shadow_visible;
layout(push_constant, scalar) uniform PassBlock { GpuPassConstants pass; };

#include "lib/trace_bench.glsl"

bool trace_closest(vec3 origin, vec3 direction, out PathPayload hit) {
    traceRayEXT(tlas, gl_RayFlagsOpaqueEXT, 0xFF, 0, 0, MISS_PATH, origin, 0.0, direction, RAY_TMAX, PAYLOAD_PATH);
    hit = payload;
    return hit.hit != 0u;
}

bool trace_unoccluded(vec3 origin, vec3 direction, float tmax) {
    shadow_visible = 0u;
    traceRayEXT(tlas, gl_RayFlagsTerminateOnFirstHitEXT | gl_RayFlagsSkipClosestHitShaderEXT | gl_RayFlagsOpaqueEXT,
                0xFF, 0, 0, MISS_SHADOW, origin, 0.0, direction, tmax, PAYLOAD_SHADOW);
    return shadow_visible != 0u;
}

void main() {
    trace_kernel(gl_LaunchIDEXT.xy + pass.pixel_offset);
}
