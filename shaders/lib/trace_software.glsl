// The software trace backend (`--backend software`, compute shaders with SOFTWARE_TRAVERSAL):
// the same rays as lib/trace_query.glsl, traced through neelab's own BVH
// (src/world/scene/bvh.rs builds it; `TriangleBvh::closest_hit` and `intersect_triangle`
// are the Rust twins of bvh_trace and bvh_intersect_triangle) instead of the device's
// acceleration structure; the hit rebuilt by lib/hit.glsl as on the other backends. Needs
// lib/hit.glsl and lib/environment.glsl.
layout(push_constant, scalar) uniform PassBlock { GpuPassConstants pass; };
// The tree's nodes and triangles, read as 64-bit words by the generated loaders
// (`GlslStruct::glsl_word_loader`): each lane reads its own node, and lavapipe gathers such a
// load one component at a time, so two 32-bit fields per gather halve the gathers of a visit.
#define bvh_node(i) load_GpuBvhNode(frame.bvh_nodes, i)
#define bvh_triangle(i) load_GpuBvhTriangle(frame.bvh_triangles, i)
#define instance_transform_at(i) load_GpuInstanceTransform(frame.instance_transforms, i)

// A ray prepared for the watertight test (Woop, Benthin and Wald 2013): the permutation
// that makes the dominant axis z, and the shear onto +z.
struct WatertightRay {
    vec3 origin;
    vec3 direction;
    // (kx, ky, kz) = (kz + 1, kz + 2, kz) mod 3, so the permutation is a rotation of the
    // axes, picked by kz alone: `watertight_permute`.
    uvec3 axes;
    // (Sx, Sy, Sz) as in pbrt: −d_x/d_z, −d_y/d_z, 1/d_z in the permuted axes.
    vec3 shear;
};

// q in the permuted axes, (q[kx], q[ky], q[kz]): a rotation of q's components picked by kz,
// two vector selects (each lane has its own kz).
vec3 watertight_permute(vec3 q, uint kz) {
    return kz == 0u ? q.yzx : (kz == 1u ? q.zxy : q);
}

WatertightRay watertight_ray(vec3 origin, vec3 direction) {
    vec3 a = abs(direction);
    uint kz = a.x > a.y ? (a.x > a.z ? 0u : 2u) : (a.y > a.z ? 1u : 2u);
    uint kx = kz == 2u ? 0u : kz + 1u;
    uint ky = kx == 2u ? 0u : kx + 1u;
    vec3 d = watertight_permute(direction, kz);
    WatertightRay r;
    r.origin = origin;
    r.direction = direction;
    r.axes = uvec3(kx, ky, kz);
    r.shear = vec3(-d.x / d.z, -d.y / d.z, 1.0 / d.z);
    return r;
}

// γ(n) in f64 (u = 2^-53): the rounding bound of the f64 test.
double gamma_bound_f64(double n) {
    const double u = 1.1102230246251565e-16lf;
    return n * u / (1.0lf - n * u);
}

// The watertight test in f64 for the hits the f32 test cannot decide (twin: `watertight_f64`
// in src/world/scene/bvh.rs): the same vertices and ray, the arithmetic 2^29 times finer, so
// t's rounding bound is 2^29 times smaller. Entered only for hits within the f32 bound of the
// origin (how often was not counted).
bool bvh_intersect_triangle_f64(WatertightRay r, vec3 v0, vec3 v1, vec3 v2, float tmax, out float t, out vec2 bary) {
    dvec3 o = dvec3(r.origin);
    dvec3 q0 = dvec3(v0) - o, q1 = dvec3(v1) - o, q2 = dvec3(v2) - o;
    dvec3 d = dvec3(r.direction);
    uvec3 k = r.axes;
    dvec3 p0 = dvec3(q0[k.x], q0[k.y], q0[k.z]);
    dvec3 p1 = dvec3(q1[k.x], q1[k.y], q1[k.z]);
    dvec3 p2 = dvec3(q2[k.x], q2[k.y], q2[k.z]);
    double sx = -d[k.x] / d[k.z], sy = -d[k.y] / d[k.z], sz = 1.0lf / d[k.z];
    p0.xy += dvec2(sx, sy) * p0.z;
    p1.xy += dvec2(sx, sy) * p1.z;
    p2.xy += dvec2(sx, sy) * p2.z;
    double e0 = p1.x * p2.y - p1.y * p2.x;
    double e1 = p2.x * p0.y - p2.y * p0.x;
    double e2 = p0.x * p1.y - p0.y * p1.x;
    if ((e0 < 0.0lf || e1 < 0.0lf || e2 < 0.0lf) && (e0 > 0.0lf || e1 > 0.0lf || e2 > 0.0lf)) return false;
    double det = e0 + e1 + e2;
    if (det == 0.0lf) return false;
    dvec3 z = sz * dvec3(p0.z, p1.z, p2.z);
    double t_scaled = e0 * z.x + e1 * z.y + e2 * z.z;
    if (det < 0.0lf && (t_scaled >= 0.0lf || t_scaled < double(tmax) * det)) return false;
    if (det > 0.0lf && (t_scaled <= 0.0lf || t_scaled > double(tmax) * det)) return false;
    double inv_det = 1.0lf / det;
    double t64 = t_scaled * inv_det;
    double max_z = max(abs(z.x), max(abs(z.y), abs(z.z)));
    double max_x = max(abs(p0.x), max(abs(p1.x), abs(p2.x)));
    double max_y = max(abs(p0.y), max(abs(p1.y), abs(p2.y)));
    double delta_z = gamma_bound_f64(3.0lf) * max_z;
    double delta_x = gamma_bound_f64(5.0lf) * (max_x + max_z);
    double delta_y = gamma_bound_f64(5.0lf) * (max_y + max_z);
    double delta_e = 2.0lf * (gamma_bound_f64(2.0lf) * max_x * max_y + delta_y * max_x + delta_x * max_y);
    double max_e = max(abs(e0), max(abs(e1), abs(e2)));
    double delta_t = 3.0lf * (gamma_bound_f64(3.0lf) * max_e * max_z + delta_e * max_z + delta_z * max_e) * abs(inv_det);
    if (t64 <= delta_t) return false;
    t = float(t64);
    bary = vec2(dvec2(e1, e2) * inv_det);
    return true;
}

