// ReSTIR DI at primary hits (`--light-sampler restir`; Bitterli et al. 2020, "Spatiotemporal
// reservoir resampling for real-time ray tracing with dynamic direct lighting"). Included by
// lib/integrator.glsl in RESTIR variants. Per sample, two launches over the whole image:
//   RESTIR_PHASE_INITIAL   the integrator's camera ray for this sample (its hit stored for the
//                          integrator, which does not trace it again), M candidates from
//                          frame.restir_source resampled by weighted reservoir sampling with
//                          target p̂ = luminance of the unshadowed integrand, then one shadow
//                          ray: an occluded winner gets W = 0 (visibility reuse); then temporal
//                          reuse: combined with the previous sample's final reservoir at the
//                          pixel (M clamped to frame.restir_history × M; dropped at every chain
//                          start) — the pixel's own data only, so no barrier is needed before it;
//                          the first sample after a camera move instead reads the history where
//                          the old camera saw its hit (restir_reproject; nothing writes the
//                          history plane in this launch)
//   RESTIR_PHASE_SPATIAL   combined with k neighbours within a radius whose surface is similar
//                          (their initial phase must be complete: the launch boundary), then the
//                          integrator in the same invocation: at the first hit, F(y) · W instead
//                          of NEE (W > 0 only for samples the surface sees: V = 1 is known)
//   RESTIR_PHASE_SHADE     the integrator alone, on the last pass's reservoirs (the probe)
// Samples live in the light's own measure, the one every pixel shares: points on triangle
// lights (area: F includes cos θ_light / d²), directions for the environment (solid angle),
// the light itself for point, spot and directional lights. W estimates 1 / p(y) there.
// Unbiased mode: only the combined reservoirs whose surface sees y with p̂ > 0 count (one shadow
// ray each), weighted by frame.restir_weights: 1/Z (Z = their M) or the balance heuristic over
// their targets; biased mode: 1/M.
// frame.restir_visibility SHADING: no shadow ray in any phase above (no visibility reuse: every
// reservoir's support is its unshadowed target's, so "could have produced y" is p̂_i(y) > 0
// alone); the integrator traces the shaded sample's shadow ray.

layout(buffer_reference, scalar, buffer_reference_align = 16) buffer ReservoirBuffer { GpuReservoir r[]; };
#define reservoirs ReservoirBuffer(frame.reservoirs).r
layout(buffer_reference, scalar, buffer_reference_align = 4) buffer PrimaryHitBuffer { GpuPathPayload h[]; };
#define restir_primary_hits PrimaryHitBuffer(frame.primary_hits).h

// The three planes: initial (rewritten in place by the temporal phase), spatial (shaded), history.
uint restir_slot(uint plane, uint pixel_index) { return plane * frame.width * frame.height + pixel_index; }

float restir_luminance(vec3 c) { return dot(c, vec3(0.2126, 0.7152, 0.0722)); }

GpuReservoir restir_empty() {
    GpuReservoir r;
    r.y = vec3(0.0);
    r.light = NO_LIGHT;
    r.w_sum = 0.0;
    r.m = 0.0;
    r.w = 0.0;
    r.target = 0.0;
    r.position = vec3(0.0);
    r.material = NO_MATERIAL;
    r.normal = vec3(0.0, 0.0, 1.0);
    r.depth = 0.0;
    r.shading_normal = vec3(0.0, 0.0, 1.0);
    r._reserved0 = 0u;
    r.wo = vec3(0.0, 0.0, 1.0);
    r._reserved1 = 0u;
    r.position_error = vec3(0.0);
    r._reserved2 = 0u;
    r.base_color = vec3(0.0);
    r.alpha = 1.0;
    r.metallic = 0.0;
    r._reserved3 = uvec3(0u);
    return r;
}

// What the BSDF side of the integrand needs of reservoir r's surface: read and built once for
// the many light samples evaluated there (the initial candidates, the inputs of a combination).
struct RestirSurface {
    // Its material with the textured parameters the reservoir stored.
    GpuMaterial material;
    Frame shading;
    vec3 wo_local;
    vec3 position;
    vec3 normal;
    // False: no usable surface (NO_MATERIAL); every integrand there is 0.
    bool valid;
};

