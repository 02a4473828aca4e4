#version 460
// Reports the hit surface to raygen: position, normals, material.
#include "common.glsl"

layout(location = PAYLOAD_PATH) rayPayloadInEXT PathPayload payload;
hitAttributeEXT vec2 hit_barycentrics;

void main() {
    GpuInstance inst = instances[gl_InstanceCustomIndexEXT];
    uvec3 tri = IndexBuffer(inst.indices).v[gl_PrimitiveID];
    PositionBuffer positions = PositionBuffer(inst.positions);
    vec3 p0 = positions.v[tri.x];
    vec3 p1 = positions.v[tri.y];
    vec3 p2 = positions.v[tri.z];
    vec3 b = vec3(1.0 - hit_barycentrics.x - hit_barycentrics.y, hit_barycentrics.x, hit_barycentrics.y);

    // The hit point from the vertices (more accurate than origin + t·dir), and normals
    // transformed with the inverse transpose, so the front side stays the CCW side in
    // object space even under mirroring transforms (as glTF defines).
    vec3 p_object = b.x * p0 + b.y * p1 + b.z * p2;
    mat3 normal_to_world = transpose(mat3(gl_WorldToObjectEXT));
    vec3 geo_normal = normalize(normal_to_world * cross(p1 - p0, p2 - p0));
    vec3 shading_normal = geo_normal;
#ifdef FEATURE_VERTEX_NORMALS
    if (inst.normals != 0ul) {
        NormalBuffer normals = NormalBuffer(inst.normals);
        vec3 n = b.x * normals.v[tri.x] + b.y * normals.v[tri.y] + b.z * normals.v[tri.z];
        vec3 n_world = normal_to_world * n;
        // Opposing vertex normals can cancel: fall back to the geometric normal.
        if (dot(n_world, n_world) > 1e-12) shading_normal = normalize(n_world);
    }
#endif
    payload.position = gl_ObjectToWorldEXT * vec4(p_object, 1.0);
    payload.hit = 1u;
    payload.geo_normal = geo_normal;
    payload.material = MaterialIdBuffer(inst.material_ids).v[gl_PrimitiveID];
    payload.shading_normal = shading_normal;
    payload.primitive = uint(gl_PrimitiveID);
    payload.instance = uint(gl_InstanceCustomIndexEXT);
    payload.light = inst.light_ids != 0ul ? LightIdBuffer(inst.light_ids).v[gl_PrimitiveID] : NO_LIGHT;
}
