//! Pearson chi-square goodness-of-fit tests of samplers against their pdfs (as pbrt-v4 and
//! Mitsuba 3 test theirs). Bins whose expected count is below 5 are pooled; a sample in a
//! region where the pdf integrates to zero fails the test outright.
use glam::Vec3;
use std::f64::consts::PI;

/// Significance level of one sampler test. Each test file runs a handful of them, so the
/// family-wise false-failure rate stays well below 1% (and seeds are fixed anyway).
pub const SIGNIFICANCE: f64 = 1e-3;

#[derive(Debug, Clone)]
pub struct Chi2Outcome {
    pub statistic: f64,
    pub dof: usize,
    pub p_value: f64,
    /// Samples that landed where the pdf is zero (or were non-finite).
    pub impossible_samples: usize,
}

impl Chi2Outcome {
    pub fn passed(&self) -> bool {
        self.impossible_samples == 0 && self.p_value >= SIGNIFICANCE
    }

    pub fn assert_passes(&self, what: &str) {
        assert!(self.passed(), "chi-square test of {what} failed: {self:?}");
    }
}

/// Tests 2D samples on [0,1]² against `pdf` (density per unit area of the square), on a
/// `nx × ny` grid with the expected counts integrated by adaptive midpoint quadrature per bin.
pub fn chi2_test_unit_square(samples: &[[f64; 2]], pdf: impl Fn([f64; 2]) -> f64, nx: usize, ny: usize) -> Chi2Outcome {
    let in_support: Vec<bool> = samples.iter().map(|s| pdf(*s) > 0.0).collect();
    chi2_grid(samples, &in_support, pdf, nx, ny)
}

