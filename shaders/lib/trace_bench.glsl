// The trace-only kernels of `cargo xtask bench` (the platform's ceiling): a path tracer's rays
// without its shading, one kernel chosen by define, traced through the ray-tracing pipeline
// (trace_bench.rgen.glsl) or ray queries (trace_bench.comp.glsl): a backend,
// lib/trace_pipeline.glsl or lib/trace_query.glsl, included first, supplies
//   bool trace_closest(vec3 origin, vec3 direction, float tmax, out GpuPathPayload hit)
//   bool trace_unoccluded(vec3 origin, vec3 direction, float tmax)
// Every ray is counted (counters.rays_traced_*). Per sample:
//   TRACE_PRIMARY     one camera ray.
//   TRACE_INCOHERENT  a camera ray, then up to max_bounces cosine-distributed bounces.
//   TRACE_SHADOW      a camera ray, then 4 shadow rays from its hit to sampled light points.
//   TRACE_MIS_MIX     a camera ray, then per vertex one shadow ray and one bounce, up to
//                     max_bounces, the path continued by the integrator's Russian roulette
//                     on the surfaces' albedo: the ray mix of `mis` without its shading.
// Needs common.glsl, rng, sampling, environment, lights.

vec3 trace_camera_direction(vec2 pixel_position) {
    vec2 ndc = pixel_position / vec2(frame.width, frame.height) * 2.0 - 1.0;
    return normalize(frame.camera_forward + ndc.x * frame.aspect * frame.tan_half_vfov * frame.camera_right
                     - ndc.y * frame.tan_half_vfov * frame.camera_up);
}

// A shadow ray from the hit towards a sampled light point; returns rays traced (0 or 1).
uint trace_shadow_ray(GpuPathPayload hit, vec3 ng, inout Rng rng) {
    if (frame.light_count == 0u) return 0u;
    float pmf;
    uint index = light_select(rng_next_bits(rng), rng, hit.position, ng, pmf);
    if (index == NO_LIGHT) return 0u;
    LightSample ls;
    if (!sample_light(index, hit.position, rng_next_2d(rng), ls)) return 0u;
    vec3 origin = offset_ray_origin(hit.position, hit.position_error, dot(ls.wi, ng) > 0.0 ? ng : -ng);
    float tmax = RAY_TMAX;
    vec3 dir = ls.wi;
    if (ls.distance < RAY_TMAX) {
        vec3 to_light = ls.point - origin;
        tmax = length(to_light);
        dir = to_light / tmax;
    }
    trace_unoccluded(origin, dir, tmax);
    return 1u;
}

uint trace_kernel_sample(uvec2 pixel, uint sample_index) {
    Rng rng = rng_new(pixel.y * frame.width + pixel.x, sample_index, frame.seed);
    vec3 direction = trace_camera_direction(vec2(pixel) + rng_next_2d(rng));
    vec3 origin = frame.camera_origin;
    GpuPathPayload hit;
    uint rays = 1u;
    bool found = trace_closest(origin, direction, RAY_TMAX, hit);
#if defined(TRACE_PRIMARY)
    return rays;
#else
    vec3 throughput = vec3(1.0);
    for (uint bounce = 0u; found && bounce < max(frame.max_bounces, 1u); ++bounce) {
        vec3 ng = dot(hit.geo_normal, direction) < 0.0 ? hit.geo_normal : -hit.geo_normal;
#if defined(TRACE_SHADOW)
        for (uint k = 0u; k < 4u; ++k) rays += trace_shadow_ray(hit, ng, rng);
        return rays;
#else
#if defined(TRACE_MIS_MIX)
        rays += trace_shadow_ray(hit, ng, rng);
#endif
        float pdf;
        vec3 local = sample_cosine_hemisphere(rng_next_2d(rng), pdf);
        direction = frame_to_world(frame_from_normal(ng), local);
        origin = offset_ray_origin(hit.position, hit.position_error, ng);
#if defined(TRACE_MIS_MIX)
        // The integrator's path lengths: throughput by albedo, its roulette rule.
        GpuMaterial m = material_at(hit.material);
        throughput *= material_albedo(m);
        if (bounce + 1u >= frame.rr_start_bounce) {
            float u_rr = rng_next(rng);
            float q = max(throughput.x, max(throughput.y, throughput.z));
            if (q < 1.0) {
                if (u_rr >= q) break;
                throughput /= q;
            }
        }
#endif
        rays += 1u;
        found = trace_closest(origin, direction, RAY_TMAX, hit);
#endif
    }
    return rays;
#endif
}

void trace_kernel(uvec2 pixel) {
    if (pixel.x >= frame.width || pixel.y >= frame.height) return;
    uint rays = 0u;
    for (uint s = 0u; s < pass.sample_count; ++s) rays += trace_kernel_sample(pixel, pass.first_sample + s);
    uint before = atomicAdd(counters.rays_traced_low, rays);
    if (before + rays < before) atomicAdd(counters.rays_traced_high, 1u);
}
