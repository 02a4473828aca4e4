#version 460
// A path ray escaped: report the environment radiance along it.
#include "common.glsl"
#include "lib/environment.glsl"

layout(location = PAYLOAD_PATH) rayPayloadInEXT GpuPathPayload payload;

void main() {
    payload.hit = 0u;
    payload.env_radiance = environment_radiance(gl_WorldRayDirectionEXT);
}
