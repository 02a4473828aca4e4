// Light selection, light sampling and light pdfs for NEE and for the MIS weight of BSDF hits.
// Twin of src/lights/{selection,environment}.rs and the triangle routines of src/sampling.
// Requires lib/sampling.glsl and lib/environment.glsl.

// --- light selection: sample(u) → (light, pmf) and pmf(light) ---

float light_pmf(uint index) {
    if (index >= frame.light_count) return 0.0;
    if (frame.light_sampler == LIGHT_SAMPLER_UNIFORM) return 1.0 / float(frame.light_count);
    return light_cdf[index + 1u] - light_cdf[index];
}

uint light_select(float u, out float pmf) {
    uint n = frame.light_count;
    uint i;
    if (frame.light_sampler == LIGHT_SAMPLER_UNIFORM) {
        i = min(uint(u * float(n)), n - 1u);
    } else {
        // The i with cdf[i] <= u < cdf[i + 1] (zero-power lights are never chosen).
        uint lo = 0u, hi = n - 1u;
        while (lo < hi) {
            uint mid = (lo + hi) / 2u;
            if (light_cdf[mid + 1u] <= u) lo = mid + 1u; else hi = mid;
        }
        i = lo;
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
    bool is_delta;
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
        if (spherical_sampling_is_safe(omega)) return pdf_spherical_triangle_solid_angle(omega);
    }
    vec3 d = y - x;
    float dist2 = dot(d, d);
    float cos_light = dot(l.normal, -d * inversesqrt(dist2));
    if (cos_light <= 0.0) return 0.0;
    return pdf_area_to_solid_angle(pdf_triangle_area(l.p0, l.p1, l.p2), dist2, cos_light, frame.min_light_cos);
}

bool sample_triangle_light(GpuLight l, vec3 x, vec2 u, out LightSample s) {
    s.is_delta = false;
    s.radiance = l.emission;
    if (frame.triangle_sampling == TRIANGLE_SAMPLING_SOLID_ANGLE) {
        float omega = spherical_triangle_solid_angle(x, l.p0, l.p1, l.p2);
        if (spherical_sampling_is_safe(omega)) {
            if (!sample_spherical_triangle(u, x, l.p0, l.p1, l.p2, s.wi, s.pdf)) return false;
            s.distance = distance_to_triangle_plane(x, s.wi, l.p0, l.normal);
            // One-sided emission: the back of the light gives nothing.
            return s.distance > 0.0 && dot(l.normal, -s.wi) > 0.0;
        }
    }
    vec2 bary;
    float pdf_area;
    vec3 y = sample_triangle_area(u, l.p0, l.p1, l.p2, bary, pdf_area);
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
