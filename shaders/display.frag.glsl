#version 460
// The inspector's image: one layer of the accumulation (or of A and B in compare mode),
// tone-mapped, false-coloured or shown as colour, drawn into the viewport.
#extension GL_EXT_scalar_block_layout : require
#include "lib/display.glsl"

layout(location = 0) out vec4 out_colour;

// Viridis (twin of output::false_colour::viridis: the same degree-6 polynomial fit).
vec3 viridis(float t) {
    const vec3 c0 = vec3(0.27772733, 0.0054073445, 0.3340998);
    const vec3 c1 = vec3(0.10509304, 1.4046135, 1.3845902);
    const vec3 c2 = vec3(-0.33086183, 0.21484756, 0.09509516);
    const vec3 c3 = vec3(-4.6342305, -5.799101, -19.332441);
    const vec3 c4 = vec3(6.22827, 14.179933, 56.69055);
    const vec3 c5 = vec3(4.776385, -13.745145, -65.35303);
    const vec3 c6 = vec3(-5.435456, 4.6458526, 26.312435);
    t = clamp(t, 0.0, 1.0);
    return clamp(c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * (c5 + t * c6))))), 0.0, 1.0);
}

float linear_to_srgb(float x) {
    x = clamp(x, 0.0, 1.0);
    return x <= 0.0031308 ? 12.92 * x : 1.055 * pow(x, 1.0 / 2.4) - 0.055;
}

vec3 encode(vec3 linear) {
    if (display.encode_srgb == 0u) return clamp(linear, 0.0, 1.0);
    return vec3(linear_to_srgb(linear.r), linear_to_srgb(linear.g), linear_to_srgb(linear.b));
}

// Colour maps produce display-ready (already encoded) colours.
vec3 map_value(vec4 v) {
    if (display.mapping == DISPLAY_MAP_TONEMAP) return encode(v.rgb * display.exposure);
    if (display.mapping == DISPLAY_MAP_FALSE_COLOUR) {
        float span = max(display.range_max - display.range_min, 1e-30);
        return viridis((layer_scalar(v) - display.range_min) / span);
    }
    if (display.mapping == DISPLAY_MAP_NORMAL) return encode(0.5 * (v.rgb + 1.0));
    return encode(v.rgb);
}

// Blue (A darker than B) – white – red (A brighter), saturating at ±range_max.
vec3 diverging(float d) {
    float t = clamp(d / max(display.range_max, 1e-30), -1.0, 1.0);
    vec3 towards = t < 0.0 ? vec3(0.23, 0.30, 0.75) : vec3(0.71, 0.02, 0.15);
    return mix(vec3(0.87), towards, abs(t));
}

void main() {
    vec2 uv = (gl_FragCoord.xy - display.viewport_origin) / display.viewport_size;
    uvec2 px = min(uvec2(uv * vec2(display.image_size)), display.image_size - 1u);
    uint p = px.y * display.image_size.x + px.x;
    vec3 colour;
    bool nonfinite;
    if (display.compare == DISPLAY_COMPARE_DIFFERENCE) {
        colour = diverging(relative_difference(layer_a(p), layer_b(p)));
        nonfinite = has_nonfinite_a(p) || has_nonfinite_b(p);
    } else if (display.compare == DISPLAY_COMPARE_SPLIT && uv.x >= display.split) {
        colour = map_value(layer_b(p));
        nonfinite = has_nonfinite_b(p);
    } else {
        colour = map_value(layer_a(p));
        nonfinite = has_nonfinite_a(p);
    }
    if (display.compare == DISPLAY_COMPARE_SPLIT && abs(gl_FragCoord.x - (display.viewport_origin.x + display.split * display.viewport_size.x)) < 1.0)
        colour = vec3(1.0);
    if (display.nan_highlight != 0u && nonfinite) colour = vec3(1.0, 0.0, 1.0);
    out_colour = vec4(colour, 1.0);
}
