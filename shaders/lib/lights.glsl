// Light selection, light sampling and light pdfs for NEE and for the MIS weight of BSDF hits.
// Twin of src/world/lights/{selection,environment}.rs and the triangle routines of src/base/sampling.
// Requires lib/sampling.glsl and lib/environment.glsl.

// --- light selection: sample(x) → (light, pmf) and pmf(light) (twin of src/world/lights/selection.rs) ---

// The first 32-bit word of bucket b of n: ⌈b·2³²/n⌉.
uint64_t bucket_start(uint b, uint n) {
    return ((uint64_t(b) << 32) + uint64_t(n - 1u)) / uint64_t(n);
}

// --- the light tree (twin of src/world/lights/tree.rs): importance at (p, n), child probabilities
// quantised to 2^-24, one fresh 24-bit draw per level, so the pmf is exact and NEE and MIS read
// the same product. `precise` keeps the compiler from contracting or reordering the arithmetic
// differently at the two call sites. ---

const uint LIGHT_TREE_ONE = 16777216u; // 2^24
const uint64_t LIGHT_TREE_NOT_IN_TREE = 0xffffffffffffffffUL;

float light_tree_cos_sub_clamped(float sin_a, float cos_a, float sin_b, float cos_b) {
    precise float r = cos_a > cos_b ? 1.0 : cos_a * cos_b + sin_a * sin_b;
    return r;
}

float light_tree_sin_sub_clamped(float sin_a, float cos_a, float sin_b, float cos_b) {
    precise float r = cos_a > cos_b ? 0.0 : sin_a * cos_b - cos_a * sin_b;
    return r;
}

// Twin of LightBounds::importance.
float light_tree_importance(GpuLightTreeNode node, vec3 p, vec3 n) {
    vec3 lo = node.bounds_min, hi = node.bounds_max;
    precise vec3 pc = 0.5 * (lo + hi);
    precise vec3 to_p = p - pc;
    precise float dist = length(to_p);
    // tree::distance_squared: the geometric mean of the squared distances to the centre and
    // to the box, floored at (r/10)² (a squared length: the same choices at every scale).
    precise float dist_box = length(p - clamp(p, lo, hi));
    precise float d2 = max(dist_box * dist, LIGHT_TREE_DISTANCE_FLOOR * node.radius2);
    precise vec3 wi = dist > 0.0 ? to_p / dist : vec3(0.0);
    precise float cos_theta_w = dist > 0.0 ? dot(node.w, wi) : 1.0;
    if ((node.flags & LIGHT_TREE_TWO_SIDED) != 0u) cos_theta_w = abs(cos_theta_w);
    precise float sin_theta_w = sqrt(max(1.0 - cos_theta_w * cos_theta_w, 0.0));
    precise float radius2 = node.radius2;
    precise float cos_theta_b = (dist * dist < radius2 || dist == 0.0) ? -1.0 : sqrt(max(1.0 - radius2 / (dist * dist), 0.0));
    precise float sin_theta_b = sqrt(max(1.0 - cos_theta_b * cos_theta_b, 0.0));
    float cos_theta_x = light_tree_cos_sub_clamped(sin_theta_w, cos_theta_w, node.sin_theta_o, node.cos_theta_o);
    float sin_theta_x = light_tree_sin_sub_clamped(sin_theta_w, cos_theta_w, node.sin_theta_o, node.cos_theta_o);
    float cos_theta_p = light_tree_cos_sub_clamped(sin_theta_x, cos_theta_x, sin_theta_b, cos_theta_b);
    if (cos_theta_p <= node.cos_theta_e) return 0.0;
    precise float importance = node.phi * cos_theta_p / d2;
    if (n != vec3(0.0)) {
        precise float cos_theta_i = dist > 0.0 ? -dot(wi, n) : 1.0; // signed: one-sided (tree.rs)
        precise float sin_theta_i = sqrt(max(1.0 - cos_theta_i * cos_theta_i, 0.0));
        importance *= light_tree_cos_sub_clamped(sin_theta_i, cos_theta_i, sin_theta_b, cos_theta_b);
    }
    return max(importance, 0.0);
}