/// The grid test, with the support judged per sample by the caller (`in_support`).
fn chi2_grid(
    samples: &[[f64; 2]],
    in_support: &[bool],
    pdf: impl Fn([f64; 2]) -> f64,
    nx: usize,
    ny: usize,
) -> Chi2Outcome {
    let mut observed = vec![0.0f64; nx * ny];
    let mut impossible = 0;
    for (s, &supported) in samples.iter().zip(in_support) {
        // A sample is impossible where the pdf is zero *at the sample*; bins straddling the
        // edge of the support may still get (correctly) tiny expected counts.
        let inside = (0.0..=1.0).contains(&s[0]) && (0.0..=1.0).contains(&s[1]); // false for NaN too
        let outside = !inside;
        if outside || !supported {
            impossible += 1;
            continue;
        }
        let ix = ((s[0] * nx as f64) as usize).min(nx - 1);
        let iy = ((s[1] * ny as f64) as usize).min(ny - 1);
        observed[iy * nx + ix] += 1.0;
    }
    // Midpoint quadrature per bin: 8×8 where the pdf is smooth over the bin, 64×64 where it
    // varies by more than 0.1% (edges of a support, texel edges of an environment map), so
    // bins cut by a discontinuity still get expected counts accurate to well under a percent.
    let n = samples.len() as f64;
    let bin_integral = |ix: usize, iy: usize, q: usize| -> (f64, f64, f64) {
        let (mut sum, mut lo, mut hi) = (0.0f64, f64::INFINITY, f64::NEG_INFINITY);
        for qy in 0..q {
            for qx in 0..q {
                let x = (ix as f64 + (qx as f64 + 0.5) / q as f64) / nx as f64;
                let y = (iy as f64 + (qy as f64 + 0.5) / q as f64) / ny as f64;
                let p = pdf([x, y]);
                sum += p;
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
        (sum / (q * q) as f64, lo, hi)
    };
    let coarse: Vec<(f64, f64, f64)> = (0..nx * ny).map(|k| bin_integral(k % nx, k / nx, 8)).collect();
    let mut expected = vec![0.0f64; nx * ny];
    for iy in 0..ny {
        for ix in 0..nx {
            let (mut mean, lo, hi) = coarse[iy * nx + ix];
            // A bin the coarse grid saw as empty may still hold a sliver of a neighbour's support.
            let neighbour_nonzero = (iy.saturating_sub(1)..(iy + 2).min(ny))
                .any(|y| (ix.saturating_sub(1)..(ix + 2).min(nx)).any(|x| coarse[y * nx + x].2 > 0.0));
            if hi - lo > 1e-3 * hi || (hi == 0.0 && neighbour_nonzero) {
                mean = bin_integral(ix, iy, 64).0;
            }
            expected[iy * nx + ix] = n * mean / (nx * ny) as f64;
        }
    }
    chi2_from_bins(&observed, &expected, impossible)
}

/// Tests unit directions against `pdf` (density per steradian), binned on an equal-area grid
/// in (cos θ, φ): the map (cos θ, φ) → ((cos θ+1)/2, φ/2π) has Jacobian dω = 4π du dv.
pub fn chi2_test_sphere(dirs: &[Vec3], pdf: impl Fn(Vec3) -> f64, n_theta: usize, n_phi: usize) -> Chi2Outcome {
    let to_square = |w: Vec3| -> [f64; 2] {
        let w = w.as_dvec3();
        let phi = w.y.atan2(w.x).rem_euclid(2.0 * PI);
        [((w.z.clamp(-1.0, 1.0) + 1.0) * 0.5), phi / (2.0 * PI)]
    };
    let samples: Vec<[f64; 2]> =
        dirs.iter().map(|w| if w.is_finite() { to_square(*w) } else { [f64::NAN; 2] }).collect();
    chi2_test_unit_square(
        &samples,
        |uv| {
            let z = 2.0 * uv[0] - 1.0;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = 2.0 * PI * uv[1];
            let w = Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32);
            4.0 * PI * pdf(w)
        },
        n_phi,
        n_theta,
    )
}

/// Pearson's test of observed against expected bin counts; `impossible` counts samples
/// already known to be outside the support.
pub fn chi2_from_bins(observed: &[f64], expected: &[f64], impossible: usize) -> Chi2Outcome {
    let mut statistic = 0.0;
    let mut bins = 0usize;
    let (mut pool_obs, mut pool_exp) = (0.0, 0.0);
    for (&o, &e) in observed.iter().zip(expected) {
        if e < 5.0 {
            pool_obs += o;
            pool_exp += e;
        } else {
            statistic += (o - e) * (o - e) / e;
            bins += 1;
        }
    }
    if pool_exp >= 5.0 {
        statistic += (pool_obs - pool_exp) * (pool_obs - pool_exp) / pool_exp;
        bins += 1;
    }
    let dof = bins.saturating_sub(1).max(1);
    let p_value = 1.0 - regularized_gamma_p(dof as f64 / 2.0, statistic / 2.0);
    Chi2Outcome { statistic, dof, p_value, impossible_samples: impossible }
}

/// ln Γ(x) by the Lanczos approximation (g = 7, n = 9), accurate to ~1e-15 for x > 0.
pub fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The regularised lower incomplete gamma function P(a, x) (series for x < a + 1, Lentz
/// continued fraction otherwise; Numerical Recipes §6.2).
pub fn regularized_gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let gln = ln_gamma(a);
    if x < a + 1.0 {
        let (mut ap, mut sum, mut del) = (a, 1.0 / a, 1.0 / a);
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        sum * (-x + a * x.ln() - gln).exp()
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        1.0 - (-x + a * x.ln() - gln).exp() * h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_functions_match_known_values() {
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-12);
        assert!((ln_gamma(0.5) - PI.sqrt().ln()).abs() < 1e-12);
        // chi-square with 2 dof: P(X < x) = 1 − e^(−x/2)
        for x in [0.1, 1.0, 3.0, 10.0] {
            assert!((regularized_gamma_p(1.0, x / 2.0) - (1.0 - (-x / 2.0f64).exp())).abs() < 1e-12);
        }
        // The 95% quantile of chi-square with 10 dof is 18.307.
        assert!((regularized_gamma_p(5.0, 18.307 / 2.0) - 0.95).abs() < 1e-4);
    }
}
