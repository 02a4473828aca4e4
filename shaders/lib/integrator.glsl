// The integrator, written once for both trace backends (`--backend`): the entry point
// includes a backend first (lib/trace_pipeline.glsl or lib/trace_query.glsl), which supplies
//   bool trace_closest(vec3 origin, vec3 direction, float tmax, out GpuPathPayload hit)
//   bool trace_unoccluded(vec3 origin, vec3 direction, float tmax)
// and the push constant `pass`; its main() calls integrate_pixel.
//
// Camera rays and the integrator. One launch = `pass.sample_count` samples per pixel,
// accumulated into `accumulation` with Welford's method: per pixel [running mean of the
// radiance, finite-sample count] and [M2 (sum of squared deviations), non-finite count].
// Every contribution is also reported to the AOVs (lib/aov.glsl; compiled out when unused).
//
// Integrators (compile-time, one pipeline variant each):
//   INTEGRATOR_BSDF      pure path tracing: emission counts only when a path hits an emitter
//                        or escapes to the environment.
//   INTEGRATOR_NEE       NEE at every non-delta vertex; emission found by BSDF rays is never
//                        counted after the camera vertex (biased: misses mirrored lights).
//   INTEGRATOR_NEE_BSDF  NEE plus all BSDF-found emission, unweighted: double counting, on
//                        purpose, for debugging.
//   INTEGRATOR_MIS       NEE and BSDF sampling combined by MIS (frame.mis_heuristic).
#if defined(INTEGRATOR_NEE) || defined(INTEGRATOR_NEE_BSDF) || defined(INTEGRATOR_MIS)
#define USE_NEE
#endif
// The MIS audit and the probe recompute, at each NEE sample, what the emitter-hit side would
// weigh that direction with.
#if defined(AOV_MIS_AUDIT) || defined(PROBE)
#define NEE_RECORDS_BSDF_SIDE
#endif

#include "lib/path_events.glsl"

float max3(vec3 v) { return max(v.x, max(v.y, v.z)); }

vec3 camera_ray_direction(vec2 pixel_position) {
    // Row 0 is the top of the image: +y in NDC goes down the image, so it is −up.
    vec2 ndc = pixel_position / vec2(frame.width, frame.height) * 2.0 - 1.0;
    vec3 d = frame.camera_forward
           + ndc.x * frame.aspect * frame.tan_half_vfov * frame.camera_right
           - ndc.y * frame.tan_half_vfov * frame.camera_up;
    return normalize(d);
}

// The ray cone's spread: the angle one pixel subtends at the camera (docs/scenes.md "Textures").
float camera_cone_spread() { return 2.0 * frame.tan_half_vfov / float(frame.height); }

// The material at `hit` with its textures applied (at the ray-cone LOD for `cone_width`, the
// cone's width at the hit) and, with a normal map, the mapped shading normal written into
// hit.shading_normal.
GpuMaterial surface_material(inout GpuPathPayload hit, vec3 direction, float cone_width) {
    GpuMaterial m = material_at(hit.material);
#ifdef FEATURE_TEXTURES
    float lod_base = texture_lod_base(cone_width, direction, hit.geo_normal, hit.uv_area_ratio);
    m = resolve_material(m, hit.uv, lod_base);
#ifdef FEATURE_NORMAL_MAPS
    hit.shading_normal = normal_mapped(m, hit.shading_normal, hit.tangent, hit.bitangent, hit.uv, lod_base);
#endif
#endif
    return m;
}

// The geometric normal on the side `wo` arrives from, and the shading normal on that side
// (the geometric one where the shading normal faces away from wo: it cannot shade this side).
void oriented_normals(GpuPathPayload hit, vec3 wo, out vec3 ng, out vec3 ns) {
    ng = dot(hit.geo_normal, wo) > 0.0 ? hit.geo_normal : -hit.geo_normal;
    ns = dot(hit.shading_normal, ng) < 0.0 ? -hit.shading_normal : hit.shading_normal;
    if (dot(ns, wo) <= 0.0) ns = ng;
}

