//! BSDF evaluation, sampling and pdfs in the local shading frame (normal = +z, the side of the
//! outgoing direction: callers flip the frame so `wo.z > 0`). Twin of `shaders/lib/bsdf.glsl`.
//!
//! `eval` returns f·|cos θi| (what the estimator multiplies by), `sample` returns the weight
//! f·|cos θi| / pdf, and `pdf_solid_angle` the density `sample` draws `wi` with.
use crate::sampling::warp::{pdf_cosine_hemisphere_solid_angle, sample_cosine_hemisphere};
use glam::Vec3;
use std::f32::consts::{FRAC_1_PI, PI};

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bsdf {
    Lambert { albedo: Vec3 },
    Mirror { reflectance: Vec3 },
    MetalRough { base_color: Vec3, metallic: f32, alpha: f32 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BsdfSample {
    pub wi: Vec3,
    /// f·|cos θi| / pdf (for a delta lobe: the reflectance).
    pub weight: Vec3,
    /// Density per steradian; for a delta lobe the discrete probability of the lobe.
    pub pdf_solid_angle: f32,
    pub is_delta: bool,
}

/// Schlick's Fresnel approximation F0 + (1 − F0)(1 − cos)^5.
pub fn fresnel_schlick(f0: Vec3, cos_theta: f32) -> Vec3 {
    let m = (1.0 - cos_theta).clamp(0.0, 1.0);
    let m5 = m * m * m * m * m;
    f0 + (Vec3::ONE - f0) * m5
}

/// GGX (Trowbridge–Reitz) normal distribution D(h), per unit projected area.
pub fn ggx_d(h: Vec3, alpha: f32) -> f32 {
    if h.z <= 0.0 {
        return 0.0;
    }
    let a2 = alpha * alpha;
    let t = h.z * h.z * (a2 - 1.0) + 1.0;
    a2 / (PI * t * t)
}

/// Smith Λ for GGX.
pub fn ggx_lambda(w: Vec3, alpha: f32) -> f32 {
    let cos2 = w.z * w.z;
    let tan2 = ((1.0 - cos2).max(0.0)) / cos2.max(1e-12);
    0.5 * (-1.0 + (1.0 + alpha * alpha * tan2).sqrt())
}

/// Smith masking G1(w) = 1 / (1 + Λ(w)).
pub fn ggx_g1(w: Vec3, alpha: f32) -> f32 {
    1.0 / (1.0 + ggx_lambda(w, alpha))
}

/// Height-correlated masking-shadowing G2 = 1 / (1 + Λ(wo) + Λ(wi)).
pub fn ggx_g2(wo: Vec3, wi: Vec3, alpha: f32) -> f32 {
    1.0 / (1.0 + ggx_lambda(wo, alpha) + ggx_lambda(wi, alpha))
}

/// Samples a visible normal (Heitz 2018, "Sampling the GGX Distribution of Visible Normals").
pub fn sample_ggx_vndf(wo: Vec3, alpha: f32, u: [f32; 2]) -> Vec3 {
    let vh = Vec3::new(alpha * wo.x, alpha * wo.y, wo.z).normalize();
    let lensq = vh.x * vh.x + vh.y * vh.y;
    let t1 = if lensq > 0.0 { Vec3::new(-vh.y, vh.x, 0.0) / lensq.sqrt() } else { Vec3::X };
    let t2 = vh.cross(t1);
    let r = u[0].sqrt();
    let phi = 2.0 * PI * u[1];
    let p1 = r * phi.cos();
    let s = 0.5 * (1.0 + vh.z);
    let p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * r * phi.sin();
    let nh = t1 * p1 + t2 * p2 + vh * (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt();
    Vec3::new(alpha * nh.x, alpha * nh.y, nh.z.max(0.0)).normalize()
}

/// Density per steradian of the reflected direction wi = reflect(−wo, h) when h is drawn by
/// [`sample_ggx_vndf`]: D_wo(h) / (4 wo·h) = G1(wo) D(h) / (4 wo.z).
pub fn pdf_ggx_vndf_reflect_solid_angle(wo: Vec3, wi: Vec3, alpha: f32) -> f32 {
    if wo.z <= 0.0 || wi.z <= 0.0 {
        return 0.0;
    }
    let h = (wo + wi).normalize();
    ggx_g1(wo, alpha) * ggx_d(h, alpha) / (4.0 * wo.z)
}

fn reflect(wo: Vec3, h: Vec3) -> Vec3 {
    2.0 * wo.dot(h) * h - wo
}

impl Bsdf {
    /// Probability of sampling the specular lobe of a metal/rough material: all of it for a
    /// metal, half for a dielectric (a simple, documented choice; the pdf accounts for it).
    pub fn specular_lobe_probability(metallic: f32) -> f32 {
        0.5 + 0.5 * metallic.clamp(0.0, 1.0)
    }

    /// f(wo, wi)·|cos θi| (zero for delta lobes, which only `sample` can produce).
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Vec3::ZERO;
        }
        match *self {
            Bsdf::Lambert { albedo } => albedo * FRAC_1_PI * wi.z,
            Bsdf::Mirror { .. } => Vec3::ZERO,
            Bsdf::MetalRough { base_color, metallic, alpha } => {
                let h = (wo + wi).normalize();
                let vdoth = wo.dot(h).max(0.0);
                let spec = ggx_d(h, alpha) * ggx_g2(wo, wi, alpha) / (4.0 * wo.z * wi.z);
                let f_metal = fresnel_schlick(base_color, vdoth);
                let f_dielectric = fresnel_schlick(Vec3::splat(0.04), vdoth).x;
                let dielectric = base_color * FRAC_1_PI * (1.0 - f_dielectric) + Vec3::splat(f_dielectric * spec);
                let metal = f_metal * spec;
                (dielectric * (1.0 - metallic) + metal * metallic) * wi.z
            }
        }
    }

    /// Density per steradian with which `sample` draws `wi` (0 for delta lobes).
    pub fn pdf_solid_angle(&self, wo: Vec3, wi: Vec3) -> f32 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        match *self {
            Bsdf::Lambert { .. } => pdf_cosine_hemisphere_solid_angle(wi),
            Bsdf::Mirror { .. } => 0.0,
            Bsdf::MetalRough { metallic, alpha, .. } => {
                let ps = Self::specular_lobe_probability(metallic);
                ps * pdf_ggx_vndf_reflect_solid_angle(wo, wi, alpha)
                    + (1.0 - ps) * pdf_cosine_hemisphere_solid_angle(wi)
            }
        }
    }

    /// Draws wi given wo with three uniform numbers (`u[0]` picks a lobe where there are two).
    /// `None` when the sample is absorbed (reflected below the surface).
    pub fn sample(&self, wo: Vec3, u: [f32; 3]) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        match *self {
            Bsdf::Lambert { albedo } => {
                let (wi, pdf) = sample_cosine_hemisphere([u[1], u[2]]);
                if pdf <= 0.0 {
                    return None;
                }
                Some(BsdfSample { wi, weight: albedo, pdf_solid_angle: pdf, is_delta: false })
            }
            Bsdf::Mirror { reflectance } => Some(BsdfSample {
                wi: Vec3::new(-wo.x, -wo.y, wo.z),
                weight: reflectance,
                pdf_solid_angle: 1.0,
                is_delta: true,
            }),
            Bsdf::MetalRough { metallic, alpha, .. } => {
                let ps = Self::specular_lobe_probability(metallic);
                let wi = if u[0] < ps {
                    reflect(wo, sample_ggx_vndf(wo, alpha, [u[1], u[2]]))
                } else {
                    sample_cosine_hemisphere([u[1], u[2]]).0
                };
                let pdf = self.pdf_solid_angle(wo, wi);
                if wi.z <= 0.0 || pdf <= 0.0 {
                    return None;
                }
                Some(BsdfSample { wi, weight: self.eval(wo, wi) / pdf, pdf_solid_angle: pdf, is_delta: false })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::chi2_test_sphere;
    use crate::sampling::rng::Rng;

    fn wo_at(theta_deg: f32) -> Vec3 {
        let t = theta_deg.to_radians();
        Vec3::new(t.sin(), 0.0, t.cos())
    }

    fn check_sampler(bsdf: Bsdf, wo: Vec3, what: &str) {
        let mut rng = Rng::new(11, 12, 13);
        let mut dirs = Vec::new();
        for _ in 0..300_000 {
            let u = [rng.next_f32(), rng.next_f32(), rng.next_f32()];
            if let Some(s) = bsdf.sample(wo, u) {
                let pdf = bsdf.pdf_solid_angle(wo, s.wi);
                assert!(
                    (s.pdf_solid_angle - pdf).abs() <= 1e-3 * pdf.max(1e-3),
                    "{what}: sample pdf {} vs pdf() {pdf}",
                    s.pdf_solid_angle
                );
                let w = bsdf.eval(wo, s.wi) / pdf;
                assert!((s.weight - w).abs().max_element() <= 1e-3 * w.max_element().max(1.0), "{what}: weight");
                dirs.push(s.wi);
            } else {
                // Absorbed samples are directions below the surface: count them as such.
                dirs.push(Vec3::new(0.0, 0.0, -1.0));
            }
        }
        // The pdf may integrate to < 1 (samples reflected below the surface are lost); those
        // are binned at −z where the pdf is 0, so they must be rare for the test to pass.
        let lost = dirs.iter().filter(|w| w.z < 0.0).count();
        let kept: Vec<Vec3> = dirs.into_iter().filter(|w| w.z >= 0.0).collect();
        let n_kept = kept.len() as f64;
        let n_all = n_kept + lost as f64;
        chi2_test_sphere(&kept, |w| bsdf.pdf_solid_angle(wo, w) as f64 * n_all / n_kept, 24, 48).assert_passes(what);
    }

    #[test]
    fn lambert_sampling_matches_pdf() {
        check_sampler(Bsdf::Lambert { albedo: Vec3::splat(0.5) }, wo_at(30.0), "lambert");
    }

    #[test]
    fn metal_rough_sampling_matches_pdf() {
        for (metallic, alpha, theta) in [(1.0, 0.3, 45.0), (0.0, 0.5, 20.0), (0.5, 0.1, 70.0)] {
            check_sampler(
                Bsdf::MetalRough { base_color: Vec3::new(0.9, 0.6, 0.3), metallic, alpha },
                wo_at(theta),
                "metal/rough",
            );
        }
    }

    #[test]
    fn ggx_ndf_is_normalised_over_projected_area() {
        // ∫ D(h) cos θh dω = 1.
        for alpha in [0.2f32, 0.5, 1.0] {
            let n = 20_000;
            let mut sum = 0.0f64;
            for i in 0..n {
                let cos_t = (i as f64 + 0.5) / n as f64;
                let sin_t = (1.0 - cos_t * cos_t).sqrt();
                let h = Vec3::new(sin_t as f32, 0.0, cos_t as f32);
                sum += ggx_d(h, alpha) as f64 * cos_t * 2.0 * std::f64::consts::PI / n as f64;
            }
            assert!((sum - 1.0).abs() < 1e-2, "alpha {alpha}: {sum}");
        }
    }

    #[test]
    fn white_lambert_and_mirror_conserve_energy() {
        let wo = wo_at(40.0);
        let mirror = Bsdf::Mirror { reflectance: Vec3::ONE };
        let s = mirror.sample(wo, [0.3, 0.2, 0.1]).unwrap();
        assert!(s.is_delta && (s.wi - Vec3::new(-wo.x, 0.0, wo.z)).length() < 1e-6);
        assert_eq!(mirror.eval(wo, s.wi), Vec3::ZERO);
        let lambert = Bsdf::Lambert { albedo: Vec3::ONE };
        let mut rng = Rng::new(1, 1, 1);
        let mean: f32 = (0..10_000)
            .map(|_| lambert.sample(wo, [0.0, rng.next_f32(), rng.next_f32()]).unwrap().weight.x)
            .sum::<f32>()
            / 1e4;
        assert!((mean - 1.0).abs() < 1e-6);
    }

    /// ∫ eval(wo, wi) dwi by midpoint quadrature on an (cos θ, φ) grid of n × 2n cells.
    fn albedo_by_quadrature(bsdf: &Bsdf, wo: Vec3, n: usize) -> f64 {
        let mut sum = 0.0f64;
        for i in 0..n {
            let cos_t = (i as f64 + 0.5) / n as f64;
            let sin_t = (1.0 - cos_t * cos_t).sqrt();
            for j in 0..2 * n {
                let phi = (j as f64 + 0.5) / (2 * n) as f64 * 2.0 * std::f64::consts::PI;
                let wi = Vec3::new((sin_t * phi.cos()) as f32, (sin_t * phi.sin()) as f32, cos_t as f32);
                sum += bsdf.eval(wo, wi).x as f64;
            }
        }
        sum * 2.0 * std::f64::consts::PI / (2 * n * n) as f64
    }

    #[test]
    fn sampling_weights_estimate_the_albedo_without_bias() {
        // E[weight] must equal ∫ f cos dω: checks eval, pdf and sample together. The
        // tolerance is 4 standard errors plus the quadrature error, estimated as twice the
        // difference between two grid resolutions.
        for (bsdf, theta) in [
            (Bsdf::MetalRough { base_color: Vec3::ONE, metallic: 1.0, alpha: 0.5 }, 60.0),
            (Bsdf::MetalRough { base_color: Vec3::splat(0.8), metallic: 0.0, alpha: 0.3 }, 30.0),
            (Bsdf::Lambert { albedo: Vec3::splat(0.7) }, 75.0),
        ] {
            let wo = wo_at(theta);
            let (q1, q2) = (albedo_by_quadrature(&bsdf, wo, 200), albedo_by_quadrature(&bsdf, wo, 400));
            let mut rng = Rng::new(3, 3, 3);
            let n = 200_000;
            let (mut sum, mut sq) = (0.0f64, 0.0f64);
            for _ in 0..n {
                let u = [rng.next_f32(), rng.next_f32(), rng.next_f32()];
                let w = bsdf.sample(wo, u).map_or(0.0, |s| s.weight.x as f64);
                sum += w;
                sq += w * w;
            }
            let mean = sum / n as f64;
            let se = ((sq / n as f64 - mean * mean) / n as f64).sqrt();
            let tol = 4.0 * se + 2.0 * (q1 - q2).abs();
            assert!((mean - q2).abs() < tol, "{bsdf:?}: sampled {mean} ± {se}, quadrature {q2} (±{})", (q1 - q2).abs());
            assert!(q2 <= 1.0 + 1e-3, "{bsdf:?} creates energy: {q2}");
        }
    }
}
