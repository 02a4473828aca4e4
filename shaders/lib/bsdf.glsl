// BSDFs in the local shading frame (normal = +z, wo.z > 0). Twin of src/world/materials/bsdf.rs.
// bsdf_eval returns f·cos θi; bsdf_sample returns the weight f·cos θi / pdf. Transmission
// sends wi below the surface (wi.z < 0) with the radiance factor 1/η² in its weight.

struct BsdfSample {
    vec3 wi;
    vec3 weight;
    float pdf_solid_angle; // for a delta lobe: the lobe's discrete probability
    bool is_delta;
    float eta_scale;       // η² of a transmission (Russian roulette undoes the 1/η²), else 1
};

// Unpolarised Fresnel reflectance for light arriving at cos_i on the side of index 1 with
// index eta beyond; cos_t is the refracted cosine (false: total internal reflection).
float fresnel_dielectric(float cos_i, float eta, out float cos_t) {
    cos_i = clamp(cos_i, 0.0, 1.0);
    float sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    cos_t = 0.0;
    if (sin2_t >= 1.0) return 1.0;
    cos_t = sqrt(1.0 - sin2_t);
    float r_s = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    float r_p = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    return 0.5 * (r_s * r_s + r_p * r_p);
}

// Reflection with probability F, refraction with 1 − F (see the Rust twin).
BsdfSample sample_smooth_dielectric(vec3 wo, float eta, vec3 reflectance, vec3 transmittance, float u,
                                    float lobe_probability) {
    float cos_t;
    float f = fresnel_dielectric(wo.z, eta, cos_t);
    BsdfSample s;
    s.is_delta = true;
    if (f < 1.0 && u >= f) {
        s.wi = vec3(-wo.x / eta, -wo.y / eta, -cos_t);
        s.weight = transmittance / (eta * eta);
        s.pdf_solid_angle = lobe_probability * (1.0 - f);
        s.eta_scale = eta * eta;
    } else {
        s.wi = vec3(-wo.x, -wo.y, wo.z);
        s.weight = reflectance;
        s.pdf_solid_angle = lobe_probability * f;
        s.eta_scale = 1.0;
    }
    return s;
}

float transmission_lobe_probability(GpuMaterial m) {
    return (1.0 - clamp(m.metallic, 0.0, 1.0)) * clamp(m.transmission, 0.0, 1.0);
}

vec3 fresnel_schlick(vec3 f0, float cos_theta) {
    float m = clamp(1.0 - cos_theta, 0.0, 1.0);
    float m5 = m * m * m * m * m;
    return f0 + (vec3(1.0) - f0) * m5;
}

float ggx_d(vec3 h, float alpha) {
    if (h.z <= 0.0) return 0.0;
    float a2 = alpha * alpha;
    float t = h.z * h.z * (a2 - 1.0) + 1.0;
    return a2 / (PI * t * t);
}

float ggx_lambda(vec3 w, float alpha) {
    float cos2 = w.z * w.z;
    float tan2 = max(1.0 - cos2, 0.0) / max(cos2, 1e-12);
    return 0.5 * (-1.0 + sqrt(1.0 + alpha * alpha * tan2));
}

float ggx_g1(vec3 w, float alpha) { return 1.0 / (1.0 + ggx_lambda(w, alpha)); }
float ggx_g2(vec3 wo, vec3 wi, float alpha) { return 1.0 / (1.0 + ggx_lambda(wo, alpha) + ggx_lambda(wi, alpha)); }

// Heitz 2018, visible normals.
vec3 sample_ggx_vndf(vec3 wo, float alpha, vec2 u) {
    vec3 vh = normalize(vec3(alpha * wo.x, alpha * wo.y, wo.z));
    float lensq = vh.x * vh.x + vh.y * vh.y;
    vec3 t1 = lensq > 0.0 ? vec3(-vh.y, vh.x, 0.0) / sqrt(lensq) : vec3(1.0, 0.0, 0.0);
    vec3 t2 = cross(vh, t1);
    float r = sqrt(u.x);
    float phi = 2.0 * PI * u.y;
    float p1 = r * cos(phi);
    float s = 0.5 * (1.0 + vh.z);
    float p2 = (1.0 - s) * sqrt(max(1.0 - p1 * p1, 0.0)) + s * r * sin(phi);
    vec3 nh = t1 * p1 + t2 * p2 + vh * sqrt(max(1.0 - p1 * p1 - p2 * p2, 0.0));
    return normalize(vec3(alpha * nh.x, alpha * nh.y, max(nh.z, 0.0)));
}

float pdf_ggx_vndf_reflect_solid_angle(vec3 wo, vec3 wi, float alpha) {
    if (wo.z <= 0.0 || wi.z <= 0.0) return 0.0;
    vec3 h = normalize(wo + wi);
    return ggx_g1(wo, alpha) * ggx_d(h, alpha) / (4.0 * wo.z);
}

