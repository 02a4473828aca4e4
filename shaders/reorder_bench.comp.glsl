#version 460
// The ray-reordering measurement (`neelab bench --ceiling`, docs/benchmarks.md "Ray
// reordering"; host side: src/render/renderer/reorder.rs). One wave of incoherent rays — the
// first bounce of S samples per pixel, cosine-distributed at the camera ray's hit, as the
// integrator makes them — is traced twice: in the integrator's order (each invocation a
// pixel tracing its S rays, so a subgroup's lanes hold neighbouring pixels' bounces) and after
// a counting sort by a coherence key (each invocation tracing S consecutive slices of the
// sorted queue, so a subgroup's lanes hold rays of one key). One kernel per define:
//   REORDER_GENERATE        the wave's rays and their keys, in the integrator's order
//   REORDER_HISTOGRAM       count the keys (bins cleared before)
//   REORDER_SCAN            exclusive prefix sum of the bins: each key's first slot (one group)
//   REORDER_SCATTER         every ray to its key's next slot
//   REORDER_TRACE_ORDERED   trace the rays in the integrator's order
//   REORDER_TRACE_SORTED    trace the sorted rays
// Arguments: GpuReorderArgs at pass.kernel_args; keys are the top ARGS.key_bits of the
// REORDER_KEY_BITS-bit key (fewer bins: a cheaper sort, a coarser order). 1-D kernels number
// their invocations i = y·width + x over the launch.
#define RAY_QUERY_KERNEL 1
#include "common.glsl"
#include "lib/rng.glsl"
#include "lib/sampling.glsl"
#include "lib/environment.glsl"
#include "lib/lights.glsl"
#include "lib/hit.glsl"
#include "lib/trace_query.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

layout(buffer_reference, scalar, buffer_reference_align = 8) readonly buffer ReorderArgsRef { GpuReorderArgs a; };
layout(buffer_reference, scalar, buffer_reference_align = 16) buffer QueuedRayBuffer { GpuQueuedRay v[]; };
layout(buffer_reference, scalar, buffer_reference_align = 4) buffer WordBuffer { uint v[]; };

#define ARGS ReorderArgsRef(pass.kernel_args).a
#define NO_KEY ((1u << ARGS.key_bits) - 1u)

// Spreads the low 4 bits of x to every third bit (a Morton code's one axis).
uint spread3(uint x) {
    x &= 0xfu;
    return (x & 1u) | ((x & 2u) << 2u) | ((x & 4u) << 4u) | ((x & 8u) << 6u);
}

// The coherence key of a ray: where it starts (a Morton code of the origin in the scene's
// bounds) and where it goes (the octant of its direction, then the direction within the
// octant as a grid on |x|, |y| of the octahedral map), in the order `kind` says.
uint coherence_key(vec3 origin, vec3 d, uint kind) {
    vec3 cell = clamp((origin - ARGS.bounds_min) / max(ARGS.bounds_extent, vec3(1e-30)), 0.0, 0.999999);
    uvec3 c16 = uvec3(cell * 16.0);
    uint morton12 = spread3(c16.x) | (spread3(c16.y) << 1u) | (spread3(c16.z) << 2u);
    uint octant = (d.x < 0.0 ? 1u : 0u) | (d.y < 0.0 ? 2u : 0u) | (d.z < 0.0 ? 4u : 0u);
    vec3 a = abs(d) / max(abs(d.x) + abs(d.y) + abs(d.z), 1e-30);
    uvec2 q = uvec2(clamp(a.xy, 0.0, 0.999999) * 8.0);
    uint within = q.x | (q.y << 3u);
    if (kind == REORDER_KEY_ORIGIN_FIRST) return (morton12 << 4u) | (octant << 1u) | (within >> 5u);
    // Direction first: octant, 6 bits of direction, the top 7 bits of the 12-bit Morton code.
    return (octant << 13u) | (within << 7u) | (morton12 >> 5u);
}

#ifdef REORDER_SCAN
shared uint run_totals[64];
#endif

uint invocation_index() {
    return gl_GlobalInvocationID.y * pass.launch_size.x + gl_GlobalInvocationID.x;
}

// Traces `r` (tmax 0: none) and returns what the hit was (so the traversal is observable).
uint trace_queued(GpuQueuedRay r) {
    if (!(r.tmax > 0.0)) return 0u;
    GpuPathPayload hit;
    return trace_closest(r.origin, r.direction, r.tmax, hit) ? hit.primitive + 1u : 0u;
}