RestirSurface restir_surface(GpuReservoir r) {
    RestirSurface s;
    s.valid = r.material != NO_MATERIAL;
    s.position = r.position;
    s.normal = r.normal;
    s.shading = frame_from_normal(r.shading_normal);
    s.wo_local = frame_to_local(s.shading, r.wo);
    if (s.valid) {
        s.material = material_at(r.material);
        s.material.base_color = r.base_color;
        s.material.alpha = r.alpha;
        s.material.metallic = r.metallic;
    }
    return s;
}

// The direction `wi` from p towards light l's sample y, the distance `dist` and its square
// `dist2` (RAY_TMAX and 1 for infinite lights); false where y is p itself.
bool restir_light_direction(GpuLight l, vec3 p, vec3 y, out vec3 wi, out float dist, out float dist2) {
    wi = vec3(0.0, 0.0, 1.0);
    dist = RAY_TMAX;
    dist2 = 1.0;
    if (l.kind == LIGHT_TRIANGLE || l.kind == LIGHT_POINT || l.kind == LIGHT_SPOT) {
        vec3 d = (l.kind == LIGHT_TRIANGLE ? y : l.p0) - p;
        float d2 = dot(d, d);
        if (!(d2 > 0.0)) return false;
        dist2 = d2;
        dist = sqrt(d2);
        wi = d / dist;
    } else if (l.kind == LIGHT_DIRECTIONAL) {
        wi = -l.normal;
    } else {
        wi = y;
    }
    return true;
}

// The unshadowed NEE integrand at surface `surf` for sample y of light l (RGB, in the light's
// measure), 0 where the light is behind the light or the surface; `wi` and `dist` are the
// shadow ray's direction and length (RAY_TMAX for infinite lights).
vec3 restir_integrand_at(RestirSurface surf, GpuLight l, vec3 y, out vec3 wi, out float dist) {
    float dist2;
    if (!surf.valid || !restir_light_direction(l, surf.position, y, wi, dist, dist2)) return vec3(0.0);
    vec3 radiance;
    float g = 1.0;
    if (l.kind == LIGHT_TRIANGLE) {
        float cos_light = dot(l.normal, -wi);
        if (cos_light <= 0.0) return vec3(0.0); // one-sided: the back gives nothing
        radiance = triangle_light_radiance(l, y);
        g = cos_light / dist2;
    } else if (l.kind == LIGHT_POINT || l.kind == LIGHT_SPOT) {
        radiance = l.emission;
        g = 1.0 / dist2;
        if (l.kind == LIGHT_SPOT) g *= spot_attenuation(dot(l.normal, -wi), l.cos_inner, l.cos_outer);
    } else if (l.kind == LIGHT_DIRECTIONAL) {
        radiance = l.emission;
    } else {
        radiance = environment_radiance(wi);
    }
    if (dot(wi, surf.normal) <= 0.0) return vec3(0.0);
    vec3 f = bsdf_eval(surf.material, surf.wo_local, frame_to_local(surf.shading, wi));
    return f * radiance * g;
}

// restir_integrand_at for reservoir r's surface and light index `light` (NO_LIGHT: 0).
vec3 restir_integrand(GpuReservoir r, uint light, vec3 y, out vec3 wi, out float dist) {
    wi = vec3(0.0, 0.0, 1.0);
    dist = RAY_TMAX;
    if (light == NO_LIGHT || r.material == NO_MATERIAL) return vec3(0.0);
    return restir_integrand_at(restir_surface(r), light_at(light), y, wi, dist);
}

// The target p̂: luminance of the unshadowed integrand, for light l already read.
float restir_target_of(RestirSurface surf, GpuLight l, vec3 y) {
    vec3 wi;
    float dist;
    return restir_luminance(restir_integrand_at(surf, l, y, wi, dist));
}

float restir_target_at(RestirSurface surf, uint light, vec3 y) {
    return light == NO_LIGHT ? 0.0 : restir_target_of(surf, light_at(light), y);
}

float restir_target(GpuReservoir r, uint light, vec3 y) { return restir_target_at(restir_surface(r), light, y); }