float specular_lobe_probability(float metallic) { return 0.5 + 0.5 * clamp(metallic, 0.0, 1.0); }

vec3 bsdf_eval(GpuMaterial m, vec3 wo, vec3 wi) {
    if (wo.z <= 0.0 || wi.z <= 0.0) return vec3(0.0);
#ifdef FEATURE_METAL_ROUGH
    if (m.kind == MATERIAL_METAL_ROUGH) {
        vec3 h = normalize(wo + wi);
        float vdoth = max(dot(wo, h), 0.0);
        float spec = ggx_d(h, m.alpha) * ggx_g2(wo, wi, m.alpha) / (4.0 * wo.z * wi.z);
        vec3 f_metal = fresnel_schlick(m.base_color, vdoth);
        float f_dielectric = fresnel_schlick(vec3(0.04), vdoth).x;
        vec3 dielectric = m.base_color * INV_PI * (1.0 - f_dielectric) + vec3(f_dielectric * spec);
        vec3 metal = f_metal * spec;
        float opaque = (1.0 - m.metallic) * (1.0 - m.transmission);
        return (dielectric * opaque + metal * m.metallic) * wi.z;
    }
#endif
    if (m.kind == MATERIAL_LAMBERT) return m.base_color * INV_PI * wi.z;
    return vec3(0.0); // mirror, glass: delta, only bsdf_sample produces them
}

float bsdf_pdf_solid_angle(GpuMaterial m, vec3 wo, vec3 wi) {
    if (wo.z <= 0.0 || wi.z <= 0.0) return 0.0;
#ifdef FEATURE_METAL_ROUGH
    if (m.kind == MATERIAL_METAL_ROUGH) {
        float ps = specular_lobe_probability(m.metallic);
        return (1.0 - transmission_lobe_probability(m))
             * (ps * pdf_ggx_vndf_reflect_solid_angle(wo, wi, m.alpha) + (1.0 - ps) * pdf_cosine_hemisphere_solid_angle(wi));
    }
#endif
    if (m.kind == MATERIAL_LAMBERT) return pdf_cosine_hemisphere_solid_angle(wi);
    return 0.0;
}

// False when the sample is absorbed (reflected below the surface). `from_front`: wo is on the
// front side of the surface (transmission sees index ior beyond it, else 1/ior).
bool bsdf_sample(GpuMaterial m, vec3 wo, bool from_front, vec3 u, out BsdfSample s) {
    s.wi = vec3(0.0, 0.0, 1.0);
    s.weight = vec3(0.0);
    s.pdf_solid_angle = 0.0;
    s.is_delta = false;
    s.eta_scale = 1.0;
    if (wo.z <= 0.0) return false;
#ifdef FEATURE_DIELECTRIC
    float eta = from_front ? m.ior : 1.0 / m.ior;
    if (m.kind == MATERIAL_DIELECTRIC) {
        s = sample_smooth_dielectric(wo, eta, m.specular, m.transmittance, u.x, 1.0);
        return true;
    }
#endif
#ifdef FEATURE_MIRROR
    if (m.kind == MATERIAL_MIRROR) {
        s.wi = vec3(-wo.x, -wo.y, wo.z);
        s.weight = m.specular;
        s.pdf_solid_angle = 1.0;
        s.is_delta = true;
        return true;
    }
#endif
#ifdef FEATURE_METAL_ROUGH
    if (m.kind == MATERIAL_METAL_ROUGH) {
#ifdef FEATURE_DIELECTRIC
        // u.x picks the lobe: [0, pt) the smooth dielectric, the rest metal/rough (each
        // rescaled to [0, 1) for its own choice).
        float pt = transmission_lobe_probability(m);
        if (u.x < pt) {
            s = sample_smooth_dielectric(wo, eta, vec3(1.0), m.base_color, u.x / pt, pt);
            return true;
        }
        if (pt > 0.0) u.x = min((u.x - pt) / (1.0 - pt), 1.0 - 0.5 * 1.1920929e-7);
#endif
        float ps = specular_lobe_probability(m.metallic);
        vec3 wi;
        if (u.x < ps) {
            vec3 h = sample_ggx_vndf(wo, m.alpha, u.yz);
            wi = 2.0 * dot(wo, h) * h - wo;
        } else {
            float unused;
            wi = sample_cosine_hemisphere(u.yz, unused);
        }
        float pdf = bsdf_pdf_solid_angle(m, wo, wi);
        if (wi.z <= 0.0 || pdf <= 0.0) return false;
        s.wi = wi;
        s.pdf_solid_angle = pdf;
        s.weight = bsdf_eval(m, wo, wi) / pdf;
        return true;
    }
#endif
    float pdf;
    s.wi = sample_cosine_hemisphere(u.yz, pdf);
    if (pdf <= 0.0) return false;
    s.pdf_solid_angle = pdf;
    s.weight = m.base_color;
    return true;
}
