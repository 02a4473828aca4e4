//! Warps from the unit square to directions and points, each with its pdf.
//! Twin of `shaders/lib/sampling.glsl`.
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, FRAC_PI_2, FRAC_PI_4, PI};

/// Shirley–Chiu concentric map of the unit square to the unit disk (area-preserving up to π).
pub fn square_to_concentric_disk(u: [f32; 2]) -> Vec2 {
    let a = 2.0 * u[0] - 1.0;
    let b = 2.0 * u[1] - 1.0;
    if a == 0.0 && b == 0.0 {
        return Vec2::ZERO;
    }
    let (r, phi) = if a * a > b * b { (a, FRAC_PI_4 * (b / a)) } else { (b, FRAC_PI_2 - FRAC_PI_4 * (a / b)) };
    Vec2::new(r * phi.cos(), r * phi.sin())
}

/// Cosine-weighted direction about local +z (Malley's method). Returns (direction, pdf per sr).
pub fn sample_cosine_hemisphere(u: [f32; 2]) -> (Vec3, f32) {
    let d = square_to_concentric_disk(u);
    // The disk radius is exactly max(|2u−1|); (1 − r)(1 + r) avoids the cancellation of
    // 1 − |d|² near the horizon.
    let r = (2.0 * u[0] - 1.0).abs().max((2.0 * u[1] - 1.0).abs());
    let z = ((1.0 - r) * (1.0 + r)).max(0.0).sqrt();
    let w = Vec3::new(d.x, d.y, z);
    (w, pdf_cosine_hemisphere_solid_angle(w))
}

/// Density of [`sample_cosine_hemisphere`] per steradian: cos θ / π above the surface, 0 below.
pub fn pdf_cosine_hemisphere_solid_angle(w: Vec3) -> f32 {
    w.z.max(0.0) * FRAC_1_PI
}

/// Uniform point on triangle (v0, v1, v2) with the square-root parametrisation (Turk, Graphics
/// Gems 1990; Shirley & Chiu 1997): y = (1-√ξ1) v0 + √ξ1 (1-ξ2) v1 + √ξ1 ξ2 v2. Returns (point, barycentrics
/// (b1, b2) of v1 and v2, pdf per unit area = 1 / area).
pub fn sample_triangle_area(u: [f32; 2], v0: Vec3, v1: Vec3, v2: Vec3) -> (Vec3, [f32; 2], f32) {
    let s = u[0].sqrt();
    let b1 = s * (1.0 - u[1]);
    let b2 = s * u[1];
    let p = v0 * (1.0 - s) + v1 * b1 + v2 * b2;
    (p, [b1, b2], pdf_triangle_area(v0, v1, v2))
}

/// Density of [`sample_triangle_area`] per unit area: 1 / area (0 for a degenerate triangle,
/// which the scene loader never lets through).
pub fn pdf_triangle_area(v0: Vec3, v1: Vec3, v2: Vec3) -> f32 {
    let area = 0.5 * (v1 - v0).cross(v2 - v0).length();
    if area > 0.0 {
        1.0 / area
    } else {
        0.0
    }
}

/// The (ξ1, ξ2) that [`sample_triangle_area`] maps to barycentrics (b1, b2).
pub fn invert_triangle_area(b: [f32; 2]) -> [f32; 2] {
    let s = b[0] + b[1]; // = √ξ1
    let xi2 = if s > 0.0 { b[1] / s } else { 0.0 };
    [s * s, xi2]
}

/// Converts a density per unit area at a light point into a density per steradian seen from
/// the shading point: p_ω = p_A · r² / |cos θ_light|. Returns 0 when `cos_light` is below
/// `min_cos` — grazing light points whose solid-angle pdf would overflow to ∞ (the degenerate
/// grazing case, clamped); such points carry no energy worth the NaN risk.
pub fn pdf_area_to_solid_angle(pdf_area: f32, distance_sq: f32, cos_light: f32, min_cos: f32) -> f32 {
    let c = cos_light.abs();
    if c < min_cos {
        0.0
    } else {
        pdf_area * distance_sq / c
    }
}