// Whether light sample y is unoccluded from r's surface (the shadow ray NEE would trace).
bool restir_visible(GpuReservoir r, uint light, vec3 y, inout uint rays) {
    GpuLight l = light_at(light);
    vec3 wi;
    float dist, dist2;
    restir_light_direction(l, r.position, y, wi, dist, dist2);
    vec3 origin = offset_ray_origin(r.position, r.position_error, r.normal);
    vec3 target = l.kind == LIGHT_TRIANGLE ? y : l.p0;
    vec3 dir;
    float tmax;
    if (!shadow_ray_to_light(l, origin, target, triangle_point_error(l), wi, dist, dir, tmax)) return false;
    rays += 1u;
    return trace_unoccluded(origin, dir, tmax);
}

// A candidate's light from frame.restir_source (whatever frame.light_sampler, the later
// vertices' sampler, says), with its pmf; pmf 0 where the tree reaches a dead end. The tree is
// given the surface's position and geometric normal, as at every other vertex.
uint restir_select_candidate_light(inout Rng rng, vec3 p, vec3 n, out float pmf) {
    uint light = light_select_with(frame.restir_source, rng_next_bits(rng), rng, p, n, pmf);
    if (light == NO_LIGHT) pmf = 0.0;
    return light == NO_LIGHT ? 0u : light;
}

// A candidate: light `light` (chosen with pmf) and a sample y on it, with its source density
// in the light's measure. Triangle points by area, whatever --triangle-sampling says (the
// reuse needs the area measure).
bool restir_sample_candidate(GpuLight l, float pmf, vec2 u, out vec3 y, out float p_source) {
    y = l.p0;
    p_source = pmf;
    if (l.kind == LIGHT_TRIANGLE) {
        vec2 bary;
        float pdf_area;
        y = sample_triangle_area(u, l.p0, l.p1, l.p2, bary, pdf_area);
        p_source = pmf * pdf_area;
    } else if (l.kind == LIGHT_DIRECTIONAL) {
        y = -l.normal;
    } else if (l.kind == LIGHT_ENVIRONMENT) {
        float pdf_sa;
        y = sample_environment(u, pdf_sa);
        p_source = pmf * pdf_sa;
    }
    return p_source > 0.0;
}

// Weighted reservoir sampling: keeps (light, y) with probability w / w_sum; true if it did.
bool restir_update(inout GpuReservoir r, uint light, vec3 y, float target, float w, float m, float u) {
    r.w_sum += w;
    r.m += m;
    if (w > 0.0 && u * r.w_sum < w) {
        r.light = light;
        r.y = y;
        r.target = target;
        return true;
    }
    return false;
}

// Whether reservoir n's surface is like one with geometric normal `normal` at camera distance
// `depth` (Bitterli: normals within 25°, depths within 10 %).
bool restir_similar_at(vec3 normal, float depth, GpuReservoir n) {
    return n.material != NO_MATERIAL && dot(normal, n.normal) > 0.906 && abs(n.depth - depth) <= 0.1 * depth;
}

// Whether neighbour n's surface is like q's.
bool restir_similar(GpuReservoir q, GpuReservoir n) { return restir_similar_at(q.normal, q.depth, n); }

// Whether `sample_index` starts a chain: every frame.restir_chain samples, counted from where
// sample 0 sits in its chain (frame.restir_chain_offset: a camera move carries a chain on).
bool restir_chain_start(uint sample_index) {
    return (sample_index + frame.restir_chain_offset) % frame.restir_chain == 0u;
}

// The pixel in which the history camera (the camera before the last move) saw point x, and
// x's distance from that camera; false where x was behind it or outside its image. The
// inverse of camera_ray_direction for the history camera (same aspect and resolution).
bool restir_reproject(vec3 x, out uint pixel_index, out float depth) {
    pixel_index = 0u;
    vec3 d = x - frame.history_camera_origin;
    depth = length(d);
    float z = dot(d, frame.history_camera_forward);
    if (!(z > 0.0)) return false;
    vec2 ndc = vec2(dot(d, frame.history_camera_right) / (z * frame.aspect * frame.history_tan_half_vfov),
                    -dot(d, frame.history_camera_up) / (z * frame.history_tan_half_vfov));
    vec2 p = (ndc + 1.0) * 0.5 * vec2(frame.width, frame.height);
    if (!(all(greaterThanEqual(p, vec2(0.0))) && all(lessThan(p, vec2(frame.width, frame.height))))) return false;
    uvec2 pixel = min(uvec2(p), uvec2(frame.width - 1u, frame.height - 1u));
    pixel_index = pixel.y * frame.width + pixel.x;
    return true;
}

