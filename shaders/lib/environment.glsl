// Environment radiance (conventions: docs/scenes.md). Twin of src/world/scene/environment.rs.

vec2 env_direction_to_uv(vec3 d) {
    float u = atan(d.x, -d.z) * INV_TWO_PI;
    u = u - floor(u);
    float v = acos(clamp(d.y, -1.0, 1.0)) * INV_PI;
    return vec2(u, v);
}

vec3 environment_radiance(vec3 d) {
#ifdef FEATURE_ENV_MAP
    vec2 uv = env_direction_to_uv(d);
    uint i = min(uint(uv.x * float(frame.env_width)), frame.env_width - 1u);
    uint j = min(uint(uv.y * float(frame.env_height)), frame.env_height - 1u);
    return environment_texels[j * frame.env_width + i] * frame.env_scale;
#else
    return frame.env_color;
#endif
}
