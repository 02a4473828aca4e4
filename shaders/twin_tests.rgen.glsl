#version 460
// Test entry point (Renderer::run_shader_twin): launch i draws its random numbers exactly as
// the CPU twin does (Rng(i, 0, seed): u = next_2d, u3 = next) and runs one routine of the
// shader library, chosen by a TWIN_* define, writing 8 floats to accumulation[2i .. 2i+1].
// `pass.first_sample` carries the routine's parameter (for TWIN_BSDF a material index, bit 31
// set to see the material from its back side; for TWIN_TEXTURE a texture index).
// tests/shader_twins.rs compares the results with src/base/sampling, src/world/materials, src/world/lights.
#include "common.glsl"
#include "lib/rng.glsl"
#include "lib/sampler.glsl"
#include "lib/sampling.glsl"
#include "lib/bsdf.glsl"
#include "lib/environment.glsl"
#include "lib/lights.glsl"
#include "lib/mis.glsl"

layout(location = PAYLOAD_PATH) rayPayloadEXT GpuPathPayload payload;
layout(location = PAYLOAD_SHADOW) rayPayloadEXT uint shadow_visible;
layout(push_constant, scalar) uniform PassBlock { GpuPassConstants pass; };

#ifdef TWIN_WORD_LOADERS
// The tables as arrays of their structs, against which the word loaders are checked.
layout(buffer_reference, scalar, buffer_reference_align = 8) readonly buffer TwinBvhNodes { GpuBvhNode v[]; };
layout(buffer_reference, scalar, buffer_reference_align = 8) readonly buffer TwinBvhTriangles { GpuBvhTriangle v[]; };
layout(buffer_reference, scalar, buffer_reference_align = 8) readonly buffer TwinInstances { GpuInstance v[]; };
layout(buffer_reference, scalar, buffer_reference_align = 8) readonly buffer TwinMaterials { GpuMaterial v[]; };
layout(buffer_reference, scalar, buffer_reference_align = 8) readonly buffer TwinLights { GpuLight v[]; };
layout(buffer_reference, scalar, buffer_reference_align = 8) readonly buffer TwinAlias { GpuAliasEntry v[]; };
layout(buffer_reference, scalar, buffer_reference_align = 8) readonly buffer TwinLightTree { GpuLightTreeNode v[]; };
layout(buffer_reference, scalar, buffer_reference_align = 8) readonly buffer TwinTransforms { GpuInstanceTransform v[]; };
#endif

// Fixed inputs shared with tests/shader_twins.rs.
const vec3 TWIN_POINT = vec3(0.1, 0.2, 0.3);
const vec3 TWIN_WO = vec3(0.4, -0.2, 0.8) * inversesqrt(0.84);