// Combines `count` reservoirs into one for inputs[0]'s surface (Bitterli Alg. 4, and Alg. 6's
// 1/Z in the unbiased mode).
GpuReservoir restir_combine(GpuReservoir inputs[RESTIR_MAX_NEIGHBOURS + 1u], uint count, inout Rng rng, inout uint rays) {
    GpuReservoir s = inputs[0];
    s.light = NO_LIGHT;
    s.w_sum = 0.0;
    s.m = 0.0;
    s.w = 0.0;
    s.target = 0.0;
    // The input whose sample won: it holds W > 0, so its own surface sees the sample (below).
    uint winner = 0u;
    RestirSurface here = restir_surface(s);
    for (uint i = 0u; i < count; ++i) {
        GpuReservoir r = inputs[i];
        float target_here = (r.light != NO_LIGHT && r.w > 0.0) ? restir_target_at(here, r.light, r.y) : 0.0;
        if (restir_update(s, r.light, r.y, target_here, target_here * r.w * r.m, r.m, rng_next(rng))) winner = i;
    }
    if (s.light == NO_LIGHT || !(s.target > 0.0)) {
        s.light = NO_LIGHT;
        return s;
    }
    // Every reservoir holds only samples its own surface sees (an occluded one gets W = 0,
    // as the initial phase does): so "could reservoir i have produced y" is exactly "p̂_i(y) > 0
    // and y visible from i", the test Z makes. (Without this, a reservoir that inherited an
    // occluded y from a neighbour passes it on as history with W > 0, Z misses its M, and the
    // image comes out brighter: +4.5 % here before the fix.)
    // (The winner's own visibility is known: no ray for it.) Under SHADING visibility nothing
    // is shadow-tested here: every reservoir's support is its unshadowed target's.
    bool reuse_visibility = frame.restir_visibility == RESTIR_VISIBILITY_REUSE;
    bool visible_here = !reuse_visibility || winner == 0u || restir_visible(s, s.light, s.y, rays);
    // W = w_sum · m(y) / p̂(y), where m(y) · M_s summed over the inputs s that could have produced
    // y must be 1 (then E[f(Y) W] = ∫ f: the selection probability w_s / w_sum cancels w_sum,
    // and E[g(y_s) M_s W_s] = M_s ∫ g over input s's support). Biased: m = 1/M (every input
    // counted, whether or not it could have produced y).
    float m_weight = 1.0 / s.m;
    if (frame.restir_mode == RESTIR_MODE_UNBIASED) {
        // Input i could have produced y iff p̂_i(y) > 0 and its surface sees y (one shadow ray;
        // the winner's own visibility is known). Its target there, 0 otherwise:
        // p̂_i(y) · V_i(y), which both weightings read.
        float z = 0.0;          // Σ M_i over the inputs that could have produced y
        float balance_sum = 0.0; // Σ M_i p̂_i(y) V_i(y)
        for (uint i = 0u; i < count; ++i) {
            GpuReservoir r = inputs[i];
            float target_i;
            if (i == winner) target_i = r.target; // the number it resampled with, V = 1
            else if (i == 0u) target_i = visible_here ? s.target : 0.0;
            else {
                target_i = restir_target(r, s.light, s.y);
                if (reuse_visibility && target_i > 0.0 && !restir_visible(r, s.light, s.y, rays)) target_i = 0.0;
            }
            if (target_i > 0.0) {
                z += r.m;
                balance_sum += r.m * target_i;
            }
        }
        if (frame.restir_weights == RESTIR_WEIGHTS_BALANCE) {
            // The balance heuristic over the inputs, their targets standing in for their
            // densities (Bitterli et al. 2020, eq. 22): m = p̂_winner(y) / Σ M_i p̂_i(y) V_i(y).
            // An input that produces y rarely (a dissimilar neighbour) then weighs little, where
            // 1/Z gives every input the same share per unit of M.
            float winner_target = inputs[winner].target;
            m_weight = (visible_here && balance_sum > 0.0) ? winner_target / balance_sum : 0.0;
        } else {
            // 1/Z: M-proportional over the inputs that could have produced y.
            m_weight = (visible_here && z > 0.0) ? 1.0 / z : 0.0;
        }
    }
    s.w = visible_here ? s.w_sum * m_weight / s.target : 0.0;
    if (!(s.w < 3.0e38)) s.w = 0.0; // never an infinite weight
    return s;
}

