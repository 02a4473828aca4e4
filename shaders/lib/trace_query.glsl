// The ray-query trace backend (compute shaders, RAY_QUERY_KERNEL): the same rays as
// lib/trace_pipeline.glsl, the closest hit rebuilt by lib/hit.glsl and the miss by
// environment_radiance, as the closest-hit and miss shaders do. Needs lib/hit.glsl and
// lib/environment.glsl.
layout(push_constant, scalar) uniform PassBlock { GpuPassConstants pass; };

// Traversal: with alpha-masked geometry (not opaque), each candidate triangle is confirmed
// only where it is solid — what the pipeline's any-hit shader does.
#ifdef FEATURE_ALPHA_MASK
#define TRAVERSE(q)                                                                                          \
    while (rayQueryProceedEXT(q)) {                                                                          \
        if (rayQueryGetIntersectionTypeEXT(q, false) == gl_RayQueryCandidateIntersectionTriangleEXT          \
            && alpha_solid(uint(rayQueryGetIntersectionInstanceCustomIndexEXT(q, false)),                    \
                           uint(rayQueryGetIntersectionPrimitiveIndexEXT(q, false)),                         \
                           rayQueryGetIntersectionBarycentricsEXT(q, false)))                                \
            rayQueryConfirmIntersectionEXT(q);                                                               \
    }
#else
#define TRAVERSE(q) while (rayQueryProceedEXT(q)) {}
#endif

// The closest hit along the ray within tmax (the environment's radiance in `hit` if none).
bool trace_closest(vec3 origin, vec3 direction, float tmax, out GpuPathPayload hit) {
    rayQueryEXT q;
    rayQueryInitializeEXT(q, tlas, TRACE_OPACITY, 0xFF, origin, 0.0, direction, tmax);
    TRAVERSE(q)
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

// Whether nothing lies along the ray before tmax (terminates on the first hit).
bool trace_unoccluded(vec3 origin, vec3 direction, float tmax) {
    rayQueryEXT q;
    rayQueryInitializeEXT(q, tlas, gl_RayFlagsTerminateOnFirstHitEXT | TRACE_OPACITY, 0xFF, origin, 0.0,
                          direction, tmax);
    TRAVERSE(q)
    return rayQueryGetIntersectionTypeEXT(q, true) == gl_RayQueryCommittedIntersectionNoneEXT;
}