// Weight of emission found by a BSDF-sampled ray after the camera vertex. `light_pdf` is the
// full density NEE would have picked that point or direction with (selection × solid angle).
float bsdf_hit_weight(bool prev_delta, float prev_bsdf_pdf, float light_pdf) {
#if defined(INTEGRATOR_BSDF) || defined(INTEGRATOR_NEE_BSDF)
    return 1.0;
#elif defined(INTEGRATOR_NEE)
    return 0.0;
#else
    // A delta BSDF sample could not have been made by NEE: weight 1.
    return prev_delta ? 1.0 : mis_weight(prev_bsdf_pdf, light_pdf);
#endif
}

// NEE samples at a vertex after `scatterings` scattering events (NEE splitting,
// frame.light_samples at the first frame.light_samples_depth vertices, 0 = all; one after
// them). A vertex ReSTIR shades takes none of these (restir_shade).
uint light_samples_at(uint scatterings) {
    return (frame.light_samples_depth == 0u || scatterings < frame.light_samples_depth) ? frame.light_samples : 1u;
}

#ifdef RESTIR
#include "lib/restir.glsl"
#endif

// The light-selection pmf the emitter-hit weight assumes at the previous vertex (after
// `scatterings` scattering events), times the NEE samples taken there (the multi-sample
// model's n·p): under ReSTIR at the first hit, the proxy of ReSTIR's MIS weights
// (restir_proxy_pmf, one sample); the light sampler's everywhere else.
float previous_vertex_light_pmf(uint light, vec3 p, vec3 n, uint scatterings, bool restir_vertex) {
#ifdef RESTIR
    if (restir_vertex) return restir_proxy_pmf(light, p, n);
#endif
    return float(light_samples_at(scatterings)) * light_pmf(light, p, n);
}

// The densities the emitter-hit side of MIS weighs emission found at y (direction wi from x,
// the previous vertex, normal n, after `scatterings` scattering events) against: the selection
// pmf NEE used there (previous_vertex_light_pmf: n·p under splitting, ReSTIR's proxy at its
// vertex) and the light's solid-angle density (light_sample_pdf_solid_angle) × the debug scale
// (frame.debug_light_pdf_scale: 1, or an error planted on this side for --aov mis_audit).
struct EmitterSideDensity {
    float pmf;
    float pdf_light; // debug scale included
    float pdf;       // pmf · pdf_light: the full density
};

EmitterSideDensity emitter_side_light_pdf(uint light, vec3 x, vec3 n, vec3 y, vec3 wi, uint scatterings,
                                          bool restir_vertex) {
    EmitterSideDensity d;
    float pdf_sa = light_sample_pdf_solid_angle(light, x, y, wi);
    d.pmf = previous_vertex_light_pmf(light, x, n, scatterings, restir_vertex);
    d.pdf_light = pdf_sa * frame.debug_light_pdf_scale;
    d.pdf = d.pmf * pdf_sa * frame.debug_light_pdf_scale;
    return d;
}

#ifdef USE_NEE
#if defined(AOV_SHADOW_CLASS) || defined(PROBE)
// What blocked an occluded shadow ray: a second, closest-hit ray along it finds the nearest
// occluder.
uint classify_shadow_occluder(vec3 origin, vec3 direction, float tmax, uint own_instance, uint own_primitive,
                              GpuLight l, vec3 light_point, float light_distance) {
    GpuPathPayload occluder;
    if (!trace_closest(origin, direction, tmax, occluder)) return SHADOW_HIT_OCCLUDER; // cannot happen: the shadow ray hit something
    if (occluder.instance == own_instance && occluder.primitive == own_primitive) return SHADOW_HIT_OWN_TRIANGLE;
    if (l.kind == LIGHT_TRIANGLE && occluder.instance == l.instance && occluder.primitive == l.primitive) return SHADOW_HIT_LIGHT_TRIANGLE;
    if (light_distance < RAY_TMAX && distance(occluder.position, light_point) <= 2.0 * frame.tmax_epsilon * light_distance)
        return SHADOW_HIT_NEAR_LIGHT;
    return SHADOW_HIT_OCCLUDER;
}
#endif

