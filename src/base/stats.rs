//! Statistics for tests that must be able to fail: normal tail probabilities, Šidák-corrected
//! thresholds and per-block Z-tests between images with per-pixel variances (as Mitsuba 3's
//! render tests do).
#![forbid(unsafe_code)]

use crate::image::Image;
use crate::sampling::chi2::ln_gamma;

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

/// The regularised incomplete beta function I_x(a, b) (Numerical Recipes' continued fraction,
/// evaluated by Lentz's method on the side where it converges fast).
fn incomplete_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let front = (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp();
    let fraction = |a: f64, b: f64, x: f64| {
        const TINY: f64 = 1e-300;
        let mut c = 1.0;
        let mut d = 1.0 - (a + b) * x / (a + 1.0);
        d = 1.0 / if d.abs() < TINY { TINY } else { d };
        let mut h = d;
        for m in 1..300 {
            let m = m as f64;
            for numerator in [
                m * (b - m) * x / ((a + 2.0 * m - 1.0) * (a + 2.0 * m)),
                -(a + m) * (a + b + m) * x / ((a + 2.0 * m) * (a + 2.0 * m + 1.0)),
            ] {
                d = 1.0 + numerator * d;
                d = 1.0 / if d.abs() < TINY { TINY } else { d };
                c = 1.0 + numerator / c;
                c = if c.abs() < TINY { TINY } else { c };
                h *= d * c;
            }
            if (d * c - 1.0).abs() < 1e-15 {
                break;
            }
        }
        h
    };
    if x < (a + 1.0) / (a + b + 2.0) {
        front * fraction(a, b, x) / a
    } else {
        1.0 - front * fraction(b, a, 1.0 - x) / b
    }
}

/// P(|T| > t) for Student's t with `df` degrees of freedom: I_{df/(df+t²)}(df/2, 1/2).
pub fn student_t_two_sided_p(t: f64, df: f64) -> f64 {
    incomplete_beta(0.5 * df, 0.5, df / (df + t * t))
}

/// The |t| that Student's t with `df` degrees of freedom exceeds with probability `p`
/// (two-sided): 2.776 for p = 0.05 and 4 degrees of freedom. Bisection on
/// [`student_t_two_sided_p`].
pub fn student_t_two_sided_quantile(p: f64, df: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1e6f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if student_t_two_sided_p(mid, df) > p {
            lo = mid
        } else {
            hi = mid
        }
    }
    0.5 * (lo + hi)
}

/// The sample mean of `values` and its standard error (sample standard deviation / √n; 0 for
/// a single value).
pub fn mean_and_standard_error(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n.max(1.0);
    if values.len() < 2 {
        return (mean, 0.0);
    }
    let variance = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    (mean, (variance / n).sqrt())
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

/// Mean NVIDIA FLIP error (LDR: sRGB of values clamped to [0, 1]) of `test` against
/// `reference`: the perceptual difference the bench reports beside relMSE, and the golden
/// suite's second measure.
pub fn flip(test: &Image, reference: &Image) -> f64 {
    let to_ldr = |img: &Image| -> Vec<u8> {
        img.pixels
            .iter()
            .flat_map(|p| p.map(|c| (crate::image::linear_to_srgb(c.clamp(0.0, 1.0)) * 255.0 + 0.5) as u8))
            .collect()
    };
    let r = nv_flip::FlipImageRgb8::with_data(reference.width, reference.height, &to_ldr(reference));
    let t = nv_flip::FlipImageRgb8::with_data(test.width, test.height, &to_ldr(test));
    let map = nv_flip::flip(r, t, nv_flip::DEFAULT_PIXELS_PER_DEGREE);
    nv_flip::FlipPool::from_image(&map).mean() as f64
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

    #[test]
    fn student_t_tails_and_quantiles() {
        // ln Γ at exact values: Γ(1/2) = √π, Γ(1) = 1, Γ(10) = 9!, Γ(0.1) = 9.513507698668732.
        for (x, exact) in [
            (0.5, 0.5 * std::f64::consts::PI.ln()),
            (1.0, 0.0),
            (10.0, 362_880f64.ln()),
            (0.1, 9.513_507_698_668_732f64.ln()),
        ] {
            assert!((ln_gamma(x) - exact).abs() < 1e-13 * exact.abs().max(1.0), "ln Γ({x}) = {}", ln_gamma(x));
        }
        // Tables: t(0.975; 1) = 12.706, t(0.975; 4) = 2.776, t(0.975; 9) = 2.262,
        // t(0.995; 15) = 2.947; many degrees of freedom approach the normal's 1.960.
        for (p, df, t) in [(0.05, 1.0, 12.706), (0.05, 4.0, 2.776), (0.05, 9.0, 2.262), (0.01, 15.0, 2.947)] {
            let q = student_t_two_sided_quantile(p, df);
            assert!((q - t).abs() < 1e-3, "t quantile {p}, {df} df: {q}, expected {t}");
            assert!((student_t_two_sided_p(t, df) - p).abs() < 1e-4);
        }
        assert!((student_t_two_sided_quantile(0.05, 1e6) - 1.959_964).abs() < 1e-4);
        // One degree of freedom is the Cauchy distribution: P(|T| > 1) = 1/2 exactly.
        assert!((student_t_two_sided_p(1.0, 1.0) - 0.5).abs() < 1e-12);
        assert!((student_t_two_sided_p(0.0, 7.0) - 1.0).abs() < 1e-12);
        let (mean, se) = mean_and_standard_error(&[1.0, 2.0, 3.0, 4.0]);
        assert!((mean - 2.5).abs() < 1e-15);
        // s² = 5/3, SE = √(5/12).
        assert!((se - (5.0f64 / 12.0).sqrt()).abs() < 1e-15);
        assert_eq!(mean_and_standard_error(&[3.0]), (3.0, 0.0));
    }
}