void main() {
    uint i = gl_LaunchIDEXT.y * gl_LaunchSizeEXT.x + gl_LaunchIDEXT.x;
    Rng rng = rng_new(i, 0u, frame.seed);
    vec2 u = rng_next_2d(rng);
    float u3 = rng_next(rng);
    vec4 a = vec4(0.0), b = vec4(0.0);
#if defined(TWIN_COSINE)
    float pdf;
    vec3 w = sample_cosine_hemisphere(u, pdf);
    a = vec4(w, pdf);
    b = vec4(pdf_cosine_hemisphere_solid_angle(w), 0.0, 0.0, 0.0);
#elif defined(TWIN_TRIANGLE_AREA)
    GpuLight l = light_at(0);
    vec2 bary;
    float pdf;
    vec3 y = sample_triangle_area(u, l.p0, l.p1, l.p2, bary, pdf);
    a = vec4(y, pdf);
    b = vec4(bary, pdf_triangle_area(l.p0, l.p1, l.p2), 0.0);
#elif defined(TWIN_SPHERICAL_TRIANGLE)
    GpuLight l = light_at(0);
    vec3 w;
    float pdf;
    bool ok = sample_spherical_triangle(u, TWIN_POINT, l.p0, l.p1, l.p2, w, pdf);
    a = vec4(w, pdf);
    b = vec4(ok ? 1.0 : 0.0, spherical_triangle_solid_angle(TWIN_POINT, l.p0, l.p1, l.p2), 0.0, 0.0);
#elif defined(TWIN_BSDF)
    GpuMaterial m = material_at(pass.first_sample & 0x7fffffffu);
    BsdfSample s;
    bool ok = bsdf_sample(m, TWIN_WO, (pass.first_sample >> 31u) == 0u, vec3(u, u3), s);
    a = vec4(s.wi, ok ? s.pdf_solid_angle : -1.0);
    // The density bsdf_pdf_solid_angle gives the sampled direction (a delta lobe: its
    // discrete probability, which only the sample knows).
    b = vec4(s.weight, ok ? (s.is_delta ? s.pdf_solid_angle : bsdf_pdf_solid_angle(m, TWIN_WO, s.wi)) : -1.0);
#elif defined(TWIN_ENVIRONMENT)
    float pdf;
    vec3 w = sample_environment(u, pdf);
    a = vec4(w, pdf);
    b = vec4(environment_pdf_solid_angle(w), environment_radiance(w).x, 0.0, 0.0);
#elif defined(TWIN_LIGHT_SELECTION)
    // A shading point around TWIN_POINT and a normal from the launch's random numbers (the
    // twin draws them alike), then the selection word and, for the tree, one word per level.
    vec3 p = TWIN_POINT + 4.0 * vec3(u, u3) - 2.0;
    vec3 n = normalize(vec3(rng_next(rng), rng_next(rng), rng_next(rng)) - 0.5);
    float pmf;
    uint k = light_select(rng_next_bits(rng), rng, p, n, pmf);
    // NEE's pmf and the one the MIS side reads for the same light and point.
    a = vec4(float(k), pmf, light_pmf(k, p, n), 0.0);
#elif defined(TWIN_SAMPLER) || defined(TWIN_SAMPLER_DIRECTION)
    // Sample i of pixel `pass.first_sample` under frame.sampler_kind: the camera jitter, then
    // bounce 3's draws in the integrator's order (32 light-selection bits in two exact halves).
    PathSampler ps = path_sampler_new(pass.first_sample, i, frame.seed);
    vec2 jitter = sampler_camera(ps);
    sampler_start_bounce(ps, 3u);
    uint bits = sampler_bits(ps, SAMPLER_SLOT_LIGHT_SELECT);
    vec2 light = sampler_2d(ps, SAMPLER_SLOT_LIGHT_POINT);
    float lobe = sampler_1d(ps, SAMPLER_SLOT_LOBE);
    vec2 dir = sampler_2d(ps, SAMPLER_SLOT_DIRECTION);
    float rr = sampler_1d(ps, SAMPLER_SLOT_ROULETTE);
#if defined(TWIN_SAMPLER)
    a = vec4(jitter, float(bits >> 16u), float(bits & 0xffffu));
    b = vec4(light, lobe, rr);
#else
    a = vec4(dir, 0.0, 0.0);
#endif
#elif defined(TWIN_TEXTURE)
    // Texture `pass.first_sample` at LOD 0 with its own sampler, at uv in [−1, 2)² (every
    // wrap): the device twin of Texture::eval_level0, which light power integrates with.
    vec2 uv = 3.0 * u - 1.0;
    a = textureLod(textures[nonuniformEXT(pass.first_sample)], uv, 0.0);
    b = vec4(uv, 0.0, 0.0);
#elif defined(TWIN_WORD_LOADERS)
    // Element i of table `pass.first_sample`, read by its generated word loader
    // (`GlslStruct::glsl_word_loader`) and as the struct itself: a.x is 1 where every member
    // is equal.
    bool same = false;
    switch (pass.first_sample) {
    case 0u: same = load_GpuBvhNode(frame.bvh_nodes, i) == TwinBvhNodes(frame.bvh_nodes).v[i]; break;
    case 1u: same = load_GpuBvhTriangle(frame.bvh_triangles, i) == TwinBvhTriangles(frame.bvh_triangles).v[i]; break;
    case 2u: same = load_GpuInstance(frame.instances, i) == TwinInstances(frame.instances).v[i]; break;
    case 3u: same = load_GpuMaterial(frame.materials, i) == TwinMaterials(frame.materials).v[i]; break;
    case 4u: same = load_GpuLight(frame.lights, i) == TwinLights(frame.lights).v[i]; break;
    case 5u: same = load_GpuAliasEntry(frame.light_alias, i) == TwinAlias(frame.light_alias).v[i]; break;
    case 6u: same = load_GpuLightTreeNode(frame.light_tree_nodes, i) == TwinLightTree(frame.light_tree_nodes).v[i]; break;
    case 7u: same = load_GpuInstanceTransform(frame.instance_transforms, i) == TwinTransforms(frame.instance_transforms).v[i]; break;
    }
    a = vec4(same ? 1.0 : 0.0, 0.0, 0.0, 0.0);
#elif defined(TWIN_MIS)
    // Weights of the two strategies for a light-sampled direction: must sum to 1.
    float p_light = 0.1 + 10.0 * u.x, p_bsdf = 0.1 + 10.0 * u.y;
    a = vec4(mis_weight(p_light, p_bsdf), mis_weight(p_bsdf, p_light), p_light, p_bsdf);
#endif
    accumulation[2u * i] = a;
    accumulation[2u * i + 1u] = b;
}
