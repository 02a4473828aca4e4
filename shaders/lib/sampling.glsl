// Sampling routines, each returning value and pdf, next to the pdf evaluation.
// Twin of src/base/sampling/{frame,warp}.rs.

struct Frame { vec3 tangent; vec3 bitangent; vec3 normal; };

// Duff et al. 2017.
Frame frame_from_normal(vec3 n) {
    float s = n.z >= 0.0 ? 1.0 : -1.0;
    float a = -1.0 / (s + n.z);
    float b = n.x * n.y * a;
    return Frame(vec3(1.0 + s * n.x * n.x * a, s * b, -s * n.x), vec3(b, s + n.y * n.y * a, -n.y), n);
}

vec3 frame_to_local(Frame f, vec3 v) { return vec3(dot(v, f.tangent), dot(v, f.bitangent), dot(v, f.normal)); }
vec3 frame_to_world(Frame f, vec3 v) { return f.tangent * v.x + f.bitangent * v.y + f.normal * v.z; }

vec2 square_to_concentric_disk(vec2 u) {
    float a = 2.0 * u.x - 1.0;
    float b = 2.0 * u.y - 1.0;
    if (a == 0.0 && b == 0.0) return vec2(0.0);
    float r, phi;
    if (a * a > b * b) { r = a; phi = (PI / 4.0) * (b / a); }
    else { r = b; phi = (PI / 2.0) - (PI / 4.0) * (a / b); }
    return vec2(r * cos(phi), r * sin(phi));
}

float pdf_cosine_hemisphere_solid_angle(vec3 w) { return max(w.z, 0.0) * INV_PI; }

// Returns the direction; pdf_sa = its density per steradian.
vec3 sample_cosine_hemisphere(vec2 u, out float pdf_sa) {
    vec2 d = square_to_concentric_disk(u);
    // The disk radius is exactly max(|2u−1|); (1 − r)(1 + r) avoids the cancellation of
    // 1 − |d|² near the horizon.
    float r = max(abs(2.0 * u.x - 1.0), abs(2.0 * u.y - 1.0));
    float z = sqrt(max((1.0 - r) * (1.0 + r), 0.0));
    vec3 w = vec3(d, z);
    pdf_sa = pdf_cosine_hemisphere_solid_angle(w);
    return w;
}

float pdf_triangle_area(vec3 v0, vec3 v1, vec3 v2) {
    float area = 0.5 * length(cross(v1 - v0, v2 - v0));
    return area > 0.0 ? 1.0 / area : 0.0;
}

// y = (1-√ξ1) v0 + √ξ1 (1-ξ2) v1 + √ξ1 ξ2 v2; pdf_area = 1 / area.
vec3 sample_triangle_area(vec2 u, vec3 v0, vec3 v1, vec3 v2, out vec2 bary, out float pdf_area) {
    float s = sqrt(u.x);
    bary = vec2(s * (1.0 - u.y), s * u.y);
    pdf_area = pdf_triangle_area(v0, v1, v2);
    return v0 * (1.0 - s) + v1 * bary.x + v2 * bary.y;
}

// p_ω = p_A · r² / |cos θ_light|; 0 below min_cos (grazing: would overflow).
float pdf_area_to_solid_angle(float pdf_area, float distance_sq, float cos_light, float min_cos) {
    float c = abs(cos_light);
    return c < min_cos ? 0.0 : pdf_area * distance_sq / c;
}


vec3 sample_uniform_sphere(vec2 u, out float pdf_sa) {
    float z = 1.0 - 2.0 * u.x;
    float r = sqrt(max(1.0 - z * z, 0.0));
    float phi = 2.0 * PI * u.y;
    pdf_sa = 1.0 / (4.0 * PI);
    return vec3(r * cos(phi), r * sin(phi), z);
}

// --- spherical triangles (Arvo 1995; twin of src/base/sampling/spherical_triangle.rs) ---

// Regimes (MIN_SPHERICAL_SOLID_ANGLE, REJECTION_SOLID_ANGLE, REJECTION_TRIES come from
// shared_layout.glsl; reasons in src/base/sampling/spherical_triangle.rs): area sampling below the
// minimum, Arvo up to the rejection threshold, rejection from the hemisphere above it.

float spherical_triangle_solid_angle(vec3 p, vec3 v0, vec3 v1, vec3 v2) {
    vec3 a = v0 - p, b = v1 - p, c = v2 - p;
    if (dot(a, a) == 0.0 || dot(b, b) == 0.0 || dot(c, c) == 0.0) return 0.0;
    a = normalize(a); b = normalize(b); c = normalize(c);
    float num = abs(dot(a, cross(b, c)));
    float den = 1.0 + dot(a, b) + dot(b, c) + dot(c, a);
    return 2.0 * atan(num, den);
}

bool spherical_sampling_is_safe(float solid_angle) {
    return solid_angle >= MIN_SPHERICAL_SOLID_ANGLE;
}

bool spherical_sampling_by_rejection(float solid_angle) {
    return solid_angle >= REJECTION_SOLID_ANGLE;
}