void restir_count_rays(uint rays) {
    uint before = atomicAdd(counters.rays_traced_low, rays);
    if (before + rays < before) atomicAdd(counters.rays_traced_high, 1u);
}

GpuReservoir restir_initial(uvec2 pixel) {
    uint q = pixel.y * frame.width + pixel.x;
    uint sample_index = pass.first_sample;
    // The integrator's own camera ray for this sample (same sampler, same jitter).
    PathSampler path_sampler = path_sampler_new(q, sample_index, frame.seed);
    vec2 jitter = sampler_camera(path_sampler);
    vec3 direction = camera_ray_direction(vec2(pixel) + jitter);
    GpuReservoir r = restir_empty();
    uint rays = 1u;
    GpuPathPayload hit;
    trace_closest(frame.camera_origin, direction, RAY_TMAX, hit);
    restir_primary_hits[q] = hit;
    // The integrator's shading of this hit: textures at its ray-cone LOD, normal map (read
    // only for a hit: a scene of sky alone has no material at all).
    GpuMaterial material;
    bool shaded = false;
    if (hit.hit != 0u) {
        material = surface_material(hit, direction, camera_cone_spread() * distance(frame.camera_origin, hit.position));
        shaded = !material_is_delta(material);
    }
    if (shaded && frame.max_bounces > 0u && frame.light_count > 0u) {
        vec3 wo = -direction;
        vec3 ng, ns;
        oriented_normals(hit, wo, ng, ns);
        r.base_color = material.base_color;
        r.alpha = material.alpha;
        r.metallic = material.metallic;
        r.position = hit.position;
        r.position_error = hit.position_error;
        r.material = hit.material;
        r.normal = ng;
        r.shading_normal = ns;
        r.wo = wo;
        r.depth = distance(frame.camera_origin, hit.position);
        // ReSTIR's own stream: the path's dimensions stay the integrator's.
        Rng rng = rng_new(q, sample_index, frame.seed ^ 0x7e571e5u);
        RestirSurface surf = restir_surface(r);
        for (uint i = 0u; i < frame.restir_candidates; ++i) {
            float pmf;
            uint light = restir_select_candidate_light(rng, r.position, r.normal, pmf);
            vec2 u = rng_next_2d(rng);
            float u_keep = rng_next(rng);
            vec3 y = vec3(0.0);
            float p_source = 1.0;
            float target = 0.0;
            GpuLight l = light_at(light);
            if (pmf > 0.0 && restir_sample_candidate(l, pmf, u, y, p_source)) {
                target = restir_target_of(surf, l, y);
            } else {
                p_source = 1.0;
            }
            restir_update(r, light, y, target, target / p_source, 1.0, u_keep);
        }
        if (r.light != NO_LIGHT && r.target > 0.0) {
            r.w = r.w_sum / (r.m * r.target);
            // Visibility reuse: an occluded winner carries nothing further.
            if (frame.restir_visibility == RESTIR_VISIBILITY_REUSE && !restir_visible(r, r.light, r.y, rays)) r.w = 0.0;
        } else {
            r.light = NO_LIGHT;
        }
    }
    // A chain's history is its own: a pixel that shades nothing at the chain's first sample
    // (sky, mirror) must not pass an older chain's reservoir on.
    if (restir_chain_start(pass.first_sample)) reservoirs[restir_slot(2u, q)] = restir_empty();
    restir_count_rays(rays);
    return r;
}

