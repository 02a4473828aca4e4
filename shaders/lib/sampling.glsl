// Sampling routines, each returning value and pdf, next to the pdf evaluation.
// Twin of src/sampling/{frame,warp}.rs.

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
    float z = sqrt(max(1.0 - dot(d, d), 0.0));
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

// Moves a ray origin off the surface along the geometric normal on the side of the new ray.
vec3 offset_ray_origin(vec3 p, vec3 n_towards_ray, float offset) {
    return p + n_towards_ray * offset;
}
