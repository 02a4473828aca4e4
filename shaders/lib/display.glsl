// What the inspector shows of an accumulation: the layer value of a pixel (the GLSL twin of
// Renderer::aov_layers' normalisation, src/render/aov.rs), the scalar false colour maps, and
// the colour maps. Shared by display.frag.glsl and display_scalar.comp.glsl.
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#extension GL_EXT_buffer_reference : require
#include "shared_layout.glsl"

layout(push_constant, scalar) uniform DisplayBlock { GpuDisplayParams display; };
// The accumulations, by address (see GpuFrameParams for why).
layout(buffer_reference, scalar, buffer_reference_align = 16) readonly buffer DisplayVec4Buffer { vec4 v[]; };
#define accumulation_a DisplayVec4Buffer(display.accumulation_a).v
#define aov_a DisplayVec4Buffer(display.aov_a).v
#define accumulation_b DisplayVec4Buffer(display.accumulation_b).v
#define aov_b DisplayVec4Buffer(display.aov_b).v

// The layer value from a pixel's main accumulation (mean, n), (M2, non-finite) and AOV sum.
vec4 layer_from(vec4 main0, vec4 main1, vec4 aov) {
    float n = main0.w;
    if (display.layer == DISPLAY_LAYER_BEAUTY) return vec4(main0.rgb, 0.0);
    if (display.layer == DISPLAY_LAYER_VARIANCE) return n > 1.0 ? vec4(main1.rgb / (n - 1.0), 0.0) : vec4(0.0);
    if (display.layer == DISPLAY_LAYER_SPP) return vec4(n);
    if (display.layer == DISPLAY_LAYER_NAN_INF) return vec4(main1.w);
    if (display.normalization == DISPLAY_NORM_PER_SAMPLE) return n > 0.0 ? vec4(aov.rgb / n, 0.0) : vec4(0.0);
    if (display.normalization == DISPLAY_NORM_PER_EVENT) return aov.w > 0.0 ? vec4(aov.rgb / aov.w, 0.0) : vec4(0.0);
    if (display.normalization == DISPLAY_NORM_CLASS_FRACTIONS) {
        float total = aov.x + aov.y + aov.z + aov.w;
        return total > 0.0 ? aov / total : vec4(0.0);
    }
    return aov; // DISPLAY_NORM_FIRST_SAMPLE
}

uint display_pixel_count() { return display.image_size.x * display.image_size.y; }

vec4 layer_a(uint p) {
    vec4 aov = display.layer == DISPLAY_LAYER_AOV ? aov_a[p * display.aov_count + display.aov_slot] : vec4(0.0);
    return layer_from(accumulation_a[2u * p], accumulation_a[2u * p + 1u], aov);
}

vec4 layer_b(uint p) {
    vec4 aov = display.layer == DISPLAY_LAYER_AOV ? aov_b[p * display.aov_count + display.aov_slot] : vec4(0.0);
    return layer_from(accumulation_b[2u * p], accumulation_b[2u * p + 1u], aov);
}

bool has_nonfinite_a(uint p) { return accumulation_a[2u * p + 1u].w > 0.0; }
bool has_nonfinite_b(uint p) { return accumulation_b[2u * p + 1u].w > 0.0; }

float display_luminance(vec3 c) { return dot(c, vec3(0.2126, 0.7152, 0.0722)); }

// The scalar a false colour shows: luminance of per-sample (radiance-like) layers, the first
// channel of the others (as the false-colour PNGs, src/output/false_colour.rs).
float layer_scalar(vec4 v) {
    bool radiance_like = display.layer == DISPLAY_LAYER_BEAUTY || display.layer == DISPLAY_LAYER_VARIANCE
                      || (display.layer == DISPLAY_LAYER_AOV && display.normalization == DISPLAY_NORM_PER_SAMPLE);
    return radiance_like ? display_luminance(v.rgb) : v.x;
}

// Signed relative difference of A against B, in the relMSE's measure: (a − b) / √(b² + 0.01).
float relative_difference(vec4 a, vec4 b) {
    float la = layer_scalar(a), lb = layer_scalar(b);
    return (la - lb) / sqrt(lb * lb + 0.01);
}
