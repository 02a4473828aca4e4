// Texture lookups: a material's textures by index into the scene's sampler array (the index
// varies per invocation: nonuniformEXT), at an explicit level of detail — ray-tracing stages
// have no derivatives. Needs common.glsl. docs/scenes.md "Textures" gives the decisions:
// - colour, metallic-roughness and normal textures at the ray-cone LOD of the hit (the cone
//   grows by the camera's pixel spread angle per unit length along the whole path; a hit's
//   footprint is its width over |cos θ|, in texels by the triangle's uv-to-world area ratio);
// - emission always at LOD 0, by NEE at its sampled point and by BSDF rays that hit the light
//   alike, so both MIS sides see one emission function, the one light power is integrated over.

vec2 uv_transform(vec3 row_u, vec3 row_v, vec2 uv) {
    vec3 h = vec3(uv, 1.0);
    return vec2(dot(row_u, h), dot(row_v, h));
}

// `lod_base` = log2(footprint width) + ½ log2(uv area per world area); LOD_ZERO: level 0.
const float LOD_ZERO = -1.0e30;

vec4 texture_at(uint index, vec3 row_u, vec3 row_v, vec2 uv, float lod_base) {
    vec2 size = vec2(textureSize(textures[nonuniformEXT(index)], 0));
    float lod = max(lod_base + 0.5 * log2(size.x * size.y), 0.0);
    return textureLod(textures[nonuniformEXT(index)], uv_transform(row_u, row_v, uv), lod);
}

// The hit's LOD base from the ray cone's width there, the ray direction and the triangle's
// uv-to-world area ratio (all finite: widths and ratios are clamped away from 0).
float texture_lod_base(float cone_width, vec3 direction, vec3 geo_normal, float uv_area_ratio) {
    float cos_theta = max(abs(dot(direction, geo_normal)), 1e-4);
    return log2(max(cone_width, 1e-30) / cos_theta) + 0.5 * log2(max(uv_area_ratio, 1e-30));
}

// The material at a hit with its textures applied (factors × texels, glTF's rule).
GpuMaterial resolve_material(GpuMaterial m, vec2 uv, float lod_base) {
    if (m.base_color_texture != NO_TEXTURE) {
        vec3 t = texture_at(m.base_color_texture, m.base_color_uv_u, m.base_color_uv_v, uv, lod_base).rgb;
        if (m.kind == MATERIAL_DIELECTRIC) m.transmittance *= t;
        else if (m.kind == MATERIAL_MIRROR) m.specular *= t;
        else m.base_color *= t;
    }
    if (m.metal_rough_texture != NO_TEXTURE) {
        // glTF: G scales roughness, B metallic.
        vec4 t = texture_at(m.metal_rough_texture, m.metal_rough_uv_u, m.metal_rough_uv_v, uv, lod_base);
        float roughness = m.roughness * t.g;
        m.alpha = clamp(roughness * roughness, MIN_GGX_ALPHA, 1.0);
        m.metallic *= t.b;
    }
    if (m.emissive_texture != NO_TEXTURE)
        m.emission *= texture_at(m.emissive_texture, m.emissive_uv_u, m.emissive_uv_v, uv, LOD_ZERO).rgb;
    return m;
}

// The emitted radiance factor of material `m` at uv (1 without an emissive texture).
vec3 emission_texture_at(GpuMaterial m, vec2 uv) {
    if (m.emissive_texture == NO_TEXTURE) return vec3(1.0);
    return texture_at(m.emissive_texture, m.emissive_uv_u, m.emissive_uv_v, uv, LOD_ZERO).rgb;
}

// The shading normal with the material's tangent-space normal map applied (glTF: xy in
// [−1, 1] scaled by normalScale, z up along the interpolated normal; the tangent frame is
// Gram–Schmidt orthonormalised against it).
vec3 normal_mapped(GpuMaterial m, vec3 n, vec3 tangent, vec3 bitangent, vec2 uv, float lod_base) {
    if (m.normal_texture == NO_TEXTURE || dot(tangent, tangent) == 0.0) return n;
    vec3 t = texture_at(m.normal_texture, m.normal_uv_u, m.normal_uv_v, uv, lod_base).xyz * 2.0 - 1.0;
    t.xy *= m.normal_scale;
    vec3 T = tangent - n * dot(n, tangent);
    if (dot(T, T) < 1e-12) return n;
    T = normalize(T);
    vec3 B = bitangent - n * dot(n, bitangent) - T * dot(T, bitangent);
    B = dot(B, B) < 1e-12 ? cross(n, T) : normalize(B);
    vec3 mapped = T * t.x + B * t.y + n * t.z;
    return dot(mapped, mapped) > 1e-12 ? normalize(mapped) : n;
}

// Whether material m is solid at uv: not alpha-masked, or base alpha × the base-colour
// texture's alpha at LOD 0 (holes stay where they are at any distance: a coarse mip's mean
// alpha would grow or shrink them) reaches the cutoff.
bool alpha_solid_at(GpuMaterial m, vec2 uv) {
    if (m.alpha_cutoff < 0.0) return true;
    float alpha = m.base_alpha;
    if (m.base_color_texture != NO_TEXTURE)
        alpha *= texture_at(m.base_color_texture, m.base_color_uv_u, m.base_color_uv_v, uv, LOD_ZERO).a;
    return alpha >= m.alpha_cutoff;
}

// alpha_solid_at for a candidate hit (instance custom index, primitive, barycentrics): what
// the any-hit shader and the ray-query loops ask before accepting a hit.
bool alpha_solid(uint custom_index, uint primitive, vec2 barycentrics) {
    GpuInstance inst = instance_at(custom_index);
    GpuMaterial m = material_at(MaterialIdBuffer(inst.material_ids).v[primitive]);
    if (m.alpha_cutoff < 0.0) return true;
    vec2 uv = vec2(0.0);
    if (inst.uvs != 0ul) {
        uvec3 tri = IndexBuffer(inst.indices).v[primitive];
        UvBuffer uvs = UvBuffer(inst.uvs);
        uv = (1.0 - barycentrics.x - barycentrics.y) * uvs.v[tri.x] + barycentrics.x * uvs.v[tri.y]
           + barycentrics.y * uvs.v[tri.z];
    }
    return alpha_solid_at(m, uv);
}

// Texture coordinates of the point `p` on triangle `primitive` of instance `instance`, whose
// world vertices are p0, p1, p2 (a triangle light: its sampled point).
vec2 triangle_uv_at(uint instance, uint primitive, vec3 p0, vec3 p1, vec3 p2, vec3 p) {
    GpuInstance inst = instance_at(instance);
    if (inst.uvs == 0ul) return vec2(0.0);
    vec3 e1 = p1 - p0, e2 = p2 - p0, d = p - p0;
    float d11 = dot(e1, e1), d12 = dot(e1, e2), d22 = dot(e2, e2);
    float d1 = dot(d, e1), d2 = dot(d, e2);
    float det = d11 * d22 - d12 * d12;
    vec2 b = det > 0.0 ? vec2(d22 * d1 - d12 * d2, d11 * d2 - d12 * d1) / det : vec2(1.0 / 3.0);
    b = clamp(b, 0.0, 1.0);
    uvec3 tri = IndexBuffer(inst.indices).v[primitive];
    UvBuffer uvs = UvBuffer(inst.uvs);
    return (1.0 - b.x - b.y) * uvs.v[tri.x] + b.x * uvs.v[tri.y] + b.y * uvs.v[tri.z];
}