// Twin of split_ticks: 2^-24 ticks of child 0 at an interior node whose children are `child0`
// and `child1`; total 0 = neither child can light p.
uint light_tree_split(GpuLightTreeNode child0, GpuLightTreeNode child1, vec3 p, vec3 n, out uint total) {
    float i0 = light_tree_importance(child0, p, n);
    float i1 = light_tree_importance(child1, p, n);
    total = LIGHT_TREE_ONE;
    if (!(i0 > 0.0) && !(i1 > 0.0)) { total = 0u; return 0u; }
    if (!(i1 > 0.0)) return LIGHT_TREE_ONE;
    if (!(i0 > 0.0)) return 0u;
    precise float p0;
    if (isinf(i0) || isinf(i1)) p0 = (isinf(i0) && isinf(i1)) ? 0.5 : (isinf(i0) ? 1.0 : 0.0);
    else p0 = i0 / (i0 + i1);
    return uint(clamp(round(p0 * float(LIGHT_TREE_ONE)), 1.0, float(LIGHT_TREE_ONE - 1u)));
}

// (ticks of the tree, ticks of each infinite light): all K + 1 alike, PBRT-v4's rule.
uvec2 light_tree_ticks() {
    uint k = frame.light_count - frame.light_first_infinite;
    bool tree = frame.light_first_infinite > 0u;
    if (!tree) return k == 0u ? uvec2(0u) : uvec2(0u, LIGHT_TREE_ONE / k);
    if (k == 0u) return uvec2(LIGHT_TREE_ONE, 0u);
    uint per = LIGHT_TREE_ONE / (k + 1u);
    return uvec2(LIGHT_TREE_ONE - k * per, per);
}

float light_tree_infinite_pmf(uint k, uvec2 ticks) {
    uint count = frame.light_count - frame.light_first_infinite;
    uint t = k + 1u == count ? LIGHT_TREE_ONE - ticks.x - k * ticks.y : ticks.y;
    return float(t) / float(LIGHT_TREE_ONE);
}

// Twin of LightTree::walk, for both callers: along `trail` (light_tree_pmf), or drawing a
// fresh word per level from `rng` (light_tree_select, trail = LIGHT_TREE_NOT_IN_TREE). One
// loop, so NEE's pmf and the MIS side's are the same arithmetic. NO_LIGHT at a dead end.
uint light_tree_walk(uint64_t trail, inout Rng rng, vec3 p, vec3 n, out float pmf) {
    precise float walk_pmf = float(light_tree_ticks().x) / float(LIGHT_TREE_ONE);
    pmf = 0.0;
    uint at = 0u;
    // Each node is read once: the children read for the split, the chosen one kept.
    GpuLightTreeNode node = light_tree_node_at(0);
    for (uint depth = 0u;; ++depth) {
        if ((node.flags & LIGHT_TREE_LEAF) != 0u) {
            if (at == 0u && !(light_tree_importance(node, p, n) > 0.0)) return NO_LIGHT;
            pmf = walk_pmf;
            return node.child_or_light;
        }
        uint c0 = at + 1u, c1 = node.child_or_light;
        GpuLightTreeNode child0 = light_tree_node_at(c0), child1 = light_tree_node_at(c1);
        uint total;
        uint t0 = light_tree_split(child0, child1, p, n, total);
        if (total == 0u) return NO_LIGHT;
        bool second = trail == LIGHT_TREE_NOT_IN_TREE ? (rng_next_bits(rng) >> 8u) >= t0
                                                       : ((trail >> depth) & 1UL) == 1UL;
        if (second) {
            walk_pmf *= float(LIGHT_TREE_ONE - t0) / float(LIGHT_TREE_ONE);
            at = c1;
            node = child1;
        } else {
            walk_pmf *= float(t0) / float(LIGHT_TREE_ONE);
            at = c0;
            node = child0;
        }
    }
    return NO_LIGHT;
}

// Twin of LightTree::pmf.
float light_tree_pmf(uint index, vec3 p, vec3 n) {
    if (index >= frame.light_first_infinite) return light_tree_infinite_pmf(index - frame.light_first_infinite, light_tree_ticks());
    uint64_t trail = light_tree_trails[index];
    if (trail == LIGHT_TREE_NOT_IN_TREE) return 0.0;
    Rng unused = Rng(0u);
    float pmf;
    light_tree_walk(trail, unused, p, n, pmf);
    return pmf;
}