// Sample `j` of the `n` NEE samples at a non-delta vertex after `scatterings` scattering
// events: f·Le·G·V / (n·p_light), MIS-weighted for INTEGRATOR_MIS as Veach's multi-sample
// model (n light samples and one BSDF sample: the light strategy's density counts n times).
// Returns the weighted contribution (without the path throughput); `e` tells what happened
// (`throughput` only scales what it reports).
vec3 nee_sample(GpuMaterial material, Frame shading, vec3 wo_local, GpuPathPayload hit, vec3 ng, vec3 throughput,
                uint j, uint n, inout PathSampler path_sampler, inout uint rays, inout NeeEvent e) {
    uint u_select = sampler_bits_split(path_sampler, SAMPLER_SLOT_LIGHT_SELECT, j, n);
    vec2 u_light = sampler_2d_split(path_sampler, SAMPLER_SLOT_LIGHT_POINT, j, n);
    if (frame.light_count == 0u) {
        e.status = NEE_NO_LIGHTS;
        return vec3(0.0);
    }
    // --- choose a light for this shading point (the tree reads position and normal) ---
    e.light = light_select(u_select, path_sampler.rng, hit.position, ng, e.pmf);
    if (e.light == NO_LIGHT || !(e.pmf > 0.0)) return vec3(0.0); // status stays NO_LIGHT
    // --- a point (or direction) on it ---
    LightSample ls;
    e.status = PROBE_NEE_SAMPLE_FAILED;
    if (!sample_light(e.light, hit.position, u_light, ls)) return vec3(0.0);
    // The light must lie on the side of the surface the path arrived on.
    e.status = PROBE_NEE_BELOW_SURFACE;
    if (dot(ls.wi, ng) <= 0.0) return vec3(0.0);
    vec3 wi_local = frame_to_local(shading, ls.wi);
    vec3 f = bsdf_eval(material, wo_local, wi_local);
    e.status = PROBE_NEE_BSDF_ZERO;
    if (!(max3(f) > 0.0)) return vec3(0.0);
    e.pdf_light = ls.pdf;
    e.is_delta = ls.is_delta;
    // The light strategy's density in the multi-sample model: n samples of it were taken.
    float light_pdf_n = float(n) * (e.pmf * ls.pdf);
    e.pdf_bsdf = bsdf_pdf_solid_angle(material, wo_local, wi_local);

    // --- MIS weight (delta lights cannot be hit by BSDF sampling: weight 1) ---
#ifdef INTEGRATOR_MIS
    e.weight = ls.is_delta ? 1.0 : mis_weight(light_pdf_n, e.pdf_bsdf);
#else
    e.weight = 1.0;
#endif
#ifdef NEE_RECORDS_BSDF_SIDE
    // The emitter-hit side's weight for this direction, from the densities it would use.
    if (!ls.is_delta) {
        float light_pdf_other = emitter_side_light_pdf(e.light, hit.position, ng, hit.position + ls.wi * ls.distance,
                                                       ls.wi, e.vertex, false).pdf;
        e.weight_bsdf_side = bsdf_hit_weight(false, e.pdf_bsdf, light_pdf_other);
        e.audit = abs(mis_weight(light_pdf_n, e.pdf_bsdf) + mis_weight(e.pdf_bsdf, light_pdf_other) - 1.0);
    }
#endif

    // --- shadow ray (shadow_ray_to_light: the one rule NEE and ReSTIR share) ---
    vec3 origin = offset_ray_origin(hit.position, hit.position_error, ng);
    vec3 shadow_dir;
    float tmax;
    e.status = PROBE_NEE_SAMPLE_FAILED;
    if (!shadow_ray_to_light(light_at(e.light), origin, ls.point, ls.point_error, ls.wi, ls.distance, shadow_dir, tmax))
        return vec3(0.0);
    e.status = PROBE_NEE_TRACED;
    rays += 1u;
    e.visible = trace_unoccluded(origin, shadow_dir, tmax);
    if (!e.visible) {
#if defined(AOV_SHADOW_CLASS) || defined(PROBE)
        rays += 1u;
        e.blocker = classify_shadow_occluder(origin, shadow_dir, tmax, hit.instance, hit.primitive, light_at(e.light),
                                             hit.position + ls.wi * ls.distance, ls.distance);
#endif
        return vec3(0.0);
    }
    vec3 unweighted = f * ls.radiance / light_pdf_n;
    e.contribution = throughput * e.weight * unweighted;
    e.contribution_unweighted = throughput * unweighted;
    return e.weight * unweighted;
}

