// The path's random numbers (`--sampler`, frame.sampler_kind): independent PCG32 numbers, or an
// Owen-scrambled, index-shuffled Sobol sequence padded per dimension (Burley 2020). Twin of
// src/base/sampling/sobol.rs, bit for bit; docs/next-event-estimation.md "Samplers" gives the dimension budget:
//   dimension 0                    camera jitter (2-D)
//   1 + 5b + SLOT_LIGHT_SELECT     bounce b: which light (32 bits)
//   1 + 5b + SLOT_LIGHT_POINT      bounce b: the point on the light (2-D)
//   1 + 5b + SLOT_LOBE             bounce b: the BSDF lobe (1-D)
//   1 + 5b + SLOT_DIRECTION        bounce b: the BSDF direction (2-D)
//   1 + 5b + SLOT_ROULETTE         bounce b: Russian roulette (1-D)
// Independent sampling ignores the dimensions and draws in call order (the order above).
// Needs lib/rng.glsl.

struct PathSampler {
    Rng rng;
    uint pixel_seed;
    uint index;
    uint bounce;
};

// With frame.error_estimate the samples form two independent halves: sample s belongs to
// half (c & 1) of block c = s / B (B = 1, or ReSTIR's chain length, so that a chain's samples
// stay in one half), and takes index (c >> 1)·B + s mod B of its half's own sequence under its
// own seed — two independent renders of half the samples each, whose difference estimates the
// error (Renderer::error_estimate). Without it: the sample's own index and the render's seed.
// The block of samples kept in one half: a ReSTIR chain (its samples depend on each other
// through the history), or one sample.
uint error_estimate_block() {
#ifdef RESTIR
    return frame.restir_chain;
#else
    return 1u;
#endif
}

// Sample `sample_index`'s place in the blocks: ReSTIR's chains are counted from where the
// chain offset puts them; single samples by their own index.
uint error_estimate_position(uint sample_index) {
    return error_estimate_block() > 1u ? sample_index + frame.restir_chain_offset : sample_index;
}

// The half (0 or 1) sample `sample_index` belongs to.
uint error_estimate_half(uint sample_index) {
    return (error_estimate_position(sample_index) / error_estimate_block()) & 1u;
}

PathSampler path_sampler_new(uint pixel, uint sample_index, uint seed) {
    if (frame.error_estimate != 0u) {
        uint block = error_estimate_block();
        uint s = error_estimate_position(sample_index);
        uint c = s / block;
        sample_index = (c >> 1u) * block + s % block;
        // Half 1's seed: an independent scramble and independent random streams.
        if ((c & 1u) != 0u) seed = pcg_hash(seed ^ 0x68bc21ebu);
    }
    return PathSampler(rng_new(pixel, sample_index, seed), pcg_hash(pixel ^ pcg_hash(seed ^ 0x5851f42du)), sample_index,
                       0u);
}

// Bounce `bounce`'s draws come next (b above).
void sampler_start_bounce(inout PathSampler s, uint bounce) { s.bounce = bounce; }

// Laine & Karras' permutation of bit-reversed values (an Owen scramble, see the twin).
uint laine_karras_permutation(uint x, uint seed) {
    x += seed;
    x ^= x * 0x6c50b47cu;
    x ^= x * 0xb82f1e52u;
    x ^= x * 0xc7afe638u;
    x ^= x * 0x8d22f6e6u;
    return x;
}

uint nested_uniform_scramble(uint x, uint seed) {
    return bitfieldReverse(laine_karras_permutation(bitfieldReverse(x), seed));
}

// Sobol's second dimension (polynomial x + 1) of `index`, 32-bit fixed point: the Pascal
// matrix mod 2 on the van der Corput bits, as a subset-XOR transform (see the twin).
uint sobol_second_dimension(uint index) {
    uint x = bitfieldReverse(index);
    x ^= (x & 0x55555555u) << 1u;
    x ^= (x & 0x33333333u) << 2u;
    x ^= (x & 0x0f0f0f0fu) << 4u;
    x ^= (x & 0x00ff00ffu) << 8u;
    x ^= (x & 0x0000ffffu) << 16u;
    return x;
}

