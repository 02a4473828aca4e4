#version 460
// Reports the hit surface to raygen: position (with its rounding bound), normals, material
// (lib/hit.glsl).
#include "common.glsl"
#include "lib/hit.glsl"

layout(location = PAYLOAD_PATH) rayPayloadInEXT GpuPathPayload payload;
hitAttributeEXT vec2 hit_barycentrics;

void main() {
    payload = surface_hit(uint(gl_InstanceCustomIndexEXT), uint(gl_PrimitiveID), hit_barycentrics, gl_ObjectToWorldEXT,
                          gl_WorldToObjectEXT);
}