void main() {
    if (any(greaterThanEqual(gl_GlobalInvocationID.xy, pass.launch_size))) return;
    QueuedRayBuffer rays = QueuedRayBuffer(ARGS.rays);
    QueuedRayBuffer sorted = QueuedRayBuffer(ARGS.sorted);
    WordBuffer keys = WordBuffer(ARGS.keys);
    WordBuffer bins = WordBuffer(ARGS.bins);
    WordBuffer results = WordBuffer(ARGS.results);
    uint pixel_count = frame.width * frame.height;
#if defined(REORDER_GENERATE) || defined(REORDER_TRACE_ORDERED) || defined(REORDER_TRACE_SORTED)
    // One invocation per pixel (or per slot of a slice), ARGS.samples rays each.
    uint p = gl_GlobalInvocationID.y * frame.width + gl_GlobalInvocationID.x;
    uint rays_traced = 0u;
    for (uint s = 0u; s < ARGS.samples; ++s) {
        uint i = s * pixel_count + p;
#if defined(REORDER_GENERATE)
        Rng rng = rng_new(p, s, frame.seed);
        vec2 ndc = (vec2(gl_GlobalInvocationID.xy) + rng_next_2d(rng)) / vec2(frame.width, frame.height) * 2.0 - 1.0;
        vec3 camera_dir = normalize(frame.camera_forward + ndc.x * frame.aspect * frame.tan_half_vfov * frame.camera_right
                                    - ndc.y * frame.tan_half_vfov * frame.camera_up);
        GpuPathPayload hit;
        GpuQueuedRay r;
        r.index = i;
        if (trace_closest(frame.camera_origin, camera_dir, RAY_TMAX, hit)) {
            vec3 ng = dot(hit.geo_normal, camera_dir) < 0.0 ? hit.geo_normal : -hit.geo_normal;
            float pdf;
            vec3 local = sample_cosine_hemisphere(rng_next_2d(rng), pdf);
            r.origin = offset_ray_origin(hit.position, hit.position_error, ng);
            r.direction = frame_to_world(frame_from_normal(ng), local);
            r.tmax = RAY_TMAX;
            keys.v[i] = coherence_key(r.origin, r.direction, ARGS.key_kind) >> (REORDER_KEY_BITS - ARGS.key_bits);
        } else {
            r.origin = frame.camera_origin;
            r.direction = camera_dir;
            r.tmax = 0.0;
            keys.v[i] = NO_KEY;
        }
        rays.v[i] = r;
#elif defined(REORDER_TRACE_ORDERED)
        GpuQueuedRay r = rays.v[i];
        results.v[i] = trace_queued(r);
        rays_traced += r.tmax > 0.0 ? 1u : 0u;
#else
        GpuQueuedRay r = sorted.v[i];
        results.v[i] = trace_queued(r);
        rays_traced += r.tmax > 0.0 ? 1u : 0u;
#endif
    }
    if (rays_traced > 0u) atomicAdd(counters.rays_traced_low, rays_traced);
#elif defined(REORDER_HISTOGRAM)
    uint i = invocation_index();
    if (i < ARGS.ray_count) atomicAdd(bins.v[keys.v[i]], 1u);
#elif defined(REORDER_SCAN)
    // One group of 64: each invocation scans its run of bins, the runs' totals are scanned in
    // shared memory, and each run is rewritten as exclusive prefix sums.
    uint RUN = (1u << ARGS.key_bits) / 64u;
    uint lane = gl_LocalInvocationIndex;
    uint total = 0u;
    for (uint b = lane * RUN; b < (lane + 1u) * RUN; ++b) total += bins.v[b];
    run_totals[lane] = total;
    barrier();
    uint offset = 0u;
    for (uint l = 0u; l < lane; ++l) offset += run_totals[l];
    for (uint b = lane * RUN; b < (lane + 1u) * RUN; ++b) {
        uint count = bins.v[b];
        bins.v[b] = offset;
        offset += count;
    }
#elif defined(REORDER_SCATTER)
    uint i = invocation_index();
    if (i < ARGS.ray_count) sorted.v[atomicAdd(bins.v[keys.v[i]], 1u)] = rays.v[i];
#endif
}
