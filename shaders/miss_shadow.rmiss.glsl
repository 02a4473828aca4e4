#version 460
// A shadow ray reached its t_max unoccluded.
#include "common.glsl"

layout(location = PAYLOAD_SHADOW) rayPayloadInEXT uint shadow_visible;

void main() {
    shadow_visible = 1u;
}