// Pixel q's initial reservoir r combined with its history (the last sample's final reservoir).
GpuReservoir restir_temporal(uint q, GpuReservoir r) {
    if (r.material == NO_MATERIAL || frame.restir_history == 0u || restir_chain_start(pass.first_sample)) return r;
    GpuReservoir h;
    if (frame.restir_history_moved != 0u && pass.first_sample == 0u) {
        // The first sample since the camera moved: the history at the pixel where the old
        // camera saw this surface point, if it saw a similar surface there.
        uint previous;
        float previous_depth;
        if (!restir_reproject(r.position, previous, previous_depth)) return r; // off the old image
        h = reservoirs[restir_slot(2u, previous)];
        if (!restir_similar_at(r.normal, previous_depth, h)) return r; // disoccluded
    } else {
        h = reservoirs[restir_slot(2u, q)];
        if (!restir_similar(r, h)) return r; // disoccluded (or no usable history)
    }
    h.m = min(h.m, float(frame.restir_history) * max(r.m, 1.0));
    GpuReservoir inputs[RESTIR_MAX_NEIGHBOURS + 1u];
    inputs[0] = r;
    inputs[1] = h;
    Rng rng = rng_new(q, pass.first_sample, frame.seed ^ 0x7e3790a1u);
    uint rays = 0u;
    GpuReservoir combined = restir_combine(inputs, 2u, rng, rays);
    restir_count_rays(rays);
    return combined;
}

void restir_spatial(uvec2 pixel) {
    uint q = pixel.y * frame.width + pixel.x;
    GpuReservoir r = reservoirs[restir_slot(0u, q)];
    if (r.material == NO_MATERIAL || frame.restir_neighbours == 0u) {
        reservoirs[restir_slot(1u, q)] = r;
        return;
    }
    GpuReservoir inputs[RESTIR_MAX_NEIGHBOURS + 1u];
    inputs[0] = r;
    uint count = 1u;
    Rng rng = rng_new(q, pass.first_sample, frame.seed ^ 0x5a7a11u);
    for (uint k = 0u; k < frame.restir_neighbours; ++k) {
        // Uniform in the disk of radius frame.restir_radius around the pixel.
        float radius = frame.restir_radius * sqrt(rng_next(rng));
        float angle = 2.0 * PI * rng_next(rng);
        ivec2 n = ivec2(pixel) + ivec2(round(radius * vec2(cos(angle), sin(angle))));
        if (any(lessThan(n, ivec2(0))) || n.x >= int(frame.width) || n.y >= int(frame.height) || n == ivec2(pixel)) continue;
        GpuReservoir nr = reservoirs[restir_slot(0u, uint(n.y) * frame.width + uint(n.x))];
        if (restir_similar(r, nr)) inputs[count++] = nr;
    }
    uint rays = 0u;
    reservoirs[restir_slot(1u, q)] = count > 1u ? restir_combine(inputs, count, rng, rays) : r;
    restir_count_rays(rays);
}

// The first launch of a sample: initial candidates, then temporal reuse (plane 0).
void restir_initial_phase(uvec2 pixel) {
    uint q = pixel.y * frame.width + pixel.x;
    reservoirs[restir_slot(0u, q)] = restir_temporal(q, restir_initial(pixel));
}

// The camera ray's hit at pixel_index, as the initial phase of this sample traced it.
GpuPathPayload restir_primary_hit(uint pixel_index) { return restir_primary_hits[pixel_index]; }