// Twin of LightTree::sample: NO_LIGHT (pmf 0) where no light can reach p.
uint light_tree_select(uint x, inout Rng rng, vec3 p, vec3 n, out float pmf) {
    uvec2 ticks = light_tree_ticks();
    uint u = x >> 8u;
    pmf = 0.0;
    if (u >= ticks.x) {
        uint count = frame.light_count - frame.light_first_infinite;
        if (count == 0u) return NO_LIGHT;
        uint k = min((u - ticks.x) / max(ticks.y, 1u), count - 1u);
        pmf = light_tree_infinite_pmf(k, ticks);
        return frame.light_first_infinite + k;
    }
    return light_tree_walk(LIGHT_TREE_NOT_IN_TREE, rng, p, n, pmf);
}

// The uniform sampler's pmf of light `index`: its bucket's share of the 2³² words.
float light_pmf_uniform(uint index) {
    return float(bucket_start(index + 1u, frame.light_count) - bucket_start(index, frame.light_count)) * 2.3283064365386963e-10;
}

// Probability that light_select at shading point (p, n) chooses light `index`.
float light_pmf(uint index, vec3 p, vec3 n) {
    if (index >= frame.light_count) return 0.0;
    if (frame.light_sampler == LIGHT_SAMPLER_UNIFORM) return light_pmf_uniform(index);
    if (frame.light_sampler == LIGHT_SAMPLER_TREE) return light_tree_pmf(index, p, n);
    return light_alias_at(index).pmf;
}

// One 32-bit word x picks bucket ⌊x·n/2³²⌋; uniform takes it, power keeps it for the first
// `keep` words of the bucket and takes its alias for the rest (zero-power lights never). The
// tree walks from (p, n), drawing one more word per level from `rng`. NO_LIGHT: none can reach p.
// The bucket of word x (uniform), or the alias table's choice in it (power).
uint light_select_bucket(uint x, bool alias) {
    uint count = frame.light_count;
    uint b = uint((uint64_t(x) * uint64_t(count)) >> 32);
    if (!alias) return b;
    GpuAliasEntry e = light_alias_at(b);
    return uint64_t(x) - bucket_start(b, count) < uint64_t(e.keep) ? b : e.alias;
}

// light_select with sampler `kind` (`LIGHT_SAMPLER_*`: uniform, power or tree), whatever
// frame.light_sampler says (ReSTIR's candidates come from their own).
uint light_select_with(uint kind, uint x, inout Rng rng, vec3 p, vec3 n, out float pmf) {
    if (kind == LIGHT_SAMPLER_TREE) return light_tree_select(x, rng, p, n, pmf);
    uint i = light_select_bucket(x, kind != LIGHT_SAMPLER_UNIFORM);
    pmf = kind == LIGHT_SAMPLER_UNIFORM ? light_pmf_uniform(i) : light_alias_at(i).pmf;
    return i;
}

uint light_select(uint x, inout Rng rng, vec3 p, vec3 n, out float pmf) {
    return light_select_with(frame.light_sampler, x, rng, p, n, pmf);
}

// --- environment importance sampling ---

vec3 env_uv_to_direction(vec2 uv) {
    float st = sin(uv.y * PI), ct = cos(uv.y * PI);
    float sp = sin(uv.x * 2.0 * PI), cp = cos(uv.x * 2.0 * PI);
    return vec3(st * sp, ct, -st * cp);
}

#ifdef FEATURE_ENV_MAP
// Twin of sample_discrete_cdf on environment_cdf[offset .. offset + n].
uint sample_environment_cdf(uint offset, uint n, float u, out float pmf, out float remapped) {
    uint lo = 0u, hi = n - 1u;
    while (lo < hi) {
        uint mid = (lo + hi) / 2u;
        if (environment_cdf[offset + mid + 1u] <= u) lo = mid + 1u; else hi = mid;
    }
    float c0 = environment_cdf[offset + lo];
    pmf = environment_cdf[offset + lo + 1u] - c0;
    remapped = pmf > 0.0 ? clamp((u - c0) / pmf, 0.0, 0.99999994) : 0.0;
    return lo;
}
#endif