// One NEE sample, recorded.
vec3 estimate_direct_sample(GpuMaterial material, Frame shading, vec3 wo_local, GpuPathPayload hit, vec3 ng,
                            vec3 throughput, uint scatterings, uint j, uint n, inout PathSampler path_sampler,
                            inout uint rays) {
    NeeEvent e = nee_event(scatterings, j);
    vec3 contribution = nee_sample(material, shading, wo_local, hit, ng, throughput, j, n, path_sampler, rays, e);
    record_nee(e);
    return contribution;
}

// Every NEE sample at a non-delta vertex (light_samples_at), summed.
vec3 estimate_direct(GpuMaterial material, Frame shading, vec3 wo_local, GpuPathPayload hit, vec3 ng,
                     vec3 throughput, uint scatterings, inout PathSampler path_sampler, inout uint rays) {
    uint n = light_samples_at(scatterings);
    vec3 sum = vec3(0.0);
    for (uint j = 0u; j < n; ++j)
        sum += estimate_direct_sample(material, shading, wo_local, hit, ng, throughput, scatterings, j, n, path_sampler, rays);
    return sum;
}
#endif

// The path's previous vertex: what the emitter-hit weight needs to know of where the current
// ray came from and how it was sampled.
struct PathVertex {
    vec3 position;
    // The geometric normal on the side the path arrived: with the position, what a light
    // sampler that depends on the shading point (the tree) was given there.
    vec3 normal;
    float bsdf_pdf;
    bool delta;  // a delta BSDF sample (or the camera): NEE could not have made it
    bool restir; // ReSTIR lit it (restir_shade): weigh against ReSTIR's proxy density
};

// Emission `emitted` (Le) found at vertex `bounce` by the ray that arrived in `direction` — at
// the point y of `light`, or escaping to the environment — weighed by MIS against the NEE at
// the previous vertex that could have made the same sample, recorded; returned with the path
// throughput.
vec3 emitter_hit(uint bounce, uint light, vec3 y, vec3 direction, vec3 emitted, vec3 throughput, PathVertex prev) {
    EmitterHitEvent e = EmitterHitEvent(bounce, light, max3(emitted) > 0.0, 0.0, 0.0, bounce > 0u ? prev.bsdf_pdf : 0.0,
                                        1.0, vec3(0.0), vec3(0.0));
    if (bounce > 0u) {
        float light_pdf = 0.0;
#if defined(INTEGRATOR_MIS) || defined(PROBE)
        if (!prev.delta && light != NO_LIGHT) {
            EmitterSideDensity d = emitter_side_light_pdf(light, prev.position, prev.normal, y, direction, bounce - 1u,
                                                          prev.restir);
            e.pmf = d.pmf;
            e.pdf_light = d.pdf_light;
            light_pdf = d.pdf;
        }
#endif
        e.weight = bsdf_hit_weight(prev.delta, prev.bsdf_pdf, light_pdf);
    }
    vec3 contribution = throughput * emitted;
    e.contribution = e.weight * contribution;
    e.contribution_unweighted = contribution;
    record_emitter_hit(e);
    return e.weight * contribution;
}

