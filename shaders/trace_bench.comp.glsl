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

layout(local_size_x = 8, local_size_y = 8) in;
layout(push_constant, scalar) uniform PassBlock { GpuPassConstants pass; };

#include "lib/trace_bench.glsl"

bool trace_closest(vec3 origin, vec3 direction, out PathPayload hit) {
    rayQueryEXT q;
    rayQueryInitializeEXT(q, tlas, gl_RayFlagsOpaqueEXT, 0xFF, origin, 0.0, direction, RAY_TMAX);
    while (rayQueryProceedEXT(q)) {}
    if (rayQueryGetIntersectionTypeEXT(q, true) == gl_RayQueryCommittedIntersectionNoneEXT) {
        hit.hit = 0u;
        hit.env_radiance = environment_radiance(direction);
        return false;
    }
    hit = surface_hit(uint(rayQueryGetIntersectionInstanceCustomIndexEXT(q, true)),
                      uint(rayQueryGetIntersectionPrimitiveIndexEXT(q, true)),
                      rayQueryGetIntersectionBarycentricsEXT(q, true),
                      rayQueryGetIntersectionObjectToWorldEXT(q, true),
                      rayQueryGetIntersectionWorldToObjectEXT(q, true));
    return true;
}

bool trace_unoccluded(vec3 origin, vec3 direction, float tmax) {
    rayQueryEXT q;
    rayQueryInitializeEXT(q, tlas, gl_RayFlagsTerminateOnFirstHitEXT | gl_RayFlagsOpaqueEXT, 0xFF, origin, 0.0,
                          direction, tmax);
    while (rayQueryProceedEXT(q)) {}
    return rayQueryGetIntersectionTypeEXT(q, true) == gl_RayQueryCommittedIntersectionNoneEXT;
}

void main() {
    trace_kernel(gl_GlobalInvocationID.xy + pass.pixel_offset);
}
