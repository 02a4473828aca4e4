#version 460
// Alpha-masked and single-sided geometry (FEATURE_ALPHA_MASK): a candidate hit in a hole of
// a glTF MASK material is ignored, for path and shadow rays alike (lib/textures.glsl).
#include "common.glsl"

hitAttributeEXT vec2 hit_barycentrics;

void main() {
    if (!alpha_solid(uint(gl_InstanceCustomIndexEXT), uint(gl_PrimitiveID), hit_barycentrics)) ignoreIntersectionEXT;
}