/// Uniform direction on the unit sphere. Returns (direction, pdf per sr = 1 / 4π).
pub fn sample_uniform_sphere(u: [f32; 2]) -> (Vec3, f32) {
    let z = 1.0 - 2.0 * u[0];
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u[1];
    (Vec3::new(r * phi.cos(), r * phi.sin(), z), 1.0 / (4.0 * PI))
}

/// Inverse-CDF sampling of a discrete distribution given as a CDF of n + 1 entries (first 0,
/// last 1): the i with cdf[i] <= u < cdf[i+1], its probability cdf[i+1] − cdf[i], and u
/// remapped to [0, 1) within the bin (for a continuous offset). Entries with zero probability
/// are never chosen. Twin of `sample_discrete_cdf` in `shaders/lib/sampling.glsl`.
pub fn sample_discrete_cdf(cdf: &[f32], u: f32) -> (usize, f32, f32) {
    let n = cdf.len() - 1;
    let (mut lo, mut hi) = (0usize, n - 1);
    while lo < hi {
        let mid = (lo + hi) / 2;
        if cdf[mid + 1] <= u {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    let pmf = cdf[lo + 1] - cdf[lo];
    let remapped = if pmf > 0.0 { ((u - cdf[lo]) / pmf).clamp(0.0, 1.0 - f32::EPSILON / 2.0) } else { 0.0 };
    (lo, pmf, remapped)
}

/// Builds a CDF of n + 1 f32 entries from non-negative weights (in f64; last entry exactly
/// 1; all-zero weights give a uniform CDF).
pub fn build_cdf(weights: &[f64]) -> Vec<f32> {
    let n = weights.len();
    let total: f64 = weights.iter().map(|w| w.max(0.0)).sum();
    let mut cdf = Vec::with_capacity(n + 1);
    let mut acc = 0.0f64;
    cdf.push(0.0f32);
    for (i, w) in weights.iter().enumerate() {
        acc += if total > 0.0 { w.max(0.0) / total } else { 1.0 / n as f64 };
        cdf.push(if i + 1 == n { 1.0 } else { acc.min(1.0) as f32 });
    }
    cdf
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::{chi2_from_bins, chi2_test_sphere};
    use crate::sampling::rng::Rng;

    #[test]
    fn cosine_hemisphere_matches_its_pdf() {
        let mut rng = Rng::new(1, 2, 3);
        let samples: Vec<(Vec3, f32)> = (0..200_000).map(|_| sample_cosine_hemisphere(rng.next_2d())).collect();
        for (w, pdf) in &samples {
            assert!((w.length() - 1.0).abs() < 1e-4);
            assert!((pdf - pdf_cosine_hemisphere_solid_angle(*w)).abs() <= 1e-6 * pdf.max(1.0));
        }
        let dirs: Vec<Vec3> = samples.iter().map(|s| s.0).collect();
        chi2_test_sphere(&dirs, |w| pdf_cosine_hemisphere_solid_angle(w) as f64, 16, 32)
            .assert_passes("cosine hemisphere");
    }

    #[test]
    fn uniform_sphere_matches_its_pdf() {
        let mut rng = Rng::new(9, 2, 3);
        let dirs: Vec<Vec3> = (0..100_000).map(|_| sample_uniform_sphere(rng.next_2d()).0).collect();
        chi2_test_sphere(&dirs, |_| 1.0 / (4.0 * std::f64::consts::PI), 16, 32).assert_passes("uniform sphere");
    }

    #[test]
    fn a_wrong_pdf_fails_the_chi2_test() {
        // The test must be able to fail: uniform-sphere samples against the cosine pdf.
        let mut rng = Rng::new(4, 2, 3);
        let dirs: Vec<Vec3> = (0..50_000).map(|_| sample_cosine_hemisphere(rng.next_2d()).0).collect();
        let wrong = |w: Vec3| {
            if w.z > 0.0 {
                1.0 / (2.0 * std::f64::consts::PI)
            } else {
                0.0
            }
        };
        assert!(!chi2_test_sphere(&dirs, wrong, 16, 32).passed());
    }

    #[test]
    fn triangle_sampling_is_uniform_and_inverts() {
        let (v0, v1, v2) = (Vec3::new(0.0, 0.0, 0.0), Vec3::new(2.0, 0.0, 0.0), Vec3::new(0.5, 1.5, 0.3));
        let mut rng = Rng::new(5, 6, 7);
        let mut bary = Vec::new();
        for _ in 0..200_000 {
            let u = rng.next_2d();
            let (p, b, pdf) = sample_triangle_area(u, v0, v1, v2);
            assert!((pdf - pdf_triangle_area(v0, v1, v2)).abs() < 1e-6);
            let expect = v0 + (v1 - v0) * b[0] + (v2 - v0) * b[1];
            assert!((p - expect).length() < 1e-5);
            let back = invert_triangle_area(b);
            assert!((back[0] - u[0]).abs() < 1e-4 && (back[1] - u[1]).abs() < 1e-3, "{u:?} -> {back:?}");
            bary.push([b[0] as f64, b[1] as f64]);
        }
        chi2_test_triangle_barycentrics(&bary, 16).assert_passes("triangle area");
        let area = 0.5 * (v1 - v0).cross(v2 - v0).length();
        assert!((pdf_triangle_area(v0, v1, v2) - 1.0 / area).abs() < 1e-6);
    }

    /// Bins barycentrics (b1, b2) on the n² congruent sub-triangles of the barycentric
    /// triangle: each has 1/n² of its area, so a uniform sampler expects N/n² in each, exactly.
    fn chi2_test_triangle_barycentrics(bary: &[[f64; 2]], n: usize) -> crate::sampling::chi2::Chi2Outcome {
        // Cells with the corner (i, j) below the diagonal: a "lower" sub-triangle for
        // i + j ≤ n − 1, and an "upper" one for i + j ≤ n − 2. Index them in one array.
        let mut index = std::collections::HashMap::new();
        for j in 0..n {
            for i in 0..n - j {
                let k = index.len();
                index.insert((i, j, false), k);
                if i + j + 2 <= n {
                    let k = index.len();
                    index.insert((i, j, true), k);
                }
            }
        }
        assert_eq!(index.len(), n * n);
        let mut observed = vec![0.0f64; n * n];
        let mut outside = 0;
        for b in bary {
            let (x, y) = (b[0] * n as f64, b[1] * n as f64);
            let (i, j) = (x.floor().max(0.0) as usize, y.floor().max(0.0) as usize);
            let upper = (x - i as f64) + (y - j as f64) >= 1.0;
            match index.get(&(i, j, upper)) {
                Some(&k) if b[0] >= 0.0 && b[1] >= 0.0 => observed[k] += 1.0,
                _ => outside += 1,
            }
        }
        let expected = vec![bary.len() as f64 / (n * n) as f64; n * n];
        chi2_from_bins(&observed, &expected, outside)
    }

    #[test]
    fn triangle_chi2_rejects_a_biased_sampler() {
        // Without the square root the samples crowd towards v0: the test must see it.
        let mut rng = Rng::new(8, 8, 8);
        let bary: Vec<[f64; 2]> = (0..100_000)
            .map(|_| {
                let u = rng.next_2d();
                [(u[0] * (1.0 - u[1])) as f64, (u[0] * u[1]) as f64]
            })
            .collect();
        assert!(!chi2_test_triangle_barycentrics(&bary, 16).passed());
    }

    #[test]
    fn area_to_solid_angle_conversion_and_grazing_guard() {
        assert!((pdf_area_to_solid_angle(0.5, 4.0, 0.5, 1e-4) - 4.0).abs() < 1e-6);
        assert!((pdf_area_to_solid_angle(0.5, 4.0, -0.5, 1e-4) - 4.0).abs() < 1e-6);
        assert_eq!(pdf_area_to_solid_angle(0.5, 4.0, 1e-7, 1e-4), 0.0);
    }
}