float environment_pdf_solid_angle(vec3 d) {
#ifdef FEATURE_ENV_MAP
    uint w = frame.env_width, h = frame.env_height;
    vec2 uv = env_direction_to_uv(d);
    // sin θ from the direction itself: sin(acos(y)) loses precision at the poles.
    float sin_theta = length(d.xz);
    if (sin_theta <= 0.0) return 0.0;
    uint i = min(uint(uv.x * float(w)), w - 1u);
    uint j = min(uint(uv.y * float(h)), h - 1u);
    float pmf_row = environment_cdf[j + 1u] - environment_cdf[j];
    uint row = h + 1u + j * (w + 1u);
    float pmf_col = environment_cdf[row + i + 1u] - environment_cdf[row + i];
    return pmf_row * pmf_col * float(w * h) / (2.0 * PI * PI * sin_theta);
#else
    return 1.0 / (4.0 * PI);
#endif
}

// p(ω) = p(i, j) · W·H / (2π² sin θ); a constant environment is sampled uniformly (1/4π).
vec3 sample_environment(vec2 u, out float pdf_sa) {
#ifdef FEATURE_ENV_MAP
    uint w = frame.env_width, h = frame.env_height;
    float pmf_row, fv, pmf_col, fu;
    uint j = sample_environment_cdf(0u, h, u.y, pmf_row, fv);
    uint i = sample_environment_cdf(h + 1u + j * (w + 1u), w, u.x, pmf_col, fu);
    vec2 uv = vec2((float(i) + fu) / float(w), (float(j) + fv) / float(h));
    vec3 d = env_uv_to_direction(uv);
    // The density of the texel the direction lands in (the twin says why: rounding can carry
    // a point at a texel's edge into its neighbour, whose radiance and MIS weight it gets).
    pdf_sa = (sin(uv.y * PI) > 0.0 && pmf_row * pmf_col > 0.0) ? environment_pdf_solid_angle(d) : 0.0;
    return d;
#else
    return sample_uniform_sphere(u, pdf_sa);
#endif
}

// --- light sampling ---

struct LightSample {
    vec3 wi;          // unit direction from the shading point to the light
    float distance;   // to the light point; RAY_TMAX for directional and environment
    vec3 radiance;    // what arrives before visibility and BSDF: Le, or I·falloff/r², or E
    float pdf;        // per steradian, selection excluded (1 for delta lights)
    vec3 point;       // the light point (triangle, point and spot lights)
    bool is_delta;
    vec3 point_error; // bound on the rounding of `point` (triangle lights; 0 otherwise)
};

// The shadow ray from `origin` (the shading point already offset off its surface) to light
// `l`'s point `y` (`y_error`: its rounding bound, triangle lights; `distance` ≥ RAY_TMAX: a
// light at infinity in direction `wi`). The one rule for NEE and ReSTIR (docs/next-event-estimation.md, "Shadow rays"):
// aimed from the offset origin, so the offset cannot carry the ray past the light. Exact end
// (default): a triangle light's point is pushed off the light towards the shading point by its
// error bound; a point or spot light's ray stops γ4 × its length short of it, the rounding of
// t at that distance (a light that lies in a surface was moved off it at load, lights/contact.rs,
// so no surface through the light itself is left for the cut to clear). Relative:
// length × (1 − tmax_epsilon). false: the origin is at the light (nothing to trace).
bool shadow_ray_to_light(GpuLight l, vec3 origin, vec3 y, vec3 y_error, vec3 wi, float distance, out vec3 dir,
                         out float tmax) {
    dir = wi;
    tmax = RAY_TMAX;
    if (!(distance < RAY_TMAX)) return true;
    bool exact = frame.shadow_end == SHADOW_END_EXACT;
    vec3 target = (exact && l.kind == LIGHT_TRIANGLE) ? offset_ray_origin_error_bound(y, y_error, l.normal) : y;
    vec3 to_light = target - origin;
    float len = length(to_light);
    if (!(len > 0.0)) return false;
    dir = to_light / len;
    if (!exact) tmax = len * (1.0 - frame.tmax_epsilon);
    else tmax = l.kind == LIGHT_TRIANGLE ? len : len * (1.0 - gamma_bound(4.0));
    return true;
}

