// The pipeline trace backend: traceRayEXT with the closest-hit shader (closest_hit.rchit.glsl)
// and the two miss shaders. Supplies trace_closest / trace_unoccluded and `pass` to the
// integrator and the trace-only kernels.
layout(location = PAYLOAD_PATH) rayPayloadEXT GpuPathPayload payload;
layout(location = PAYLOAD_SHADOW) rayPayloadEXT uint shadow_visible;
layout(push_constant, scalar) uniform PassBlock { GpuPassConstants pass; };

// (Ray flags: TRACE_OPACITY in common.glsl; alpha-masked hits go through the any-hit shader.)

// The closest hit along the ray within tmax (the environment's radiance in `hit` if none).
// With `--invocation-reorder` (SHADER_EXECUTION_REORDER) the traversal and the shading are
// split: the hit object is found, the device regroups the threads by it (by the hit shader
// and where it hit), and the closest-hit or miss shader then runs on the regrouped threads
// and fills the payload as traceRayEXT's would: the same ray, the same shaders, the same
// payload. Shadow rays (trace_unoccluded) run no hit shader and are not reordered.
bool trace_closest(vec3 origin, vec3 direction, float tmax, out GpuPathPayload hit) {
#ifdef SHADER_EXECUTION_REORDER
    hitObjectNV hit_object;
    hitObjectTraceRayNV(hit_object, tlas, TRACE_OPACITY, 0xFF, 0, 0, MISS_PATH, origin, 0.0, direction, tmax,
                        PAYLOAD_PATH);
    reorderThreadNV(hit_object);
    hitObjectExecuteShaderNV(hit_object, PAYLOAD_PATH);
#else
    traceRayEXT(tlas, TRACE_OPACITY, 0xFF, 0, 0, MISS_PATH, origin, 0.0, direction, tmax, PAYLOAD_PATH);
#endif
    hit = payload;
    return hit.hit != 0u;
}

// Whether nothing lies along the ray before tmax (terminates on the first hit).
bool trace_unoccluded(vec3 origin, vec3 direction, float tmax) {
    shadow_visible = 0u;
    traceRayEXT(tlas, gl_RayFlagsTerminateOnFirstHitEXT | gl_RayFlagsSkipClosestHitShaderEXT | TRACE_OPACITY,
                0xFF, 0, 0, MISS_SHADOW, origin, 0.0, direction, tmax, PAYLOAD_SHADOW);
    return shadow_visible != 0u;
}