// The selection pmf of ReSTIR's MIS proxy density at (p, n): the light tree's, capped at
// C = M × (k + 1) times the candidate source's pmf (M = frame.restir_candidates, k =
// frame.restir_neighbours; no cap when the source is the tree). The proxy must be a fixed
// function of the shading point and the light — a normaliser estimated from the reservoir
// itself (its w_sum / M) would correlate the weight with the sample and bias the sum — and
// of the fixed ones the tree's is the nearest to where ReSTIR puts its samples; the power
// sampler's would hand dim nearby lights to BSDF sampling (measured on the 10k rooms' direct
// light: 1.8× the relMSE per sample of the tree's proxy). The cap is why the tree's alone is
// not enough: a reservoir holds what its source drew, and one sample's reservoir is made from
// about M (k + 1) draws before temporal history, so a light the source rarely draws — a lamp
// next to the point with little power, which the tree rightly ranks first — has a much smaller
// density under ReSTIR than under the tree. Left to ReSTIR by a tree-sized proxy, such a light
// comes as a rare sample with a huge W; with the cap, BSDF sampling keeps it. Measured on the
// 10k rooms (64², 256 spp; docs/next-event-estimation.md, "ReSTIR DI"): relMSE lower on each of 8 seeds of the direct
// light and 6 of the full rooms, C = 16, 64, 256, 1024 within 3 % of each other.
float restir_proxy_pmf(uint light, vec3 p, vec3 n) {
    if (light >= frame.light_count) return 0.0;
    float tree = light_tree_pmf(light, p, n);
    if (frame.restir_source == LIGHT_SAMPLER_TREE) return tree;
    float source = frame.restir_source == LIGHT_SAMPLER_UNIFORM ? light_pmf_uniform(light) : light_alias_at(light).pmf;
    return min(tree, float(frame.restir_candidates * (frame.restir_neighbours + 1u)) * source);
}

// MIS weight of ReSTIR's sample against BSDF sampling at the first hit (INTEGRATOR_MIS). ReSTIR's
// own density is unknown, so the weights use a proxy: the density one NEE sample from the
// light tree would have (selection pmf, capped by restir_proxy_pmf, × the light's solid-angle
// pdf), exactly what the emitter-hit side computes (previous_vertex_light_pmf). Any partition
// of unity keeps the sum unbiased: W is an unbiased contribution weight, E[g(Y) W] = ∫ g for
// every g the reservoir's target covers (Lin et al. 2022, GRIS), here g = weight × F.
float restir_mis_weight(GpuReservoir r, GpuMaterial material, Frame shading, vec3 wo_local, vec3 wi) {
#ifdef INTEGRATOR_MIS
    GpuLight l = light_at(r.light);
    if (l.kind != LIGHT_TRIANGLE && l.kind != LIGHT_ENVIRONMENT) return 1.0; // BSDF sampling cannot hit a delta light
    // The emitter-hit side's density without its debug scale: a planted error belongs to that side.
    float light_pdf = restir_proxy_pmf(r.light, r.position, r.normal) * light_sample_pdf_solid_angle(r.light, r.position, r.y, wi);
    return mis_weight(light_pdf, bsdf_pdf_solid_angle(material, wo_local, frame_to_local(shading, wi)));
#else
    return 1.0;
#endif
}

// The integrator's first-hit direct light: the final reservoir's sample, F(y) · W · V, MIS-
// weighted against the emission the first BSDF ray finds. `material`, `shading` and `wo_local`
// are the integrator's own at this vertex (the BSDF pdf the other side used). Keeps the
// reservoir as the next sample's history.
vec3 restir_shade(uint pixel_index, GpuMaterial material, Frame shading, vec3 wo_local, inout uint rays) {
    GpuReservoir r = reservoirs[restir_slot(1u, pixel_index)];
#ifndef PROBE
    reservoirs[restir_slot(2u, pixel_index)] = r;
#endif
    aov_restir(r.w, r.m);
    vec3 wi;
    float dist;
    vec3 f = restir_integrand(r, r.light, r.y, wi, dist);
    if (r.light == NO_LIGHT || !(r.w > 0.0) || !(max3(f) > 0.0)) {
        probe_restir(r.light, r.w, r.m, false, vec3(0.0));
        return vec3(0.0);
    }
    // Visibility reuse: W > 0 means the reservoir's surface — this one — sees its sample (every
    // phase zeroes W otherwise), so the shadow ray was traced already. Otherwise it is traced now.
    if (frame.restir_visibility == RESTIR_VISIBILITY_SHADING && !restir_visible(r, r.light, r.y, rays)) {
        probe_restir(r.light, r.w, r.m, false, vec3(0.0));
        return vec3(0.0);
    }
    aov_light_id(r.light);
    vec3 unweighted = f * r.w;
    vec3 contribution = restir_mis_weight(r, material, shading, wo_local, wi) * unweighted;
    probe_restir(r.light, r.w, r.m, true, contribution);
    aov_contribution(TECH_NEE, 1u, contribution, unweighted);
    return contribution;
}