// (1 − (1 − Ω/2π)^K)/Ω: uniform over the triangle, times the chance that a try hits.
float pdf_triangle_rejection_solid_angle(float solid_angle) {
    float miss = max(1.0 - solid_angle * INV_TWO_PI, 0.0);
    float all_miss = 1.0;
    for (uint k = 0u; k < REJECTION_TRIES; ++k) all_miss *= miss;
    return (1.0 - all_miss) / solid_angle;
}

// Density per steradian of the solid-angle sampler Ω selects (0: area sampling is used).
float pdf_solid_angle_sampling(float solid_angle) {
    if (!spherical_sampling_is_safe(solid_angle)) return 0.0;
    if (spherical_sampling_by_rejection(solid_angle)) return pdf_triangle_rejection_solid_angle(solid_angle);
    return 1.0 / solid_angle;
}

// Möller–Trumbore: the distance along w from p to triangle (v0, v1, v2), or 0 for a miss.
float ray_triangle_distance(vec3 p, vec3 w, vec3 v0, vec3 v1, vec3 v2) {
    vec3 e1 = v1 - v0, e2 = v2 - v0;
    vec3 q = cross(w, e2);
    float det = dot(e1, q);
    if (det == 0.0) return 0.0;
    float inv = 1.0 / det;
    vec3 s = p - v0;
    float b1 = dot(s, q) * inv;
    vec3 r = cross(s, e1);
    float b2 = dot(w, r) * inv;
    float t = dot(e2, r) * inv;
    return (b1 >= 0.0 && b2 >= 0.0 && b1 + b2 <= 1.0 && t > 0.0 && !isinf(t)) ? t : 0.0;
}

// Uniform over the triangle's solid angle by rejection from the hemisphere around −normal
// (the side the triangle is on; p on its front side): at most REJECTION_TRIES tries, the
// first with u, the others from a stream hashed from u (twin: sample_triangle_by_rejection).
bool sample_triangle_by_rejection(vec2 u, vec3 p, vec3 v0, vec3 v1, vec3 v2, vec3 normal, out vec3 w, out float t) {
    Frame f = frame_from_normal(-normal);
    Rng retry = Rng(pcg_hash(floatBitsToUint(u.x) ^ pcg_hash(floatBitsToUint(u.y) + 0x9e3779b9u)));
    for (uint k = 0u; k < REJECTION_TRIES; ++k) {
        vec2 uk = k == 0u ? u : rng_next_2d(retry);
        float z = uk.x;
        float r = sqrt(max(1.0 - z * z, 0.0));
        float phi = 2.0 * PI * uk.y;
        w = frame_to_world(f, vec3(r * cos(phi), r * sin(phi), z));
        t = ray_triangle_distance(p, w, v0, v1, v2);
        if (t > 0.0) return true;
    }
    return false;
}

float pdf_spherical_triangle_solid_angle(float solid_angle) { return solid_angle > 0.0 ? 1.0 / solid_angle : 0.0; }

// atan2 form: Vulkan lets asin be imprecise, and lavapipe's asin-based form put sampled
// directions 1e-3 away from the CPU twin (tests/shader_twins.rs); this one agrees to 1e-4.
float angle_between(vec3 a, vec3 b) {
    return atan(length(cross(a, b)), dot(a, b));
}

bool safe_normalize(vec3 v, out vec3 n) {
    float l2 = dot(v, v);
    n = l2 > 0.0 ? v * inversesqrt(l2) : vec3(0.0);
    return l2 > 0.0 && !isinf(1.0 / l2);
}

// Returns false for degenerate configurations.
bool sample_spherical_triangle(vec2 u, vec3 p, vec3 v0, vec3 v1, vec3 v2, out vec3 w, out float pdf_sa) {
    w = vec3(0.0);
    pdf_sa = 0.0;
    vec3 a, b, c, n_ab, n_bc, n_ca;
    if (!safe_normalize(v0 - p, a) || !safe_normalize(v1 - p, b) || !safe_normalize(v2 - p, c)) return false;
    if (!safe_normalize(cross(a, b), n_ab) || !safe_normalize(cross(b, c), n_bc) || !safe_normalize(cross(c, a), n_ca)) return false;
    float alpha = angle_between(n_ab, -n_ca);
    float beta = angle_between(n_bc, -n_ab);
    float gamma = angle_between(n_ca, -n_bc);
    float a_pi = alpha + beta + gamma;
    float ap_pi = PI + u.x * (a_pi - PI);
    if (a_pi - PI <= 0.0) return false;
    float sin_alpha = sin(alpha), cos_alpha = cos(alpha);
    float sin_ap = sin(ap_pi), cos_ap = cos(ap_pi);
    float sin_phi = sin_ap * cos_alpha - cos_ap * sin_alpha;
    float cos_phi = cos_ap * cos_alpha + sin_ap * sin_alpha;
    float k1 = cos_phi + cos_alpha;
    float k2 = sin_phi - sin_alpha * dot(a, b);
    float denom = (k2 * sin_phi + k1 * cos_phi) * sin_alpha;
    float cos_bp = denom != 0.0 ? clamp((k2 + (k2 * cos_phi - k1 * sin_phi) * cos_alpha) / denom, -1.0, 1.0) : 1.0;
    float sin_bp = sqrt(max(1.0 - cos_bp * cos_bp, 0.0));
    vec3 c_perp;
    if (!safe_normalize(c - dot(c, a) * a, c_perp)) return false;
    vec3 cp = cos_bp * a + sin_bp * c_perp;
    float cos_theta = 1.0 - u.y * (1.0 - dot(cp, b));
    float sin_theta = sqrt(max(1.0 - cos_theta * cos_theta, 0.0));
    vec3 cp_perp;
    safe_normalize(cp - dot(cp, b) * b, cp_perp);
    if (!safe_normalize(cos_theta * b + sin_theta * cp_perp, w)) return false;
    pdf_sa = pdf_spherical_triangle_solid_angle(spherical_triangle_solid_angle(p, v0, v1, v2));
    return true;
}

