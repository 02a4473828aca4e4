//! Importance sampling of the environment (twin of `sample_environment` /
//! `environment_pdf_solid_angle` in `shaders/lib/lights.glsl`).
//!
//! A lat-long map is sampled texel by texel with probability ∝ luminance × sin θ (a marginal
//! CDF over rows times a conditional CDF over the columns of each row), uniformly within the
//! texel in (u, v). Since dω = 2π² sin θ du dv, the density per steradian is
//! p(ω) = p(i, j) · W·H / (2π² sin θ), and 0 where sin θ = 0. A constant environment is
//! sampled uniformly over the sphere (p = 1/4π).
use crate::lights::luminance;
use crate::sampling::warp::{build_cdf, sample_discrete_cdf, sample_uniform_sphere};
use crate::scene::EnvironmentMap;
use glam::Vec3;
use std::f32::consts::PI;

#[derive(Debug, Clone, PartialEq)]
pub enum EnvironmentDistribution {
    Constant(Vec3),
    Map {
        width: u32,
        height: u32,
        /// Texels × scale, row 0 = +Y.
        texels: Vec<Vec3>,
        /// H + 1 entries over rows.
        marginal_cdf: Vec<f32>,
        /// H rows of W + 1 entries over the columns of each row.
        conditional_cdf: Vec<f32>,
    },
}

/// The unit direction of lat-long coordinates (u, v): θ = vπ from +Y, φ = 2πu from −Z
/// towards +X. Inverse of `EnvironmentMap::direction_to_uv`.
pub fn uv_to_direction(u: f32, v: f32) -> Vec3 {
    let (sin_t, cos_t) = (v * PI).sin_cos();
    let (sin_p, cos_p) = (u * 2.0 * PI).sin_cos();
    Vec3::new(sin_t * sin_p, cos_t, -sin_t * cos_p)
}

impl EnvironmentDistribution {
    pub fn constant(color: Vec3) -> Self {
        EnvironmentDistribution::Constant(color)
    }

    pub fn from_map(map: &EnvironmentMap, scale: f32) -> Self {
        let (w, h) = (map.width as usize, map.height as usize);
        let texels: Vec<Vec3> = map.texels.iter().map(|t| *t * scale).collect();
        let mut row_weights = Vec::with_capacity(h);
        let mut conditional = Vec::with_capacity(h * (w + 1));
        for j in 0..h {
            let sin_theta = (((j as f64 + 0.5) / h as f64) * std::f64::consts::PI).sin();
            let weights: Vec<f64> = (0..w).map(|i| luminance(texels[j * w + i]) as f64 * sin_theta).collect();
            row_weights.push(weights.iter().sum::<f64>());
            conditional.extend(build_cdf(&weights));
        }
        EnvironmentDistribution::Map {
            width: map.width,
            height: map.height,
            texels,
            marginal_cdf: build_cdf(&row_weights),
            conditional_cdf: conditional,
        }
    }

    pub fn has_energy(&self) -> bool {
        match self {
            EnvironmentDistribution::Constant(c) => c.max_element() > 0.0,
            EnvironmentDistribution::Map { texels, .. } => texels.iter().any(|t| luminance(*t) > 0.0),
        }
    }

    /// ∫ lum(L(ω)) dω over the sphere (for the light's power estimate).
    pub fn integral_luminance(&self) -> f64 {
        match self {
            EnvironmentDistribution::Constant(c) => 4.0 * std::f64::consts::PI * luminance(*c) as f64,
            EnvironmentDistribution::Map { width, height, texels, .. } => {
                let (w, h) = (*width as usize, *height as usize);
                let mut sum = 0.0;
                for j in 0..h {
                    let t0 = j as f64 / h as f64 * std::f64::consts::PI;
                    let t1 = (j + 1) as f64 / h as f64 * std::f64::consts::PI;
                    let d_omega = 2.0 * std::f64::consts::PI / w as f64 * (t0.cos() - t1.cos());
                    sum += (0..w).map(|i| luminance(texels[j * w + i]) as f64).sum::<f64>() * d_omega;
                }
                sum
            }
        }
    }

    pub fn radiance(&self, d: Vec3) -> Vec3 {
        match self {
            EnvironmentDistribution::Constant(c) => *c,
            EnvironmentDistribution::Map { width, height, texels, .. } => {
                let (u, v) = EnvironmentMap::direction_to_uv(d);
                let i = ((u * *width as f32) as u32).min(width - 1);
                let j = ((v * *height as f32) as u32).min(height - 1);
                texels[(j * width + i) as usize]
            }
        }
    }

    /// A direction and its density per steradian; `None` if it landed on a pole (sin θ = 0).
    pub fn sample(&self, u: [f32; 2]) -> Option<(Vec3, f32)> {
        match self {
            EnvironmentDistribution::Constant(_) => Some(sample_uniform_sphere(u)),
            EnvironmentDistribution::Map { width, height, marginal_cdf, conditional_cdf, .. } => {
                let (w, h) = (*width as usize, *height as usize);
                let (j, pmf_row, fv) = sample_discrete_cdf(marginal_cdf, u[1]);
                let row = &conditional_cdf[j * (w + 1)..(j + 1) * (w + 1)];
                let (i, pmf_col, fu) = sample_discrete_cdf(row, u[0]);
                let uu = (i as f32 + fu) / w as f32;
                let vv = (j as f32 + fv) / h as f32;
                if (vv * PI).sin() <= 0.0 || pmf_row * pmf_col <= 0.0 {
                    return None;
                }
                // The density of the texel the direction lands in, not of the texel sampled:
                // rounding in uv → direction → uv can carry a point at a texel's edge into its
                // neighbour (a sun beside a dark texel: densities 10^6 apart), and the radiance
                // and the BSDF-hit side's MIS weight both read the texel the direction lands in
                // — with the sampled texel's density the MIS audit found weights off by 0.9.
                let d = uv_to_direction(uu, vv);
                let pdf = self.pdf_solid_angle(d);
                (pdf > 0.0).then_some((d, pdf))
            }
        }
    }

