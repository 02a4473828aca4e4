// Declarations every ray-tracing stage shares: extensions, bindings, payloads.
#ifdef RAY_QUERY_KERNEL
// A compute shader that traces with ray queries (trace_bench.comp.glsl).
#extension GL_EXT_ray_query : require
#else
#extension GL_EXT_ray_tracing : require
#endif
#extension GL_EXT_scalar_block_layout : require
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#extension GL_EXT_nonuniform_qualifier : require

#ifdef LIGHT_STATS
#extension GL_EXT_shader_atomic_float : require
#endif
#ifdef SHADER_EXECUTION_REORDER
// `--invocation-reorder` (lib/trace_pipeline.glsl): NVIDIA's shader execution reordering.
#extension GL_NV_shader_invocation_reorder : require
#endif

// The generated loaders of shared structs as 64-bit words (`GlslStruct::glsl_word_loader`):
// this file enables the buffer references and 64-bit integers they need.
#define SHARED_WORD_LOADERS 1
#include "shared_layout.glsl"

layout(set = 0, binding = BINDING_TLAS) uniform accelerationStructureEXT tlas;
layout(set = 0, binding = BINDING_FRAME_PARAMS, scalar) readonly buffer FrameParamsBlock { GpuFrameParams frame; };
layout(set = 0, binding = BINDING_COUNTERS, scalar) buffer CountersBlock { GpuCounters counters; };
layout(set = 0, binding = BINDING_LIGHT_STATS, scalar) buffer LightStatsBlock { GpuLightStats light_stats[]; };
// The scene's textures (lib/textures.glsl), as many as it has (one white texel if none).
layout(set = 0, binding = BINDING_TEXTURES) uniform sampler2D textures[];
#ifdef PROBE
// The path probe (lib/probe.glsl): PROBE_MAX_SAMPLES samples × PROBE_MAX_VERTICES vertices.
layout(set = 0, binding = BINDING_PROBE_SAMPLES, scalar) buffer ProbeSamplesBlock { GpuProbeSample probe_samples[]; };
layout(set = 0, binding = BINDING_PROBE_VERTICES, scalar) buffer ProbeVerticesBlock { GpuProbeVertex probe_vertices[]; };
layout(set = 0, binding = BINDING_PROBE_LIGHT_STATS, scalar) buffer ProbeLightStatsBlock { GpuProbeLightStats probe_light_stats[]; };
#endif

// The accumulation buffers, by address (GpuFrameParams): two vec4 per pixel, and AOV_COUNT
// vec4 per pixel (lib/aov.glsl).
layout(buffer_reference, scalar, buffer_reference_align = 16) buffer Vec4Buffer { vec4 v[]; };
#define accumulation Vec4Buffer(frame.accumulation).v
#define aov_accumulation Vec4Buffer(frame.aov_accumulation).v
#define half_accumulation Vec4Buffer(frame.half_accumulation).v

// The scene's read-only tables, by address (GpuFrameParams), not by descriptor: lanes index
// them apart, and lavapipe (Mesa 25.0) loads a storage buffer at per-lane offsets one lane and
// one word at a time, each behind its own bounds check, where an address becomes one gather
// per component. The tables of structs are read by the generated loaders
// (`GlslStruct::glsl_word_loader`, shared_layout.glsl) as 64-bit words, two components per
// gather; `light_at(i)` is element i of the lights, as `lights[i]` would be.
#define instance_at(i) load_GpuInstance(frame.instances, i)
#define material_at(i) load_GpuMaterial(frame.materials, i)
#define light_at(i) load_GpuLight(frame.lights, i)
#define light_alias_at(i) load_GpuAliasEntry(frame.light_alias, i)
// The light tree (lib/lights.glsl, --light-sampler tree): nodes depth-first, and per light the
// bit trail to its leaf (all ones: not in the tree).
#define light_tree_node_at(i) load_GpuLightTreeNode(frame.light_tree_nodes, i)
layout(buffer_reference, scalar, buffer_reference_align = 8) readonly buffer LightTreeTrailTable { uint64_t v[]; };
#define light_tree_trails LightTreeTrailTable(frame.light_tree_trails).v
layout(buffer_reference, scalar, buffer_reference_align = 8) readonly buffer EnvironmentTexelTable { vec3 v[]; };
#define environment_texels EnvironmentTexelTable(frame.environment_texels).v
// Marginal CDF over rows (H + 1 entries), then H conditional CDFs of W + 1 entries.
layout(buffer_reference, scalar, buffer_reference_align = 8) readonly buffer FloatTable { float v[]; };
#define environment_cdf FloatTable(frame.environment_cdf).v