// The closest hit of the ray leaving `origin` (ReSTIR's initial phase traced the first one of
// its spatial pass already: same sampler, same jitter; the probe traces its own).
GpuPathPayload trace_path_ray(vec3 origin, vec3 direction, uint bounce, uint pixel_index, inout uint rays) {
    GpuPathPayload hit;
#ifdef RESTIR
    if (bounce == 0u && pass.restir_phase == RESTIR_PHASE_SPATIAL) return restir_primary_hit(pixel_index);
#endif
    trace_closest(origin, direction, RAY_TMAX, hit);
    rays += 1u;
    return hit;
}

// One camera sample's path: emission found by each ray (emitter_hit), NEE at each non-delta
// vertex (estimate_direct, or ReSTIR's sample at the first hit), the BSDF sample that goes on,
// and Russian roulette. Returns the radiance; everything else is reported through the events.
vec3 trace_path(vec3 origin, vec3 direction, uint pixel_index, bool first_sample, inout PathSampler path_sampler,
                inout uint rays) {
    vec3 radiance = vec3(0.0);
    vec3 throughput = vec3(1.0);
    PathVertex prev = PathVertex(origin, vec3(0.0), 0.0, true, false);
    // Product of the η² that transmissions took off the throughput (pbrt-v4's etaScale):
    // Russian roulette judges throughput × eta_scale, so entering glass does not cut paths.
    float eta_scale = 1.0;
    // The ray cone's width at the current ray's origin (0 at the pinhole).
    float cone_width = 0.0;
    for (uint bounce = 0u;; ++bounce) {
        GpuPathPayload hit = trace_path_ray(origin, direction, bounce, pixel_index, rays);
        sampler_start_bounce(path_sampler, bounce);

        // --- escaped: the environment's emission ---
        if (hit.hit == 0u) {
            record_escape_vertex(bounce, first_sample, pixel_index, direction, throughput);
#ifdef FEATURE_ENVIRONMENT
            uint environment = frame.environment_light;
#else
            uint environment = NO_LIGHT; // the scene has none
#endif
            radiance += emitter_hit(bounce, environment, direction, direction, hit.env_radiance, throughput, prev);
            break;
        }

        cone_width += camera_cone_spread() * distance(origin, hit.position);
        GpuMaterial material = surface_material(hit, direction, cone_width);
        vec3 wo = -direction;
        bool front = dot(hit.geo_normal, wo) > 0.0;
        vec3 ng, ns;
        oriented_normals(hit, wo, ng, ns);
#ifdef FEATURE_DIELECTRIC
        // A ray reaching the back of a surface crossed the medium behind it: Beer–Lambert.
        if (!front && max3(material.absorption) > 0.0)
            throughput *= exp(-material.absorption * distance(origin, hit.position));
#endif
        record_surface_vertex(bounce, first_sample, pixel_index, hit, distance(origin, hit.position), material, ns,
                              throughput);

        // --- emitter hit: the surface's emission (front side only) ---
        if (front && max3(material.emission) > 0.0) {
#ifdef FEATURE_EMISSIVE_TRIANGLES
            uint light = hit.light;
#else
            uint light = NO_LIGHT; // the scene has no triangle lights
#endif
            radiance += emitter_hit(bounce, light, hit.position, direction, material.emission, throughput, prev);
        }

        // `bounce` scattering events happened so far.
        if (bounce >= frame.max_bounces) break;

        Frame shading = frame_from_normal(ns);
        vec3 wo_local = frame_to_local(shading, wo);

        // --- emitter sampling (NEE) ---
        bool restir_lit = false;
#ifdef USE_NEE
        if (!material_is_delta(material)) {
#ifdef RESTIR
            if (bounce == 0u) {
                radiance += restir_shade(pixel_index, material, shading, wo_local, rays);
                restir_lit = true;
            } else
#endif
            radiance += throughput * estimate_direct(material, shading, wo_local, hit, ng, throughput, bounce, path_sampler, rays);
        }
#endif

        // --- BSDF sampling ---
        float u_lobe = sampler_1d(path_sampler, SAMPLER_SLOT_LOBE);
        vec2 u_dir = sampler_2d(path_sampler, SAMPLER_SLOT_DIRECTION);
        BsdfSample bs;
        if (!bsdf_sample(material, wo_local, front, vec3(u_lobe, u_dir), bs)) break;
        vec3 wi = frame_to_world(shading, bs.wi);
        // A reflection must leave above the geometric surface and a transmission below it;
        // shading normals can break that: such samples are absorbed.
        bool transmitted = bs.wi.z < 0.0;
        if (transmitted ? dot(wi, ng) >= 0.0 : dot(wi, ng) <= 0.0) break;
        throughput *= bs.weight;
        eta_scale *= bs.eta_scale;
        prev = PathVertex(hit.position, ng, bs.pdf_solid_angle, bs.is_delta, restir_lit);

        // --- Russian roulette (pbrt-v4's rule): only a path whose throughput's largest
        // component (× eta_scale) is below 1 can be cut, and it survives with exactly that
        // probability, so survivors are never amplified above 1 and full-energy paths (albedo
        // 1) go on. The random number is drawn either way: every path uses the same
        // dimensions. ---
        if (bounce + 1u >= frame.rr_start_bounce) {
            float u_rr = sampler_1d(path_sampler, SAMPLER_SLOT_ROULETTE);
            float q = max3(throughput) * eta_scale;
            if (q < 1.0) {
                if (u_rr >= q) break;
                throughput /= q;
            }
        }

        origin = offset_ray_origin(hit.position, hit.position_error, transmitted ? -ng : ng);
        direction = wi;
    }
    return radiance;
}