// The watertight test in f32 (pbrt-v4's; an edge value of exactly 0 counts as inside, so a
// ray through an edge hits both triangles of it): t of a hit in (0, tmax) and the
// barycentrics of v1 and v2, or false. A hit within pbrt's bound on t's rounding of the
// origin may be the surface the ray leaves, or a true hit very near it: that bound grows with
// the triangle's extent from the origin (for a camera 3e-4 above a ground of ±150 it was 6e-4,
// tests/extremes.rs found it), so such hits are decided in f64 instead of dropped.
bool bvh_intersect_triangle(WatertightRay r, vec3 v0, vec3 v1, vec3 v2, float tmax, out float t, out vec2 bary) {
    uint kz = r.axes.z;
    vec3 p0 = watertight_permute(v0 - r.origin, kz);
    vec3 p1 = watertight_permute(v1 - r.origin, kz);
    vec3 p2 = watertight_permute(v2 - r.origin, kz);
    p0.xy += r.shear.xy * p0.z;
    p1.xy += r.shear.xy * p1.z;
    p2.xy += r.shear.xy * p2.z;
    float e0 = p1.x * p2.y - p1.y * p2.x;
    float e1 = p2.x * p0.y - p2.y * p0.x;
    float e2 = p0.x * p1.y - p0.y * p1.x;
    if ((e0 < 0.0 || e1 < 0.0 || e2 < 0.0) && (e0 > 0.0 || e1 > 0.0 || e2 > 0.0)) return false;
    float det = e0 + e1 + e2;
    if (det == 0.0) return false;
    vec3 z = r.shear.z * vec3(p0.z, p1.z, p2.z);
    float t_scaled = e0 * z.x + e1 * z.y + e2 * z.z;
    if (det < 0.0 && (t_scaled >= 0.0 || t_scaled < tmax * det)) return false;
    if (det > 0.0 && (t_scaled <= 0.0 || t_scaled > tmax * det)) return false;
    float inv_det = 1.0 / det;
    t = t_scaled * inv_det;
    // pbrt-v4's bound on t's rounding (twin: `watertight_f32`, through `intersect_triangle`).
    float max_z = max(abs(z.x), max(abs(z.y), abs(z.z)));
    float max_x = max(abs(p0.x), max(abs(p1.x), abs(p2.x)));
    float max_y = max(abs(p0.y), max(abs(p1.y), abs(p2.y)));
    float delta_z = gamma_bound(3.0) * max_z;
    float delta_x = gamma_bound(5.0) * (max_x + max_z);
    float delta_y = gamma_bound(5.0) * (max_y + max_z);
    float delta_e = 2.0 * (gamma_bound(2.0) * max_x * max_y + delta_y * max_x + delta_x * max_y);
    float max_e = max(abs(e0), max(abs(e1), abs(e2)));
    float delta_t = 3.0 * (gamma_bound(3.0) * max_e * max_z + delta_e * max_z + delta_z * max_e) * abs(inv_det);
    if (t <= delta_t) return bvh_intersect_triangle_f64(r, v0, v1, v2, tmax, t, bary);
    bary = vec2(e1, e2) * inv_det;
    return true;
}

// Where the ray enters the box within [0, tmax] (a negative number: it does not). The far
// distance widened by 2γ3 (pbrt-v4), so rounding never loses a box a hit lies in.
float bvh_slab(vec3 origin, vec3 inv_direction, vec3 lo, vec3 hi, float tmax) {
    vec3 t0 = (lo - origin) * inv_direction;
    vec3 t1 = (hi - origin) * inv_direction;
    vec3 tn = min(t0, t1), tf = max(t0, t1);
    float near = max(max(tn.x, tn.y), max(tn.z, 0.0));
    float far = min(tf.x, min(tf.y, tf.z)) * (1.0 + 2.0 * gamma_bound(3.0));
    return near <= far && near <= tmax ? near : -1.0;
}

