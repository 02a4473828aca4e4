//! The sample generators of `--sampler`: independent random numbers (`rng`) or an
//! Owen-scrambled, index-shuffled Sobol sequence padded across dimensions — Burley 2020,
//! "Practical Hash-based Owen Scrambling", the design of pbrt-v4's `PaddedSobolSampler`
//! without its need to know the sample count in advance (the inspector renders open-ended).
//! Twin of `shaders/lib/sampler.glsl`, bit for bit.
//!
//! Every draw of a path has a fixed *dimension* (see [`dimension`]): the camera jitter is
//! dimension 0, and bounce b's draws are `1 + 5b + slot` for the slots below. Each dimension
//! is a 1-D or 2-D Sobol sequence (the first two Sobol dimensions, a (0, 2)-sequence in base
//! 2) whose sample index is shuffled and whose values are Owen-scrambled with hashes of
//! (pixel, seed, dimension). So:
//! - within one dimension, the first 2^k samples of a pixel are a (0, k, 2)-net: every
//!   dyadic box of area 2^-k holds exactly one point (the QMC gain);
//! - different dimensions are independently randomised (padding), as are different pixels,
//!   so pixel estimates stay independent and every single sample is uniformly distributed:
//!   estimates stay unbiased and the statistical tests valid.
//!
//! Draws a routine makes beyond its budget (the rejection sampler's retries) come from the
//! path's independent stream.
use super::rng::pcg_hash;

pub use crate::setting::switches::SamplerKind;

/// The draws of one bounce, in the order the integrator makes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slot {
    /// NEE: which light (32 bits).
    LightSelect = 0,
    /// NEE: the point on the light (2-D).
    LightPoint = 1,
    /// The BSDF lobe (1-D).
    Lobe = 2,
    /// The BSDF direction (2-D).
    Direction = 3,
    /// Russian roulette (1-D).
    Roulette = 4,
}

/// Draws per bounce (the slots of [`Slot`]).
pub const DIMENSIONS_PER_BOUNCE: u32 = 5;

/// The dimension of the camera jitter.
pub const CAMERA_DIMENSION: u32 = 0;

/// The dimension of `slot` at bounce `bounce` (0 = the camera vertex).
pub fn dimension(bounce: u32, slot: Slot) -> u32 {
    1 + bounce * DIMENSIONS_PER_BOUNCE + slot as u32
}

/// Laine & Karras' permutation on bit-reversed values: output bit j depends only on input
/// bits ≤ j, so applied to reversed bits it permutes each digit by the more significant ones
/// — a nested uniform (Owen) scramble, driven by `seed` (Burley 2020, listing 2).
pub fn laine_karras_permutation(mut x: u32, seed: u32) -> u32 {
    x = x.wrapping_add(seed);
    x ^= x.wrapping_mul(0x6c50_b47c);
    x ^= x.wrapping_mul(0xb82f_1e52);
    x ^= x.wrapping_mul(0xc7af_e638);
    x ^= x.wrapping_mul(0x8d22_f6e6);
    x
}

/// Owen scrambling in base 2 of a 32-bit fixed-point value (or of a sample index).
pub fn nested_uniform_scramble(x: u32, seed: u32) -> u32 {
    laine_karras_permutation(x.reverse_bits(), seed).reverse_bits()
}

/// The second Sobol dimension of `index` as 32-bit fixed point: Sobol's generator matrix for
/// the primitive polynomial x + 1 is the Pascal matrix mod 2 (direction numbers v₁ = 1/2,
/// vᵢ = vᵢ₋₁ ⊕ vᵢ₋₁/2), applied to the van der Corput bits `index.reverse_bits()` (the first
/// dimension). By Lucas' theorem it is a subset-XOR transform over the bit positions, five
/// shifts instead of a loop over the index's bits (tested against the loop).
pub fn sobol_second_dimension(index: u32) -> u32 {
    let mut x = index.reverse_bits();
    x ^= (x & 0x5555_5555) << 1;
    x ^= (x & 0x3333_3333) << 2;
    x ^= (x & 0x0f0f_0f0f) << 4;
    x ^= (x & 0x00ff_00ff) << 8;
    x ^= (x & 0x0000_ffff) << 16;
    x
}

/// The seeds of one dimension of one pixel's sequence: index shuffle, x scramble, y scramble.
fn dimension_seeds(pixel_seed: u32, dimension: u32) -> [u32; 3] {
    let s0 = pcg_hash(pixel_seed ^ pcg_hash(dimension.wrapping_add(0x9e37_79b9)));
    let s1 = pcg_hash(s0);
    [s0, s1, pcg_hash(s1)]
}

/// The per-pixel seed of the Sobol sampler (independent across pixels and seeds).
pub fn pixel_seed(pixel: u32, seed: u32) -> u32 {
    pcg_hash(pixel ^ pcg_hash(seed ^ 0x5851_f42d))
}