// The glTF spot falloff (twin of lights::spot_attenuation).
float spot_attenuation(float cos_angle, float cos_inner, float cos_outer) {
    float scale = 1.0 / max(cos_inner - cos_outer, 1e-3);
    float t = clamp((cos_angle - cos_outer) * scale, 0.0, 1.0);
    return t * t;
}

// Density per steradian with which NEE would pick point y on triangle light `l` from x: the
// MIS weight of a BSDF ray that hit y uses exactly this.
float triangle_light_pdf_solid_angle(GpuLight l, vec3 x, vec3 y) {
    if (frame.triangle_sampling == TRIANGLE_SAMPLING_SOLID_ANGLE) {
        float omega = spherical_triangle_solid_angle(x, l.p0, l.p1, l.p2);
        if (spherical_sampling_is_safe(omega)) {
            // The light is one-sided: from behind it NEE never samples it.
            if (dot(l.normal, x - l.p0) <= 0.0) return 0.0;
            return pdf_solid_angle_sampling(omega);
        }
    }
    vec3 d = y - x;
    float dist2 = dot(d, d);
    float cos_light = dot(l.normal, -d * inversesqrt(dist2));
    if (cos_light <= 0.0) return 0.0;
    return pdf_area_to_solid_angle(pdf_triangle_area(l.p0, l.p1, l.p2), dist2, cos_light, frame.min_light_cos);
}

// The light-side density, one function for every place that needs it (the emitter-hit MIS
// weight, ReSTIR's weight, the MIS audit, the probe): the density per steradian with which
// sample_light at x produces, on light `light`, the point y (triangle lights) or the direction
// wi (the environment). Selection is not included (the caller multiplies its pmf); 0 for delta
// lights, which no BSDF ray can find.
float light_sample_pdf_solid_angle(uint light, vec3 x, vec3 y, vec3 wi) {
    GpuLight l = light_at(light);
    if (l.kind == LIGHT_TRIANGLE) return triangle_light_pdf_solid_angle(l, x, y);
    if (l.kind == LIGHT_ENVIRONMENT) return environment_pdf_solid_angle(wi);
    return 0.0;
}

// Bound on the rounding of a point on triangle light `l` anywhere on it (the largest vertex
// coordinate's: the per-term bound at its worst), plus how far its vertices can be from the
// traced triangle's. Points of known barycentrics take triangle_point_error_at.
vec3 triangle_point_error(GpuLight l) {
    vec3 m = max(abs(l.p0), max(abs(l.p1), abs(l.p2)));
    return vec3(gamma_bound(7.0) * max(m.x, max(m.y, m.z)) + l.vertex_error);
}

// The same for the point of barycentrics (1 − b.x − b.y, b.x, b.y): the hit points' isotropic
// per-term bound (hit_error_bound in lib/hit.glsl), so a point near a small vertex of a huge
// emitter is pushed off it by its own rounding, not by the far vertices'.
vec3 triangle_point_error_at(GpuLight l, vec2 b) {
    vec3 s = abs(1.0 - b.x - b.y) * abs(l.p0) + b.x * abs(l.p1) + b.y * abs(l.p2);
    return vec3(gamma_bound(7.0) * max(s.x, max(s.y, s.z)) + l.vertex_error);
}

// Emitted radiance of triangle light l at its point `y`: the emission factor, times the
// material's emissive texture there (at LOD 0, as the BSDF-hit side sees it).
// A hole of an alpha-masked light emits nothing (BSDF rays pass through it).
vec3 triangle_light_radiance(GpuLight l, vec3 y) {
#if defined(FEATURE_EMISSIVE_TEXTURES) || defined(FEATURE_ALPHA_MASK)
    GpuMaterial m = material_at(MaterialIdBuffer(instance_at(l.instance).material_ids).v[l.primitive]);
    if (m.emissive_texture != NO_TEXTURE || m.alpha_cutoff >= 0.0) {
        vec2 uv = triangle_uv_at(l.instance, l.primitive, l.p0, l.p1, l.p2, y);
#ifdef FEATURE_ALPHA_MASK
        if (!alpha_solid_at(m, uv)) return vec3(0.0);
#endif
        return l.emission * emission_texture_at(m, uv);
    }
#endif
    return l.emission;
}

