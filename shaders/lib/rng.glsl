// Counter-based random numbers. Twin of src/base/sampling/rng.rs (bit for bit).

uint pcg_hash(uint v) {
    uint state = v * 747796405u + 2891336453u;
    uint word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

struct Rng { uint state; };

Rng rng_new(uint pixel, uint sample_index, uint seed) {
    return Rng(pcg_hash(pixel ^ pcg_hash(sample_index ^ pcg_hash(seed))));
}

// The next 32 random bits.
uint rng_next_bits(inout Rng rng) {
    rng.state = rng.state * 747796405u + 2891336453u;
    uint word = ((rng.state >> ((rng.state >> 28u) + 4u)) ^ rng.state) * 277803737u;
    return (word >> 22u) ^ word;
}

// A uniform number in [0, 1) from the top 24 of the next 32 bits.
float rng_next(inout Rng rng) {
    return float(rng_next_bits(rng) >> 8u) * (1.0 / 16777216.0);
}

vec2 rng_next_2d(inout Rng rng) {
    float a = rng_next(rng);
    float b = rng_next(rng);
    return vec2(a, b);
}