// Seeds of one dimension: index shuffle, x scramble, y scramble.
uvec3 sobol_dimension_seeds(uint pixel_seed, uint dimension) {
    uint s0 = pcg_hash(pixel_seed ^ pcg_hash(dimension + 0x9e3779b9u));
    uint s1 = pcg_hash(s0);
    return uvec3(s0, s1, pcg_hash(s1));
}

float sampler_unit_float(uint bits) { return float(bits >> 8u) * (1.0 / 16777216.0); }

uint sobol_bits(uint pixel_seed, uint index, uint dimension) {
    uvec3 seeds = sobol_dimension_seeds(pixel_seed, dimension);
    uint i = nested_uniform_scramble(index, seeds.x);
    return nested_uniform_scramble(bitfieldReverse(i), seeds.y);
}

vec2 sobol_2d(uint pixel_seed, uint index, uint dimension) {
    uvec3 seeds = sobol_dimension_seeds(pixel_seed, dimension);
    uint i = nested_uniform_scramble(index, seeds.x);
    return vec2(sampler_unit_float(nested_uniform_scramble(bitfieldReverse(i), seeds.y)),
                sampler_unit_float(nested_uniform_scramble(sobol_second_dimension(i), seeds.z)));
}

uint sampler_dimension(PathSampler s, uint slot) { return 1u + s.bounce * SAMPLER_DIMENSIONS_PER_BOUNCE + slot; }

// 32 random bits for `slot` of the current bounce.
uint sampler_bits(inout PathSampler s, uint slot) {
    if (frame.sampler_kind == SAMPLER_SOBOL) return sobol_bits(s.pixel_seed, s.index, sampler_dimension(s, slot));
    return rng_next_bits(s.rng);
}

// A number in [0, 1) for `slot` of the current bounce.
float sampler_1d(inout PathSampler s, uint slot) {
    if (frame.sampler_kind == SAMPLER_SOBOL) return sampler_unit_float(sobol_bits(s.pixel_seed, s.index, sampler_dimension(s, slot)));
    return rng_next(s.rng);
}

// A point in [0, 1)² for `slot` of the current bounce.
vec2 sampler_2d(inout PathSampler s, uint slot) {
    if (frame.sampler_kind == SAMPLER_SOBOL) return sobol_2d(s.pixel_seed, s.index, sampler_dimension(s, slot));
    return rng_next_2d(s.rng);
}

// NEE splitting (frame.light_samples): the j-th of the n light samples of the current bounce.
// Sobol takes point s·n + j of the slot's dimension (each path sample s its own n points of the
// same padded sequence, each uniform on its own); independent sampling draws in call order.
// With n = 1, j = 0 these are sampler_bits and sampler_2d themselves (point s), bit for bit.
uint sampler_bits_split(inout PathSampler s, uint slot, uint j, uint n) {
    if (frame.sampler_kind == SAMPLER_SOBOL) return sobol_bits(s.pixel_seed, s.index * n + j, sampler_dimension(s, slot));
    return rng_next_bits(s.rng);
}

vec2 sampler_2d_split(inout PathSampler s, uint slot, uint j, uint n) {
    if (frame.sampler_kind == SAMPLER_SOBOL) return sobol_2d(s.pixel_seed, s.index * n + j, sampler_dimension(s, slot));
    return rng_next_2d(s.rng);
}

// The camera jitter (dimension 0).
vec2 sampler_camera(inout PathSampler s) {
    if (frame.sampler_kind == SAMPLER_SOBOL) return sobol_2d(s.pixel_seed, s.index, SAMPLER_CAMERA_DIMENSION);
    return rng_next_2d(s.rng);
}
