//! Counter-based random numbers: a PCG hash seeds a PCG32 (RXS-M-XS) stream per
//! (pixel, sample, seed). Twin of `shaders/lib/rng.glsl`, bit for bit.

/// The PCG RXS-M-XS output permutation of one LCG step (Jarzynski & Olano 2020, "Hash
/// Functions for GPU Rendering").
pub fn pcg_hash(v: u32) -> u32 {
    let state = v.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
    let word = ((state >> ((state >> 28) + 4)) ^ state).wrapping_mul(277_803_737);
    (word >> 22) ^ word
}

/// A random stream for one path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rng {
    pub state: u32,
}

impl Rng {
    /// The stream of sample `sample` of pixel `pixel` under the render's `seed`.
    pub fn new(pixel: u32, sample: u32, seed: u32) -> Self {
        Rng { state: pcg_hash(pixel ^ pcg_hash(sample ^ pcg_hash(seed))) }
    }

    /// The next 32 random bits.
    pub fn next_u32(&mut self) -> u32 {
        self.state = self.state.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
        let word = ((self.state >> ((self.state >> 28) + 4)) ^ self.state).wrapping_mul(277_803_737);
        (word >> 22) ^ word
    }

    /// A uniform number in [0, 1) from the top 24 of the next 32 bits (exact in f32).
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }

    pub fn next_2d(&mut self) -> [f32; 2] {
        [self.next_f32(), self.next_f32()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_mean_and_range() {
        let mut rng = Rng::new(7, 3, 1);
        let n = 200_000;
        let mut sum = 0.0f64;
        for _ in 0..n {
            let x = rng.next_f32();
            assert!((0.0..1.0).contains(&x));
            sum += x as f64;
        }
        // Mean of U[0,1) has standard deviation sqrt(1/12/n).
        let se = (1.0 / 12.0 / n as f64).sqrt();
        assert!((sum / n as f64 - 0.5).abs() < 4.0 * se);
    }

    #[test]
    fn streams_differ_by_pixel_sample_and_seed() {
        let a = Rng::new(1, 0, 0).next_f32();
        assert_ne!(a, Rng::new(2, 0, 0).next_f32());
        assert_ne!(a, Rng::new(1, 1, 0).next_f32());
        assert_ne!(a, Rng::new(1, 0, 1).next_f32());
        assert_eq!(a, Rng::new(1, 0, 0).next_f32());
    }
}
