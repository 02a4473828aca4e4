//! Statistics for tests that must be able to fail: normal tail probabilities, Šidák-corrected
//! thresholds and per-block Z-tests between images with per-pixel variances (as Mitsuba 3's
//! render tests do).
#![forbid(unsafe_code)]

use crate::output::Image;

/// Complementary error function (Numerical Recipes `erfcc`, fractional error < 1.2e-7).
pub fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// P(|Z| > z) for a standard normal Z.
pub fn two_sided_p(z: f64) -> f64 {
    erfc(z.abs() / std::f64::consts::SQRT_2)
}

/// The |z| above which one of `tests` independent two-sided tests fails at family-wise level
/// `alpha` (Šidák: per-test level 1 − (1 − α)^(1/n)).
pub fn sidak_z_threshold(alpha: f64, tests: usize) -> f64 {
    let per_test = 1.0 - (1.0 - alpha).powf(1.0 / tests.max(1) as f64);
    let (mut lo, mut hi) = (0.0f64, 40.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if two_sided_p(mid) > per_test {
            lo = mid
        } else {
            hi = mid
        }
    }
    0.5 * (lo + hi)
}

/// A render's estimate: per-pixel means, per-pixel sample variances and the samples per pixel.
pub struct Estimate<'a> {
    pub mean: &'a Image,
    pub variance: &'a Image,
    pub spp: u32,
}

/// The outcome of [`block_z_test`].
#[derive(Debug, Clone)]
pub struct BlockTest {
    /// z of every (block, channel): index (block_y × blocks_x + block_x) × 3 + channel.
    pub z: Vec<f64>,
    pub threshold: f64,
}

impl BlockTest {
    pub fn passed(&self) -> bool {
        self.z.iter().all(|z| z.abs() < self.threshold)
    }

    pub fn max_abs_z(&self) -> f64 {
        self.z.iter().fold(0.0, |m, z| m.max(z.abs()))
    }
}

/// Compares two independent estimates of the same image per `block × block` pixels and per
/// channel: z = (Σ a − Σ b) / sqrt(Σ var_a/spp_a + Σ var_b/spp_b) over the block's pixels,
/// against the Šidák threshold for (blocks × 3) tests at level `alpha`. Channels are tested
/// separately because they are strongly correlated (one path carries all three): a sum over
/// channels with per-channel variances would underestimate its variance up to threefold.
/// Šidák stays valid (conservative) for such positively dependent two-sided tests.
pub fn block_z_test(a: &Estimate, b: &Estimate, block: u32, alpha: f64) -> BlockTest {
    assert_eq!((a.mean.width, a.mean.height), (b.mean.width, b.mean.height), "image sizes differ");
    let (bw, bh) = (a.mean.width.div_ceil(block), a.mean.height.div_ceil(block));
    let mut z = Vec::with_capacity((bw * bh * 3) as usize);
    for by in 0..bh {
        for bx in 0..bw {
            for c in 0..3 {
                let (mut diff, mut var) = (0.0f64, 0.0f64);
                for y in by * block..((by + 1) * block).min(a.mean.height) {
                    for x in bx * block..((bx + 1) * block).min(a.mean.width) {
                        diff += a.mean.pixel(x, y)[c] as f64 - b.mean.pixel(x, y)[c] as f64;
                        var += a.variance.pixel(x, y)[c] as f64 / a.spp as f64
                            + b.variance.pixel(x, y)[c] as f64 / b.spp as f64;
                    }
                }
                z.push(if var > 0.0 {
                    diff / var.sqrt()
                } else if diff == 0.0 {
                    0.0
                } else {
                    f64::INFINITY
                });
            }
        }
    }
    let threshold = sidak_z_threshold(alpha, z.len());
    BlockTest { z, threshold }
}

