// The surface a ray hit, rebuilt from the triangle's vertices: position with its rounding
// bound, geometric and shading normals, material, light. Shared by the closest-hit shader and
// the ray-query kernels (trace_bench.comp.glsl), which see the same hit through other builtins.
// Needs common.glsl.

// γ7 × the largest axis of Σ|b_i||p_i| (a_i = |p_i|): the isotropic per-term bound on the
// rounding of b·(p0, p1, p2). Twin of `neelab::scene::numeric::hit_error_bound`.
float hit_error_bound(vec3 b, vec3 a0, vec3 a1, vec3 a2) {
    vec3 s = abs(b.x) * a0 + abs(b.y) * a1 + abs(b.z) * a2;
    return gamma_bound(7.0) * max(s.x, max(s.y, s.z));
}

GpuPathPayload surface_hit(uint custom_index, uint primitive, vec2 barycentrics, mat4x3 object_to_world,
                        mat4x3 world_to_object) {
    GpuPathPayload payload;
    payload.env_radiance = vec3(0.0);
    GpuInstance inst = instance_at(custom_index);
    uvec3 tri = IndexBuffer(inst.indices).v[primitive];
    PositionBuffer positions = PositionBuffer(inst.positions);
    vec3 p0 = positions.v[tri.x];
    vec3 p1 = positions.v[tri.y];
    vec3 p2 = positions.v[tri.z];
    vec3 b = vec3(1.0 - barycentrics.x - barycentrics.y, barycentrics.x, barycentrics.y);

    // Rounding bound of the rebuilt hit point: pbrt-v4's per-term bound γ7 Σ|b_i p_i| (the
    // interpolation's error grows with the terms it sums, so a point near a small vertex of a
    // huge triangle is as precise as a point of a small one), but isotropic: pbrt takes it per
    // axis, which is 0 along an axis where every vertex is 0 (a floor at y = 0) — enough for
    // pbrt's own watertight intersector, not for the device's, whose error in t lives on the
    // ray's dominant axis, any of the three for rays leaving the surface (lavapipe re-hit a
    // floor from 1e-45 above it). So: γ7 × the largest axis of Σ|b_i||p_i|. (It was γ7 × the
    // largest vertex coordinate: on a ground plane of ±1e9 that is 420 units wherever the hit,
    // and the edge margin below then moved a point under a lamp 2 m above it hundreds of
    // metres; docs/next-event-estimation.md, "Precision".)
    vec3 a0 = abs(p0), a1 = abs(p1), a2 = abs(p2);
    float error_bound = hit_error_bound(b, a0, a1, a2);
    // Keep the point off the triangle's edges by twice that bound (barycentric b_i is the
    // distance to the opposite edge over the altitude h_i): a point rounded onto the far side
    // of an edge can lie outside the neighbouring face, and a path leaving it escapes a
    // closed box (measured: 1 path in 1e7 before). Moves points by < 1e-6 of the triangle.
    vec3 lengths = vec3(length(p2 - p1), length(p0 - p2), length(p1 - p0));
    float twice_area = length(cross(p1 - p0, p2 - p0));
    vec3 margin = 2.0 * error_bound * lengths / max(twice_area, 1e-30);
    if (all(lessThan(margin, vec3(0.25)))) {
        b = max(b, margin);
        b /= b.x + b.y + b.z;
        // The bound of the point actually rebuilt (the margin only raised small terms).
        error_bound = max(error_bound, hit_error_bound(b, a0, a1, a2));
    }

    // The hit point from the vertices (more accurate than origin + t·dir), and normals
    // transformed with the inverse transpose, so the front side stays the CCW side in
    // object space even under mirroring transforms (as glTF defines).
    vec3 p_object = b.x * p0 + b.y * p1 + b.z * p2;
    mat3 normal_to_world = transpose(mat3(world_to_object));
    vec3 geo_normal = normalize(normal_to_world * cross(p1 - p0, p2 - p0));
    vec3 shading_normal = geo_normal;
    // The object-space normal the tangent frame is built around (normal maps).
    vec3 shading_normal_object = normalize(cross(p1 - p0, p2 - p0));
#ifdef FEATURE_VERTEX_NORMALS
    if (inst.normals != 0ul) {
        NormalBuffer normals = NormalBuffer(inst.normals);
        vec3 n = b.x * normals.v[tri.x] + b.y * normals.v[tri.y] + b.z * normals.v[tri.z];
        if (dot(n, n) > 1e-12) shading_normal_object = normalize(n);
        vec3 n_world = normal_to_world * n;
        // Opposing vertex normals can cancel: fall back to the geometric normal.
        if (dot(n_world, n_world) > 1e-12) shading_normal = normalize(n_world);
    }
#endif
    // The bound carried through the instance transform (pbrt-v4's Transform of a Point3fi:
    // (γ3 + 1)|M| e + γ3 (|M p| + |t|)).
    mat4x3 m = object_to_world;
    mat3 abs_m = mat3(abs(m[0]), abs(m[1]), abs(m[2]));
    vec3 error_object = vec3(error_bound);
    payload.position = m * vec4(p_object, 1.0);
    payload.position_error = (gamma_bound(3.0) + 1.0) * (abs_m * error_object)
                           + gamma_bound(3.0) * (abs_m * abs(p_object) + abs(m[3]));
    payload.hit = 1u;
    payload.geo_normal = geo_normal;
    payload.material = MaterialIdBuffer(inst.material_ids).v[primitive];
    payload.shading_normal = shading_normal;
    payload.primitive = uint(primitive);
    payload.instance = uint(custom_index);
    payload.light = inst.light_ids != 0ul ? LightIdBuffer(inst.light_ids).v[primitive] : NO_LIGHT;
    payload.uv = vec2(0.0);
    payload.uv_area_ratio = 0.0;
    payload.tangent = vec3(0.0);
    payload.bitangent = vec3(0.0);
#ifdef FEATURE_TEXTURES
    if (inst.uvs != 0ul) {
        UvBuffer uvs = UvBuffer(inst.uvs);
        vec2 t0 = uvs.v[tri.x], t1 = uvs.v[tri.y], t2 = uvs.v[tri.z];
        payload.uv = b.x * t0 + b.y * t1 + b.z * t2;
        // Both areas doubled: their ratio is the texture's density per world area (in uv²).
        vec2 d1 = t1 - t0, d2 = t2 - t0;
        float uv_area = abs(d1.x * d2.y - d1.y * d2.x);
        mat3 linear = mat3(m);
        float world_area = length(cross(linear * (p1 - p0), linear * (p2 - p0)));
        payload.uv_area_ratio = uv_area / max(world_area, 1e-30);
#ifdef FEATURE_NORMAL_MAPS
        if (inst.tangents != 0ul) {
            TangentBuffer tangents = TangentBuffer(inst.tangents);
            vec4 t = b.x * tangents.v[tri.x] + b.y * tangents.v[tri.y] + b.z * tangents.v[tri.z];
            // The bitangent in object space (glTF: cross(normal, tangent) · w), then both as
            // tangent vectors through the instance transform: mirroring keeps the frame right.
            vec3 n_object = shading_normal_object;
            float w = tangents.v[tri.x].w;
            payload.tangent = linear * t.xyz;
            payload.bitangent = linear * (cross(n_object, t.xyz) * w);
        }
#endif
    }
#endif
    return payload;
}
