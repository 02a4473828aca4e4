// Light selection, light sampling and light pdfs for NEE and for the MIS weight of BSDF hits.
// Twin of src/lights/{selection,environment}.rs and the triangle routines of src/sampling.
// Requires lib/sampling.glsl and lib/environment.glsl.

// --- light selection: sample(x) → (light, pmf) and pmf(light) (twin of src/lights/selection.rs) ---

// The first 32-bit word of bucket b of n: ⌈b·2³²/n⌉.
uint64_t bucket_start(uint b, uint n) {
    return ((uint64_t(b) << 32) + uint64_t(n - 1u)) / uint64_t(n);
}

float light_pmf(uint index) {
    if (index >= frame.light_count) return 0.0;
    if (frame.light_sampler == LIGHT_SAMPLER_UNIFORM)
        return float(bucket_start(index + 1u, frame.light_count) - bucket_start(index, frame.light_count)) * 2.3283064365386963e-10;
    return light_alias[index].pmf;
}

// One 32-bit word x picks bucket ⌊x·n/2³²⌋; uniform takes it, power keeps it for the first
// `keep` words of the bucket and takes its alias for the rest (zero-power lights never).
uint light_select(uint x, out float pmf) {
    uint n = frame.light_count;
    uint b = uint((uint64_t(x) * uint64_t(n)) >> 32);
    uint i = b;
    if (frame.light_sampler != LIGHT_SAMPLER_UNIFORM) {
        GpuAliasEntry e = light_alias[b];
        i = uint64_t(x) - bucket_start(b, n) < uint64_t(e.keep) ? b : e.alias;
    }
    pmf = light_pmf(i);
    return i;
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
    float sin_theta = sin(uv.y * PI);
    pdf_sa = (sin_theta > 0.0) ? pmf_row * pmf_col * float(w * h) / (2.0 * PI * PI * sin_theta) : 0.0;
    return env_uv_to_direction(uv);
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

// Bound on the rounding of a point on triangle light `l`, isotropic as the hit points' (see
// closest_hit.rchit.glsl), plus how far its vertices can be from the traced triangle's.
vec3 triangle_point_error(GpuLight l) {
    vec3 m = max(abs(l.p0), max(abs(l.p1), abs(l.p2)));
    return vec3(gamma_bound(7.0) * max(m.x, max(m.y, m.z)) + l.vertex_error);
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
            // One-sided emission: the back of the light gives nothing.
            return s.distance > 0.0 && dot(l.normal, -s.wi) > 0.0;
        }
    }
    vec2 bary;
    float pdf_area;
    vec3 y = sample_triangle_area(u, l.p0, l.p1, l.p2, bary, pdf_area);
    s.point = y;
    s.point_error = triangle_point_error(l);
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
    GpuLight l = lights[index];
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