/// Relative MSE of `image` against `reference`: the mean over pixels and channels of
/// (x − ref)² / (ref² + 0.01) (the bench's and the golden report's error measure).
pub fn rel_mse(image: &Image, reference: &Image) -> f64 {
    let mut sum = 0.0;
    for (p, r) in image.pixels.iter().zip(&reference.pixels) {
        for c in 0..3 {
            let (x, y) = (p[c] as f64, r[c] as f64);
            sum += (x - y) * (x - y) / (y * y + 0.01);
        }
    }
    sum / (3 * image.pixels.len()).max(1) as f64
}

/// The ratio A/B of two independent estimates' image means (all pixels and channels), and
/// its standard error by the delta method: SE = √(Var Σa + R² Var Σb) / |Σb|.
/// `*_error` holds each pixel's variance of the mean (sample variance / samples). A path
/// carries all three channels, so they are treated as fully correlated: a pixel's sum over
/// channels has variance (Σ_c σ_c)², an upper bound that is tight for grey scenes.
pub fn ratio_with_error(a: &Image, a_error: &Image, b: &Image, b_error: &Image) -> Option<(f64, f64)> {
    let sum_and_var = |mean: &Image, err: &Image| {
        let mut s = 0.0f64;
        let mut v = 0.0f64;
        for (m, e) in mean.pixels.iter().zip(&err.pixels) {
            s += m.iter().map(|&x| x as f64).sum::<f64>();
            let sd: f64 = e.iter().map(|&x| (x.max(0.0) as f64).sqrt()).sum();
            v += sd * sd;
        }
        (s, v)
    };
    let (sa, va) = sum_and_var(a, a_error);
    let (sb, vb) = sum_and_var(b, b_error);
    if !(sb.abs() > 0.0) || !sa.is_finite() || !sb.is_finite() {
        return None;
    }
    let r = sa / sb;
    // Var R ≈ (Var A + R² Var B) / B², which also holds at A = 0.
    Some((r, (va + r * r * vb).sqrt() / sb.abs()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: u32, pixels: Vec<[f32; 3]>) -> Image {
        Image { width: w, height: pixels.len() as u32 / w, pixels }
    }

    #[test]
    fn rel_mse_and_ratio() {
        let r = image(2, vec![[1.0; 3], [0.0; 3]]);
        let x = image(2, vec![[1.1; 3], [0.1; 3]]);
        // (0.01/1.01 + 0.01/0.01) / 2
        assert!((rel_mse(&x, &r) - (0.01 / 1.01 + 1.0) / 2.0).abs() < 1e-6);
        assert_eq!(rel_mse(&r, &r), 0.0);
        // A = 2 B exactly: ratio 2; errors propagate by the delta method.
        let b = image(2, vec![[1.0; 3], [1.0; 3]]);
        let a = image(2, vec![[2.0; 3], [2.0; 3]]);
        let e = image(2, vec![[0.01; 3], [0.01; 3]]);
        let (ratio, se) = ratio_with_error(&a, &e, &b, &e).unwrap();
        assert!((ratio - 2.0).abs() < 1e-12);
        // Var Σ = 2 pixels × (3 × 0.1)² = 0.18; Σa = 12, Σb = 6.
        let expected = 2.0 * (0.18f64 / 144.0 + 0.18 / 36.0).sqrt();
        assert!((se - expected).abs() < 1e-6 * expected, "{se} vs {expected}");
        assert!(ratio_with_error(&a, &e, &image(2, vec![[0.0; 3]; 2]), &e).is_none());
    }

    #[test]
    fn normal_tails_and_sidak() {
        assert!((two_sided_p(1.959_964) - 0.05).abs() < 1e-6);
        assert!((two_sided_p(0.0) - 1.0).abs() < 1e-6);
        assert!((sidak_z_threshold(0.05, 1) - 1.959_964).abs() < 1e-4);
        // Stricter with more tests.
        assert!(sidak_z_threshold(0.01, 64) > sidak_z_threshold(0.01, 1));
        assert!((sidak_z_threshold(0.01, 64) - 3.775).abs() < 0.01);
    }
}