bool sample_triangle_light(GpuLight l, vec3 x, vec2 u, out LightSample s) {
    s.is_delta = false;
    s.radiance = l.emission;
    if (frame.triangle_sampling == TRIANGLE_SAMPLING_SOLID_ANGLE) {
        float omega = spherical_triangle_solid_angle(x, l.p0, l.p1, l.p2);
        if (spherical_sampling_is_safe(omega)) {
            // One-sided emission: the back of the light gives nothing.
            if (dot(l.normal, x - l.p0) <= 0.0) return false;
            if (spherical_sampling_by_rejection(omega)) {
                if (!sample_triangle_by_rejection(u, x, l.p0, l.p1, l.p2, l.normal, s.wi, s.distance)) return false;
                s.pdf = pdf_triangle_rejection_solid_angle(omega);
            } else {
                if (!sample_spherical_triangle(u, x, l.p0, l.p1, l.p2, s.wi, s.pdf)) return false;
                s.distance = distance_to_triangle_plane(x, s.wi, l.p0, l.normal);
            }
            s.point = x + s.wi * s.distance;
            // A ray-plane intersection: a generous bound on its rounding.
            s.point_error = gamma_bound(16.0) * (abs(x) + abs(s.point)) + triangle_point_error(l);
            s.radiance = triangle_light_radiance(l, s.point);
            // One-sided emission: the back of the light gives nothing.
            return s.distance > 0.0 && dot(l.normal, -s.wi) > 0.0;
        }
    }
    vec2 bary;
    float pdf_area;
    vec3 y = sample_triangle_area(u, l.p0, l.p1, l.p2, bary, pdf_area);
    s.point = y;
    s.point_error = triangle_point_error_at(l, bary);
    s.radiance = triangle_light_radiance(l, y);
    vec3 d = y - x;
    float dist2 = dot(d, d);
    if (!(dist2 > 0.0)) return false;
    s.distance = sqrt(dist2);
    s.wi = d / s.distance;
    float cos_light = dot(l.normal, -s.wi);
    if (cos_light <= 0.0) return false; // back-facing light: no contribution
    s.pdf = pdf_area_to_solid_angle(pdf_area, dist2, cos_light, frame.min_light_cos);
    return s.pdf > 0.0;                 // grazing: rejected (see MIN_LIGHT_COS)
}

bool sample_light(uint index, vec3 x, vec2 u, out LightSample s) {
    GpuLight l = light_at(index);
    s.wi = vec3(0.0, 0.0, 1.0);
    s.distance = RAY_TMAX;
    s.radiance = vec3(0.0);
    s.pdf = 1.0;
    s.is_delta = true;
    s.point = l.p0;
    s.point_error = vec3(0.0);
#ifdef FEATURE_EMISSIVE_TRIANGLES
    if (l.kind == LIGHT_TRIANGLE) return sample_triangle_light(l, x, u, s);
#endif
#if defined(FEATURE_POINT_LIGHTS) || defined(FEATURE_SPOT_LIGHTS)
    if (l.kind == LIGHT_POINT || l.kind == LIGHT_SPOT) {
        vec3 d = l.p0 - x;
        float dist2 = dot(d, d);
        if (!(dist2 > 0.0)) return false;
        s.distance = sqrt(dist2);
        s.wi = d / s.distance;
        s.radiance = l.emission / dist2;
        if (l.kind == LIGHT_SPOT) s.radiance *= spot_attenuation(dot(l.normal, -s.wi), l.cos_inner, l.cos_outer);
        return true;
    }
#endif
#ifdef FEATURE_DIRECTIONAL_LIGHTS
    if (l.kind == LIGHT_DIRECTIONAL) {
        s.wi = -l.normal;
        s.radiance = l.emission;
        return true;
    }
#endif
#ifdef FEATURE_ENVIRONMENT
    if (l.kind == LIGHT_ENVIRONMENT) {
        s.is_delta = false;
        s.wi = sample_environment(u, s.pdf);
        s.radiance = environment_radiance(s.wi);
        return s.pdf > 0.0;
    }
#endif
    return false;
}