/// Sample `index` of a 1-D dimension, 32 bits.
pub fn sobol_bits(pixel_seed: u32, index: u32, dimension: u32) -> u32 {
    let [shuffle, scramble, _] = dimension_seeds(pixel_seed, dimension);
    let i = nested_uniform_scramble(index, shuffle);
    nested_uniform_scramble(i.reverse_bits(), scramble)
}

/// 32 bits → [0, 1) from the top 24 (exact in f32), as `Rng::next_f32`.
pub fn unit_float(bits: u32) -> f32 {
    (bits >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// Sample `index` of a 1-D dimension in [0, 1).
pub fn sobol_1d(pixel_seed: u32, index: u32, dimension: u32) -> f32 {
    unit_float(sobol_bits(pixel_seed, index, dimension))
}

/// Sample `index` of a 2-D dimension in [0, 1)².
pub fn sobol_2d(pixel_seed: u32, index: u32, dimension: u32) -> [f32; 2] {
    let [shuffle, sx, sy] = dimension_seeds(pixel_seed, dimension);
    let i = nested_uniform_scramble(index, shuffle);
    [
        unit_float(nested_uniform_scramble(i.reverse_bits(), sx)),
        unit_float(nested_uniform_scramble(sobol_second_dimension(i), sy)),
    ]
}

/// One path's random numbers: the twin of `PathSampler` in `shaders/lib/sampler.glsl`.
#[derive(Debug, Clone, Copy)]
pub struct PathSampler {
    kind: SamplerKind,
    rng: super::rng::Rng,
    pixel_seed: u32,
    index: u32,
    bounce: u32,
}

impl PathSampler {
    /// Sample `index` of pixel `pixel` under the render's `seed`.
    pub fn new(kind: SamplerKind, pixel: u32, index: u32, seed: u32) -> Self {
        PathSampler {
            kind,
            rng: super::rng::Rng::new(pixel, index, seed),
            pixel_seed: pixel_seed(pixel, seed),
            index,
            bounce: 0,
        }
    }

    /// Bounce `bounce`'s draws come next.
    pub fn start_bounce(&mut self, bounce: u32) {
        self.bounce = bounce;
    }

    /// The camera jitter (dimension 0).
    pub fn camera(&mut self) -> [f32; 2] {
        match self.kind {
            SamplerKind::Sobol => sobol_2d(self.pixel_seed, self.index, CAMERA_DIMENSION),
            SamplerKind::Independent => self.rng.next_2d(),
        }
    }

    /// 32 random bits for `slot` of the current bounce.
    pub fn bits(&mut self, slot: Slot) -> u32 {
        match self.kind {
            SamplerKind::Sobol => sobol_bits(self.pixel_seed, self.index, dimension(self.bounce, slot)),
            SamplerKind::Independent => self.rng.next_u32(),
        }
    }

    /// A number in [0, 1) for `slot` of the current bounce.
    pub fn uniform_1d(&mut self, slot: Slot) -> f32 {
        match self.kind {
            SamplerKind::Sobol => sobol_1d(self.pixel_seed, self.index, dimension(self.bounce, slot)),
            SamplerKind::Independent => self.rng.next_f32(),
        }
    }

    /// A point in [0, 1)² for `slot` of the current bounce.
    pub fn uniform_2d(&mut self, slot: Slot) -> [f32; 2] {
        match self.kind {
            SamplerKind::Sobol => sobol_2d(self.pixel_seed, self.index, dimension(self.bounce, slot)),
            SamplerKind::Independent => self.rng.next_2d(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unscrambled sequence is Sobol's second dimension in natural (not Gray-code) order:
    /// direction numbers 1/2, 3/4, 5/8, 15/16 and their XORs — the transform equals the
    /// definition (XOR of the direction numbers of the index's set bits) on every index tried.
    #[test]
    fn the_second_dimension_is_sobols() {
        let first: Vec<f64> = (0..9).map(|i| sobol_second_dimension(i) as f64 / 4_294_967_296.0).collect();
        assert_eq!(first, vec![0.0, 0.5, 0.75, 0.25, 0.625, 0.125, 0.375, 0.875, 0.9375]);
        let by_definition = |index: u32| {
            let (mut x, mut v) = (0u32, 1u32 << 31);
            for bit in 0..32 {
                if index >> bit & 1 != 0 {
                    x ^= v;
                }
                v ^= v >> 1;
            }
            x
        };
        let mut rng = crate::sampling::rng::Rng::new(0, 0, 0);
        for index in (0..4096).chain((0..10_000).map(|_| rng.next_u32())) {
            assert_eq!(sobol_second_dimension(index), by_definition(index), "index {index:#x}");
        }
    }

    /// Owen scrambling is a bijection that keeps dyadic intervals together: values that share
    /// their top k bits still share them after scrambling.
    #[test]
    fn scrambling_permutes_dyadic_intervals() {
        let seed = 0x1234_5678;
        for k in 1..8u32 {
            let mut images = std::collections::HashSet::new();
            for top in 0..(1u32 << k) {
                let a = nested_uniform_scramble(top << (32 - k), seed) >> (32 - k);
                let b = nested_uniform_scramble((top << (32 - k)) | 0x0012_3457 >> k, seed) >> (32 - k);
                assert_eq!(a, b, "k = {k}");
                images.insert(a);
            }
            assert_eq!(images.len(), 1 << k, "a permutation of the {k}-bit intervals");
        }
    }

    /// Every prefix of 2^k samples of every 2-D dimension is a (0, k, 2)-net: each dyadic box
    /// of area 2^-k (2^a × 2^(k−a) cells, every a) holds exactly one point — for several
    /// pixels and dimensions.
    #[test]
    fn two_d_prefixes_are_zero_k_two_nets() {
        for (pixel, dimension) in [(0u32, 0u32), (17, 2), (12345, 4), (99, 31)] {
            let seed = pixel_seed(pixel, 7);
            for k in [4u32, 6, 8] {
                let n = 1u32 << k;
                let points: Vec<[f32; 2]> = (0..n).map(|i| sobol_2d(seed, i, dimension)).collect();
                for a in 0..=k {
                    let (nx, ny) = (1u32 << a, 1u32 << (k - a));
                    let mut cells = vec![0u32; n as usize];
                    for p in &points {
                        let (x, y) = ((p[0] * nx as f32) as u32, (p[1] * ny as f32) as u32);
                        cells[(y * nx + x) as usize] += 1;
                    }
                    assert!(cells.iter().all(|&c| c == 1), "pixel {pixel} dim {dimension} k {k} a {a}: {cells:?}");
                }
            }
        }
    }

    /// 1-D dimensions: every prefix of 2^k samples has one point per interval of 2^-k.
    #[test]
    fn one_d_prefixes_are_stratified() {
        let seed = pixel_seed(3, 0);
        for k in 1..10u32 {
            let mut cells = vec![0u32; 1 << k];
            for i in 0..(1u32 << k) {
                cells[(sobol_bits(seed, i, 5) >> (32 - k)) as usize] += 1;
            }
            assert!(cells.iter().all(|&c| c == 1), "k = {k}");
        }
    }

    /// Projections across dimensions (the padding) and across pixels are independent and
    /// uniform: a chi-square test on a 16 × 16 grid of (dimension d, dimension e) pairs, and of
    /// the same sample index in neighbouring pixels.
    #[test]
    fn padded_projections_and_neighbouring_pixels_are_uniform() {
        use crate::sampling::chi2::chi2_test_unit_square;
        let n = 64u32;
        let mut across_dimensions = Vec::new();
        let mut across_pixels = Vec::new();
        for pixel in 0..256u32 {
            let (s, t) = (pixel_seed(pixel, 0), pixel_seed(pixel + 1, 0));
            for i in 0..n {
                across_dimensions.push([sobol_1d(s, i, dimension(0, Slot::Lobe)) as f64, sobol_2d(s, i, 3)[1] as f64]);
                across_pixels.push([sobol_2d(s, i, 0)[0] as f64, sobol_2d(t, i, 0)[0] as f64]);
            }
        }
        chi2_test_unit_square(&across_dimensions, |_| 1.0, 16, 16).assert_passes("lobe × direction.y");
        chi2_test_unit_square(&across_pixels, |_| 1.0, 16, 16).assert_passes("jitter.x of neighbouring pixels");
    }

    /// QMC pays: the error of integrating a smooth 2-D function with 256 samples is far below
    /// independent sampling's (averaged over pixels), and the mean over pixels is unbiased.
    #[test]
    fn sobol_integrates_a_smooth_function_better_and_without_bias() {
        let f = |p: [f32; 2]| ((p[0] * 3.0).sin() * (p[1] * 2.0).cos() + p[0] * p[1]) as f64;
        // ∫∫ sin(3x) cos(2y) + xy dx dy = (1 − cos 3)/3 · sin(2)/2 + 1/4.
        let exact = (1.0 - 3f64.cos()) / 3.0 * 2f64.sin() / 2.0 + 0.25;
        let (pixels, n) = (200u32, 256u32);
        let (mut sq_sobol, mut sq_indep, mut sum_sobol) = (0.0f64, 0.0f64, 0.0f64);
        for pixel in 0..pixels {
            let s = pixel_seed(pixel, 1);
            let est = (0..n).map(|i| f(sobol_2d(s, i, 3))).sum::<f64>() / n as f64;
            let mut rng = crate::sampling::rng::Rng::new(pixel, 0, 1);
            let ind = (0..n).map(|_| f(rng.next_2d())).sum::<f64>() / n as f64;
            sq_sobol += (est - exact).powi(2);
            sq_indep += (ind - exact).powi(2);
            sum_sobol += est;
        }
        let (mse_sobol, mse_indep) = (sq_sobol / pixels as f64, sq_indep / pixels as f64);
        assert!(mse_sobol * 30.0 < mse_indep, "Sobol MSE {mse_sobol:e} vs independent {mse_indep:e}");
        let mean_error = sum_sobol / pixels as f64 - exact;
        let standard_error = (mse_sobol / pixels as f64).sqrt();
        assert!(mean_error.abs() < 4.0 * standard_error, "bias {mean_error:e} ± {standard_error:e}");
    }
}