// Takes `pass.sample_count` samples of one pixel and accumulates them.
void integrate_pixel(uvec2 pixel) {
    uint pixel_index = pixel.y * frame.width + pixel.x;
    vec4 mean_n = accumulation[2u * pixel_index];
    vec4 m2_nonfinite = accumulation[2u * pixel_index + 1u];
    vec3 mean = mean_n.rgb;
    float n = mean_n.w;
    vec3 m2 = m2_nonfinite.rgb;
    uint nonfinite = 0u;
    uint rays = 0u;
    for (uint s = 0u; s < pass.sample_count; ++s) {
        uint sample_index = pass.first_sample + s;
        PathSampler path_sampler = path_sampler_new(pixel_index, sample_index, frame.seed);
        aov_begin_sample();
        probe_begin_sample(s, pass.probe_detail_samples);
        vec2 jitter = sampler_camera(path_sampler);
        vec3 direction = camera_ray_direction(vec2(pixel) + jitter);
        vec3 l = trace_path(frame.camera_origin, direction, pixel_index, sample_index == 0u, path_sampler, rays);
        probe_end_sample(l);
        // Non-finite samples are dropped and counted, never averaged in silently.
        if (any(isnan(l)) || any(isinf(l))) {
            nonfinite += 1u;
        } else {
            // Welford: stable mean and M2 however many samples accumulate.
            n += 1.0;
            vec3 delta = l - mean;
            mean += delta / n;
            m2 += delta * (l - mean);
            aov_commit_sample(pixel_index);
#ifndef PROBE
            // Half 0's own running mean (frame.error_estimate; the sampler made the halves).
            if (frame.error_estimate != 0u && error_estimate_half(sample_index) == 0u) {
                vec4 h = half_accumulation[pixel_index];
                h.w += 1.0;
                h.rgb += (l - h.rgb) / h.w;
                half_accumulation[pixel_index] = h;
            }
#endif
        }
    }
#ifndef PROBE
    // (A probe only looks: it leaves accumulation and counters alone.)
    accumulation[2u * pixel_index] = vec4(mean, n);
    accumulation[2u * pixel_index + 1u] = vec4(m2, m2_nonfinite.w + float(nonfinite));
    if (nonfinite > 0u) atomicAdd(counters.nonfinite_samples, nonfinite);
    // 64-bit count: carry into the high word when the low word wraps.
    uint before = atomicAdd(counters.rays_traced_low, rays);
    if (before + rays < before) atomicAdd(counters.rays_traced_high, 1u);
#endif
}