layout(buffer_reference, scalar, buffer_reference_align = 4) readonly buffer PositionBuffer { vec3 v[]; };
layout(buffer_reference, scalar, buffer_reference_align = 4) readonly buffer IndexBuffer { uvec3 v[]; };
layout(buffer_reference, scalar, buffer_reference_align = 4) readonly buffer NormalBuffer { vec3 v[]; };
layout(buffer_reference, scalar, buffer_reference_align = 4) readonly buffer MaterialIdBuffer { uint v[]; };
layout(buffer_reference, scalar, buffer_reference_align = 4) readonly buffer LightIdBuffer { uint v[]; };
layout(buffer_reference, scalar, buffer_reference_align = 4) readonly buffer UvBuffer { vec2 v[]; };
layout(buffer_reference, scalar, buffer_reference_align = 4) readonly buffer TangentBuffer { vec4 v[]; };

// Material facts every kernel needs (the BSDFs themselves are lib/bsdf.glsl).
// Only delta lobes (mirror, glass, fully transmissive metal/rough): NEE is skipped there.
bool material_is_delta(GpuMaterial m) {
    return m.kind == MATERIAL_MIRROR || m.kind == MATERIAL_DIELECTRIC
        || (m.kind == MATERIAL_METAL_ROUGH && (1.0 - clamp(m.metallic, 0.0, 1.0)) * clamp(m.transmission, 0.0, 1.0) >= 1.0);
}

// What the albedo AOV shows: the reflectance a flat colour would have.
vec3 material_albedo(GpuMaterial m) {
    if (m.kind == MATERIAL_MIRROR) return m.specular;
    if (m.kind == MATERIAL_DIELECTRIC) return m.transmittance;
    return m.base_color;
}

// The ray flags every trace uses, both backends: alpha-masked geometry is not opaque (its
// candidate hits are tested: any-hit shader or ray-query loop), and single-sided instances
// (glTF doubleSided false) are culled from behind by every ray, shadow rays too.
#ifdef FEATURE_ALPHA_MASK
#define TRACE_OPACITY_MASK gl_RayFlagsNoneEXT
#else
#define TRACE_OPACITY_MASK gl_RayFlagsOpaqueEXT
#endif
#ifdef FEATURE_SINGLE_SIDED
#define TRACE_OPACITY (TRACE_OPACITY_MASK | gl_RayFlagsCullBackFacingTrianglesEXT)
#else
#define TRACE_OPACITY TRACE_OPACITY_MASK
#endif

// Miss shader indices (order of `misses` in the pipeline).
#define MISS_PATH 0
#define MISS_SHADOW 1
// Payload locations.
#define PAYLOAD_PATH 0
#define PAYLOAD_SHADOW 1

// What the closest-hit and miss shaders report to raygen, which runs the integrator:
// GpuPathPayload (src/base/gpu_types.rs, shared because ReSTIR stores one per pixel).

const float PI = 3.14159265358979323846;
const float INV_PI = 0.31830988618379067154;
const float INV_TWO_PI = 0.15915494309189533577;
const float RAY_TMAX = 1.0e30;

// γ(n) = n·u / (1 − n·u), u = 2^-24: the bound on n successive f32 roundings (pbrt-v4).
float gamma_bound(float n) {
    const float u = 5.9604644775390625e-8;
    return n * u / (1.0 - n * u);
}

// Texture lookups (every kernel may shade).
#include "lib/textures.glsl"