// Distance along dir from p to the plane through v0 with normal n (<= 0: none).
float distance_to_triangle_plane(vec3 p, vec3 dir, vec3 v0, vec3 n) {
    float denom = dot(dir, n);
    if (abs(denom) < 1e-12) return 0.0;
    float t = dot(v0 - p, n) / denom;
    return (t > 0.0 && !isinf(t)) ? t : 0.0;
}

// --- ray origins ---

// Wächter & Binder, "A Fast and Robust Method for Avoiding Self-Intersection" (Ray Tracing
// Gems, ch. 6): move p a few ulps along n (integer steps on the float bits), or by a tiny
// absolute amount near the origin where ulps are too small.
vec3 offset_ray_origin_robust(vec3 p, vec3 n) {
    const float origin = 1.0 / 32.0;
    const float float_scale = 1.0 / 65536.0;
    const float int_scale = 256.0;
    ivec3 of_i = ivec3(int_scale * n);
    vec3 p_i = vec3(
        intBitsToFloat(floatBitsToInt(p.x) + (p.x < 0.0 ? -of_i.x : of_i.x)),
        intBitsToFloat(floatBitsToInt(p.y) + (p.y < 0.0 ? -of_i.y : of_i.y)),
        intBitsToFloat(floatBitsToInt(p.z) + (p.z < 0.0 ? -of_i.z : of_i.z)));
    return vec3(
        abs(p.x) < origin ? p.x + float_scale * n.x : p_i.x,
        abs(p.y) < origin ? p.y + float_scale * n.y : p_i.y,
        abs(p.z) < origin ? p.z + float_scale * n.z : p_i.z);
}

float next_float_up(float v) {
    if (isinf(v) && v > 0.0) return v;
    if (v == 0.0) return 1.4e-45; // −0 and +0
    uint bits = floatBitsToUint(v);
    return uintBitsToFloat(v > 0.0 ? bits + 1u : bits - 1u);
}

float next_float_down(float v) {
    if (isinf(v) && v < 0.0) return v;
    if (v == 0.0) return -1.4e-45;
    uint bits = floatBitsToUint(v);
    return uintBitsToFloat(v > 0.0 ? bits - 1u : bits + 1u);
}

// pbrt-v4's OffsetRayOrigin: p, whose coordinates are within `p_error` of the true surface
// point, moves along n (towards the new ray) just far enough that no rounding can leave it on
// the other side — dot(|n|, p_error) — then one more float away from p. Scale-free: the bound
// is relative to |p| (and the scene is rebased near the origin on load, so |p| is its size).
vec3 offset_ray_origin_error_bound(vec3 p, vec3 p_error, vec3 n) {
    float d = dot(abs(n), p_error);
    vec3 offset = d * n;
    vec3 po = p + offset;
    po.x = offset.x > 0.0 ? next_float_up(po.x) : (offset.x < 0.0 ? next_float_down(po.x) : po.x);
    po.y = offset.y > 0.0 ? next_float_up(po.y) : (offset.y < 0.0 ? next_float_down(po.y) : po.y);
    po.z = offset.z > 0.0 ? next_float_up(po.z) : (offset.z < 0.0 ? next_float_down(po.z) : po.z);
    return po;
}

// Moves a ray origin off the surface along the geometric normal on the side of the new ray,
// by the run-time offset mode (error-bound: pbrt-v4's floating-point error bound of the hit
// point; fixed: frame.ray_offset world units; robust: a few ulps, Wächter & Binder).
vec3 offset_ray_origin(vec3 p, vec3 p_error, vec3 n_towards_ray) {
    if (frame.offset_mode == OFFSET_MODE_ERROR_BOUND) return offset_ray_origin_error_bound(p, p_error, n_towards_ray);
    if (frame.offset_mode == OFFSET_MODE_ROBUST) return offset_ray_origin_robust(p, n_towards_ray);
    return p + n_towards_ray * frame.ray_offset;
}