    /// The density `sample` draws direction `d` with, per steradian.
    pub fn pdf_solid_angle(&self, d: Vec3) -> f32 {
        match self {
            EnvironmentDistribution::Constant(_) => 1.0 / (4.0 * PI),
            EnvironmentDistribution::Map { width, height, marginal_cdf, conditional_cdf, .. } => {
                let (w, h) = (*width as usize, *height as usize);
                let (u, v) = EnvironmentMap::direction_to_uv(d);
                // sin θ from the direction itself: sin(acos(y)) loses precision at the poles,
                // where the pdf ∝ 1/sin θ is most sensitive to it.
                let sin_theta = (d.x * d.x + d.z * d.z).sqrt();
                if sin_theta <= 0.0 {
                    return 0.0;
                }
                let i = ((u * w as f32) as usize).min(w - 1);
                let j = ((v * h as f32) as usize).min(h - 1);
                let pmf_row = marginal_cdf[j + 1] - marginal_cdf[j];
                let row = &conditional_cdf[j * (w + 1)..];
                let pmf_col = row[i + 1] - row[i];
                pmf_row * pmf_col * (w * h) as f32 / (2.0 * PI * PI * sin_theta)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::chi2_test_sphere;
    use crate::sampling::rng::Rng;
    use std::path::PathBuf;

    fn test_map() -> EnvironmentMap {
        let (w, h) = (16u32, 8u32);
        let texels = (0..w * h)
            .map(|k| {
                let (i, j) = (k % w, k / w);
                // Varied, with a dark column and one very bright texel.
                if i == 3 {
                    Vec3::ZERO
                } else if (i, j) == (11, 2) {
                    Vec3::splat(200.0)
                } else {
                    Vec3::new(0.2 + i as f32 * 0.1, 0.5, 1.0 + j as f32)
                }
            })
            .collect();
        EnvironmentMap { path: PathBuf::from("test"), width: w, height: h, texels }
    }

    #[test]
    fn uv_and_direction_are_inverse() {
        for (u, v) in [(0.1f32, 0.3f32), (0.6, 0.9), (0.99, 0.01), (0.25, 0.5)] {
            let (u2, v2) = EnvironmentMap::direction_to_uv(uv_to_direction(u, v));
            assert!((u - u2).abs() < 1e-5 && (v - v2).abs() < 1e-5, "({u}, {v}) -> ({u2}, {v2})");
        }
    }

    #[test]
    fn map_samples_follow_their_pdf() {
        let dist = EnvironmentDistribution::from_map(&test_map(), 2.0);
        let mut rng = Rng::new(5, 5, 5);
        let mut dirs = Vec::new();
        for _ in 0..300_000 {
            if let Some((d, pdf)) = dist.sample(rng.next_2d()) {
                // The direction → (u, v) round trip may move a sample on a texel edge into the
                // neighbouring texel; elsewhere sample pdf and pdf() must agree.
                let (u, v) = EnvironmentMap::direction_to_uv(d);
                let near_edge = |x: f32, n: f32| ((x * n) - (x * n).round()).abs() < 1e-3;
                if !near_edge(u, 16.0) && !near_edge(v, 8.0) {
                    let p = dist.pdf_solid_angle(d);
                    assert!((pdf - p).abs() <= 1e-3 * p, "sample pdf {pdf} vs pdf() {p} at ({u}, {v})");
                }
                dirs.push(d);
            }
        }
        assert!(dirs.len() > 299_900);
        chi2_test_sphere(&dirs, |d| dist.pdf_solid_angle(d) as f64, 32, 64).assert_passes("environment map");
    }

    #[test]
    fn pdf_integrates_to_one_and_is_proportional_to_luminance_sin() {
        let dist = EnvironmentDistribution::from_map(&test_map(), 1.0);
        // ∫ p dω by quadrature in (u, v): dω = 2π² sin θ du dv.
        let n = 512;
        let mut integral = 0.0f64;
        for a in 0..n {
            for b in 0..n {
                let (u, v) = ((a as f32 + 0.5) / n as f32, (b as f32 + 0.5) / n as f32);
                let d = uv_to_direction(u, v);
                integral += dist.pdf_solid_angle(d) as f64
                    * 2.0
                    * (std::f64::consts::PI).powi(2)
                    * (v as f64 * std::f64::consts::PI).sin()
                    / (n * n) as f64;
            }
        }
        assert!((integral - 1.0).abs() < 2e-3, "∫p dω = {integral}");
        // A black texel is never sampled.
        assert_eq!(dist.pdf_solid_angle(uv_to_direction(3.5 / 16.0, 0.5)), 0.0);
    }

    #[test]
    fn constant_environment_is_uniform() {
        let dist = EnvironmentDistribution::constant(Vec3::ONE);
        let (d, pdf) = dist.sample([0.3, 0.7]).unwrap();
        assert!((pdf - dist.pdf_solid_angle(d)).abs() < 1e-7 && (pdf - 1.0 / (4.0 * PI)).abs() < 1e-7);
        assert!((dist.integral_luminance() - 4.0 * std::f64::consts::PI).abs() < 1e-4);
    }
}