// Whether triangle `index`, hit at barycentrics `bary`, counts for a ray along `direction`:
// single-sided triangles seen from behind do not (the front is the counter-clockwise side in
// object space, as the TLAS decides it), nor alpha-masked ones where they are transparent.
bool bvh_candidate_counts(GpuBvhTriangle tri, vec3 direction, vec2 bary) {
#ifdef FEATURE_SINGLE_SIDED
    if ((tri.flags & BVH_TRIANGLE_CULL_BACK) != 0u) {
        float facing = dot(direction, cross(tri.v1 - tri.v0, tri.v2 - tri.v0));
        if ((tri.flags & BVH_TRIANGLE_MIRRORED) != 0u) facing = -facing;
        if (facing >= 0.0) return false;
    }
#endif
#ifdef FEATURE_ALPHA_MASK
    if ((tri.flags & BVH_TRIANGLE_ALPHA) != 0u && !alpha_solid(tri.instance, tri.primitive, bary)) return false;
#endif
    return true;
}

// The closest counted hit within (0, tmax) — or, with `any_hit`, the first one found:
// the index into the tree's triangles (or -1) and its barycentrics. Both children of a node are
// tested at one visit; leaves are tested at once, the nearer interior child entered, the
// farther pushed.
int bvh_trace(vec3 origin, vec3 direction, float tmax, bool any_hit, out vec2 hit_bary) {
    WatertightRay ray = watertight_ray(origin, direction);
    vec3 safe = mix(direction, mix(vec3(-1e-30), vec3(1e-30), greaterThanEqual(direction, vec3(0.0))),
                    lessThan(abs(direction), vec3(1e-30)));
    vec3 inv_direction = 1.0 / safe;
    uint stack[BVH_STACK_SIZE];
    uint depth = 0u;
    uint node_index = 0u;
    int best = -1;
    float t_best = tmax;
    hit_bary = vec2(0.0);
    while (true) {
        GpuBvhNode n = bvh_node(node_index);
        float near_left = bvh_slab(origin, inv_direction, n.left_min, n.left_max, t_best);
        float near_right = bvh_slab(origin, inv_direction, n.right_min, n.right_max, t_best);
        bool enter_left = near_left >= 0.0 && n.left_count == 0u;
        bool enter_right = near_right >= 0.0 && n.right_count == 0u;
        // The leaves among the two children: left's triangles, then right's, in one loop.
        uint first = near_left >= 0.0 && n.left_count != 0u ? n.left_index : 0u;
        uint count = near_left >= 0.0 ? n.left_count : 0u;
        uint second_first = near_right >= 0.0 && n.right_count != 0u ? n.right_index : 0u;
        uint second_count = near_right >= 0.0 ? n.right_count : 0u;
        for (uint k = 0u; k < count + second_count; ++k) {
            uint i = k < count ? first + k : second_first + (k - count);
            GpuBvhTriangle tri = bvh_triangle(i);
            float t;
            vec2 bary;
            if (bvh_intersect_triangle(ray, tri.v0, tri.v1, tri.v2, t_best, t, bary)
                && bvh_candidate_counts(tri, direction, bary)) {
                t_best = t;
                best = int(i);
                hit_bary = bary;
                if (any_hit) return best;
            }
        }
        if (enter_left && enter_right) {
            bool left_first = near_left <= near_right;
            stack[depth++] = left_first ? n.right_index : n.left_index;
            node_index = left_first ? n.left_index : n.right_index;
        } else if (enter_left || enter_right) {
            node_index = enter_left ? n.left_index : n.right_index;
        } else {
            if (depth == 0u) break;
            node_index = stack[--depth];
        }
    }
    return best;
}

// The closest hit along the ray within tmax (the environment's radiance in `hit` if none).
bool trace_closest(vec3 origin, vec3 direction, float tmax, out GpuPathPayload hit) {
    vec2 bary;
    int index = bvh_trace(origin, direction, tmax, false, bary);
    if (index < 0) {
        hit.hit = 0u;
        hit.env_radiance = environment_radiance(direction);
        return false;
    }
    GpuBvhTriangle tri = bvh_triangle(uint(index));
    GpuInstanceTransform x = instance_transform_at(tri.instance);
    hit = surface_hit(tri.instance, tri.primitive, bary,
                      mat4x3(x.object_to_world_0, x.object_to_world_1, x.object_to_world_2, x.object_to_world_3),
                      mat4x3(x.world_to_object_0, x.world_to_object_1, x.world_to_object_2, x.world_to_object_3));
    return true;
}

// Whether nothing lies along the ray before tmax (stops at the first hit).
bool trace_unoccluded(vec3 origin, vec3 direction, float tmax) {
    vec2 bary;
    return bvh_trace(origin, direction, tmax, true, bary) < 0;
}
