#version 460
// Camera rays and the integrator. One launch = `pass.sample_count` samples per pixel,
// accumulated into `accumulation` (rgb = radiance sum, a = number of finite samples).
//
// Integrators (compile-time, one per pipeline variant):
//   INTEGRATOR_BSDF  pure path tracing: emission counts only when a path hits an emitter
//                    or escapes to the environment.
#include "common.glsl"
#include "lib/rng.glsl"
#include "lib/sampling.glsl"
#include "lib/bsdf.glsl"

layout(location = PAYLOAD_PATH) rayPayloadEXT PathPayload payload;
layout(location = PAYLOAD_SHADOW) rayPayloadEXT uint shadow_visible;
layout(push_constant, scalar) uniform PassBlock { GpuPassConstants pass; };

float max3(vec3 v) { return max(v.x, max(v.y, v.z)); }

vec3 camera_ray_direction(vec2 pixel_position) {
    // Row 0 is the top of the image: +y in NDC goes down the image, so it is −up.
    vec2 ndc = pixel_position / vec2(frame.width, frame.height) * 2.0 - 1.0;
    vec3 d = frame.camera_forward
           + ndc.x * frame.aspect * frame.tan_half_vfov * frame.camera_right
           - ndc.y * frame.tan_half_vfov * frame.camera_up;
    return normalize(d);
}

vec3 trace_path(vec3 origin, vec3 direction, inout Rng rng, inout uint rays) {
    vec3 radiance = vec3(0.0);
    vec3 throughput = vec3(1.0);
    for (uint bounce = 0u;; ++bounce) {
        traceRayEXT(tlas, gl_RayFlagsOpaqueEXT, 0xFF, 0, 0, MISS_PATH, origin, 0.0, direction, RAY_TMAX, PAYLOAD_PATH);
        rays += 1u;

        // --- escaped: environment ---
        if (payload.hit == 0u) {
            radiance += throughput * payload.env_radiance;
            break;
        }

        GpuMaterial material = materials[payload.material];
        vec3 wo = -direction;
        bool front = dot(payload.geo_normal, wo) > 0.0;

        // --- emission found by this ray (front side only) ---
        if (front) radiance += throughput * material.emission;

        // `bounce` scattering events happened so far.
        if (bounce >= frame.max_bounces) break;

        // --- BSDF sampling ---
        vec3 ng = front ? payload.geo_normal : -payload.geo_normal;
        vec3 ns = dot(payload.shading_normal, ng) < 0.0 ? -payload.shading_normal : payload.shading_normal;
        // A shading normal facing away from wo cannot shade this side: use the geometry.
        if (dot(ns, wo) <= 0.0) ns = ng;
        Frame shading = frame_from_normal(ns);
        vec3 wo_local = frame_to_local(shading, wo);
        float u_lobe = rng_next(rng);
        vec2 u_dir = rng_next_2d(rng);
        BsdfSample bs;
        if (!bsdf_sample(material, wo_local, vec3(u_lobe, u_dir), bs)) break;
        vec3 wi = frame_to_world(shading, bs.wi);
        // Shading normals can send rays below the geometric surface: absorb them.
        if (dot(wi, ng) <= 0.0) break;
        throughput *= bs.weight;

        // --- Russian roulette (unbiased: survivors are divided by the survival probability) ---
        if (bounce + 1u >= frame.rr_start_bounce) {
            float q = min(max3(throughput), 0.95);
            if (rng_next(rng) >= q) break;
            throughput /= q;
        }

        origin = offset_ray_origin(payload.position, ng, frame.ray_offset);
        direction = wi;
    }
    return radiance;
}

void main() {
    uvec2 pixel = gl_LaunchIDEXT.xy;
    uint pixel_index = pixel.y * frame.width + pixel.x;
    vec3 sum = vec3(0.0);
    float accepted = 0.0;
    uint nonfinite = 0u;
    uint rays = 0u;
    for (uint s = 0u; s < pass.sample_count; ++s) {
        Rng rng = rng_new(pixel_index, pass.first_sample + s, frame.seed);
        vec2 jitter = rng_next_2d(rng);
        vec3 direction = camera_ray_direction(vec2(pixel) + jitter);
        vec3 l = trace_path(frame.camera_origin, direction, rng, rays);
        // Non-finite samples are dropped and counted, never averaged in silently.
        if (any(isnan(l)) || any(isinf(l))) {
            nonfinite += 1u;
        } else {
            sum += l;
            accepted += 1.0;
        }
    }
    accumulation[pixel_index] += vec4(sum, accepted);
    if (nonfinite > 0u) atomicAdd(counters.nonfinite_samples, nonfinite);
    atomicAdd(counters.rays_traced, rays);
}
