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
    GpuMaterial m = materials[hit.material];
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
// Returns the weighted contribution (without the path throughput) and reports it, scaled by
// `throughput`, to the AOVs; the probe records sample 0 at its vertex.
vec3 estimate_direct_sample(GpuMaterial material, Frame shading, vec3 wo_local, GpuPathPayload hit, vec3 ng,
                            vec3 throughput, uint scatterings, uint j, uint n, inout PathSampler path_sampler,
                            inout uint rays) {
    uint u_select = sampler_bits_split(path_sampler, SAMPLER_SLOT_LIGHT_SELECT, j, n);
    vec2 u_light = sampler_2d_split(path_sampler, SAMPLER_SLOT_LIGHT_POINT, j, n);
    // The probe's vertex record holds sample 0; the others count in its per-light statistics.
    uint probe_at = j == 0u ? scatterings : PROBE_MAX_VERTICES;
    if (frame.light_count == 0u) return vec3(0.0);
    float pmf;
    // The light is chosen for this shading point (the tree reads position and normal).
    uint index = light_select(u_select, path_sampler.rng, hit.position, ng, pmf);
    if (index == NO_LIGHT || !(pmf > 0.0)) {
        probe_nee_rejected(probe_at, index, pmf, PROBE_NEE_NO_LIGHT);
        return vec3(0.0);
    }
    if (scatterings == 0u && j == 0u) aov_light_id(index);
#ifdef LIGHT_STATS
    atomicAdd(light_stats[index].selections, 1u);
#endif
    probe_nee_selected(index);
    LightSample ls;
    if (!sample_light(index, hit.position, u_light, ls)) {
        probe_nee_rejected(probe_at, index, pmf, PROBE_NEE_SAMPLE_FAILED);
        return vec3(0.0);
    }
    // The light must lie on the side of the surface the path arrived on.
    if (dot(ls.wi, ng) <= 0.0) {
        probe_nee_rejected(probe_at, index, pmf, PROBE_NEE_BELOW_SURFACE);
        return vec3(0.0);
    }
    vec3 wi_local = frame_to_local(shading, ls.wi);
    vec3 f = bsdf_eval(material, wo_local, wi_local);
    if (!(max3(f) > 0.0)) {
        probe_nee_rejected(probe_at, index, pmf, PROBE_NEE_BSDF_ZERO);
        return vec3(0.0);
    }
    float light_pdf = pmf * ls.pdf;
    // The light strategy's density in the multi-sample model: n samples of it were taken.
    float light_pdf_n = float(n) * light_pdf;
    float bsdf_pdf = bsdf_pdf_solid_angle(material, wo_local, wi_local);

    // --- MIS weight (delta lights cannot be hit by BSDF sampling: weight 1) ---
#ifdef INTEGRATOR_MIS
    float w = ls.is_delta ? 1.0 : mis_weight(light_pdf_n, bsdf_pdf);
#else
    float w = 1.0;
#endif
    // --- MIS audit: recompute both weights the way the BSDF-hit side would ---
    float audit = -1.0;
#ifdef AOV_MIS_AUDIT
    if (!ls.is_delta) {
        GpuLight l = lights[index];
        float light_pdf_other = float(n) * frame.debug_light_pdf_scale * light_pmf(index, hit.position, ng) * (l.kind == LIGHT_TRIANGLE
            ? triangle_light_pdf_solid_angle(l, hit.position, hit.position + ls.wi * ls.distance)
            : environment_pdf_solid_angle(ls.wi));
        audit = abs(mis_weight(light_pdf_n, bsdf_pdf) + mis_weight(bsdf_pdf, light_pdf_other) - 1.0);
    }
#endif

    // --- shadow ray (shadow_ray_to_light: the one rule NEE and ReSTIR share) ---
    vec3 origin = offset_ray_origin(hit.position, hit.position_error, ng);
    vec3 shadow_dir;
    float tmax;
    if (!shadow_ray_to_light(lights[index], origin, ls.point, ls.point_error, ls.wi, ls.distance, shadow_dir, tmax)) {
        probe_nee_rejected(probe_at, index, pmf, PROBE_NEE_SAMPLE_FAILED);
        return vec3(0.0);
    }
    rays += 1u;
    bool visible = trace_unoccluded(origin, shadow_dir, tmax);
    aov_nee_event(w, audit, pmf, ls.pdf, visible);
#ifdef PROBE
    // The weight the BSDF-hit side gives this direction, from the pdfs it would use.
    float probe_w_bsdf_side = 0.0;
    if (!ls.is_delta) {
        GpuLight pl = lights[index];
        float pdf_other = float(n) * frame.debug_light_pdf_scale * light_pmf(index, hit.position, ng) * (pl.kind == LIGHT_TRIANGLE
            ? triangle_light_pdf_solid_angle(pl, hit.position, hit.position + ls.wi * ls.distance)
            : environment_pdf_solid_angle(ls.wi));
        probe_w_bsdf_side = bsdf_hit_weight(false, bsdf_pdf, pdf_other);
    }
#endif
    if (!visible) {
#if defined(AOV_SHADOW_CLASS) || defined(PROBE)
        rays += 1u;
        uint blocker = classify_shadow_occluder(origin, shadow_dir, tmax, hit.instance, hit.primitive, lights[index],
                                                hit.position + ls.wi * ls.distance, ls.distance);
        aov_shadow_class(blocker);
#endif
#ifdef PROBE
        probe_nee_traced(probe_at, index, pmf, ls.pdf, bsdf_pdf, w, probe_w_bsdf_side, ls.is_delta, false, blocker,
                         vec3(0.0), vec3(0.0));
#endif
        return vec3(0.0);
    }
    vec3 unweighted = f * ls.radiance / light_pdf_n;
    aov_contribution(TECH_NEE, scatterings + 1u, throughput * w * unweighted, throughput * unweighted);
#ifdef PROBE
    probe_nee_traced(probe_at, index, pmf, ls.pdf, bsdf_pdf, w, probe_w_bsdf_side, ls.is_delta, true,
                     SHADOW_HIT_OCCLUDER, throughput * w * unweighted, throughput * unweighted);
#endif
#ifdef LIGHT_STATS
    const vec3 lum = vec3(0.2126, 0.7152, 0.0722);
    atomicAdd(light_stats[index].unoccluded, 1u);
    atomicAdd(light_stats[index].contribution, dot(lum, throughput * w * unweighted));
    atomicAdd(light_stats[index].contribution_unweighted, dot(lum, throughput * unweighted));
#endif
    return w * unweighted;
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

vec3 trace_path(vec3 origin, vec3 direction, uint pixel_index, bool first_sample, inout PathSampler path_sampler,
                inout uint rays) {
    vec3 radiance = vec3(0.0);
    vec3 throughput = vec3(1.0);
    // The vertex the current ray left and how it was sampled (for the emitter-hit weight).
    vec3 prev_position = origin;
    // The geometric normal (on the side the path arrived) of the previous vertex: with its
    // position, what a light sampler that depends on the shading point (the tree) was given there.
    vec3 prev_normal = vec3(0.0);
    // ReSTIR lit the first hit: emission its BSDF ray finds is weighted against ReSTIR's
    // proxy density (restir_shade), not against NEE's.
    bool restir_at_first_hit = false;
    float prev_bsdf_pdf = 0.0;
    bool prev_delta = true;
    // Product of the η² that transmissions took off the throughput (pbrt-v4's etaScale):
    // Russian roulette judges throughput × eta_scale, so entering glass does not cut paths.
    float eta_scale = 1.0;
    // The ray cone's width at the current ray's origin (0 at the pinhole).
    float cone_width = 0.0;
    for (uint bounce = 0u;; ++bounce) {
        GpuPathPayload hit;
#ifdef RESTIR
        // ReSTIR's initial phase traced this sample's camera ray (same sampler, same jitter)
        // and kept what it found; the probe (phase SHADE) traces its own.
        if (bounce == 0u && pass.restir_phase == RESTIR_PHASE_SPATIAL) {
            hit = restir_primary_hit(pixel_index);
        } else
#endif
        {
            trace_closest(origin, direction, RAY_TMAX, hit);
            rays += 1u;
        }
        sampler_start_bounce(path_sampler, bounce);

        // --- escaped: environment found by this ray ---
        if (hit.hit == 0u) {
            if (bounce == 0u && first_sample) aov_first_hit(pixel_index, false, vec3(0.0), vec3(0.0), 0.0, vec3(0.0), 0u, 0u);
            float w = 1.0;
            if (bounce > 0u) {
                float light_pdf = 0.0;
#if defined(INTEGRATOR_MIS) && defined(FEATURE_ENVIRONMENT)
                if (!prev_delta && frame.environment_light != NO_LIGHT)
                    light_pdf = previous_vertex_light_pmf(frame.environment_light, prev_position, prev_normal, bounce - 1u, restir_at_first_hit && bounce == 1u)
                              * environment_pdf_solid_angle(direction) * frame.debug_light_pdf_scale;
#endif
                w = bsdf_hit_weight(prev_delta, prev_bsdf_pdf, light_pdf);
            }
            vec3 contribution = throughput * hit.env_radiance;
            aov_contribution(bounce == 0u ? TECH_CAMERA : TECH_BSDF_HIT, bounce, w * contribution, contribution);
#ifdef PROBE
            probe_vertex(bounce, false, direction, NO_MATERIAL, throughput);
            if (max3(hit.env_radiance) > 0.0) {
                float pmf = 0.0, pdf = 0.0;
                if (bounce > 0u && !prev_delta && frame.environment_light != NO_LIGHT) {
                    pmf = previous_vertex_light_pmf(frame.environment_light, prev_position, prev_normal, bounce - 1u, restir_at_first_hit && bounce == 1u);
                    pdf = environment_pdf_solid_angle(direction) * frame.debug_light_pdf_scale;
                }
                probe_emitter_hit(bounce, frame.environment_light, pmf, pdf, bounce > 0u ? prev_bsdf_pdf : 0.0, w,
                                  w * contribution, contribution);
            }
#endif
            radiance += w * contribution;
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
        probe_vertex(bounce, true, hit.position, hit.material, throughput);
        if (bounce == 0u && first_sample) {
            aov_first_hit(pixel_index, true, material_albedo(material), ns, distance(origin, hit.position), hit.position, hit.primitive, hit.material);
        }

        // --- emitter hit: emission found by this ray (front side only) ---
        if (front && max3(material.emission) > 0.0) {
            float w = 1.0;
            if (bounce > 0u) {
                float light_pdf = 0.0;
#if defined(INTEGRATOR_MIS) && defined(FEATURE_EMISSIVE_TRIANGLES)
                if (!prev_delta && hit.light != NO_LIGHT)
                    light_pdf = previous_vertex_light_pmf(hit.light, prev_position, prev_normal, bounce - 1u, restir_at_first_hit && bounce == 1u)
                              * triangle_light_pdf_solid_angle(lights[hit.light], prev_position, hit.position)
                              * frame.debug_light_pdf_scale;
#endif
                w = bsdf_hit_weight(prev_delta, prev_bsdf_pdf, light_pdf);
            }
            vec3 contribution = throughput * material.emission;
            aov_contribution(bounce == 0u ? TECH_CAMERA : TECH_BSDF_HIT, bounce, w * contribution, contribution);
#ifdef PROBE
            {
                float pmf = 0.0, pdf = 0.0;
                if (bounce > 0u && !prev_delta && hit.light != NO_LIGHT) {
                    pmf = previous_vertex_light_pmf(hit.light, prev_position, prev_normal, bounce - 1u, restir_at_first_hit && bounce == 1u);
                    pdf = triangle_light_pdf_solid_angle(lights[hit.light], prev_position, hit.position) * frame.debug_light_pdf_scale;
                }
                probe_emitter_hit(bounce, hit.light, pmf, pdf, bounce > 0u ? prev_bsdf_pdf : 0.0, w, w * contribution,
                                  contribution);
            }
#endif
            radiance += w * contribution;
        }

        // `bounce` scattering events happened so far.
        if (bounce >= frame.max_bounces) break;

        Frame shading = frame_from_normal(ns);
        vec3 wo_local = frame_to_local(shading, wo);

        // --- emitter sampling (NEE) ---
#ifdef USE_NEE
        if (!material_is_delta(material)) {
#ifdef RESTIR
            if (bounce == 0u) {
                radiance += restir_shade(pixel_index, material, shading, wo_local, rays);
                restir_at_first_hit = true;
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
        prev_position = hit.position;
        prev_normal = ng;
        prev_bsdf_pdf = bs.pdf_solid_angle;
        prev_delta = bs.is_delta;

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
