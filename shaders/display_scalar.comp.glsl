#version 460
// The scalar the display maps, one float per pixel, for the inspector's false-colour range
// (a percentile on the host, a few times a second): the layer's scalar of A, or |relative
// difference| of A and B in the difference view.
#extension GL_EXT_scalar_block_layout : require
#include "lib/display.glsl"

layout(local_size_x = 64) in;
layout(set = 0, binding = DISPLAY_BINDING_SCALARS, scalar) writeonly buffer Scalars { float scalars[]; };

void main() {
    uint p = gl_GlobalInvocationID.x;
    if (p >= display_pixel_count()) return;
    scalars[p] = display.compare == DISPLAY_COMPARE_DIFFERENCE ? abs(relative_difference(layer_a(p), layer_b(p)))
                                                               : layer_scalar(layer_a(p));
}
