//! BSDF evaluation, sampling and pdfs in the local shading frame (normal = +z, the side of the
//! outgoing direction: callers flip the frame so `wo.z > 0`). Twin of `shaders/lib/bsdf.glsl`.
//!
//! `eval` returns f·|cos θi| (what the estimator multiplies by), `sample` returns the weight
//! f·|cos θi| / pdf, and `pdf_solid_angle` the density `sample` draws `wi` with.
//!
//! Transmission (the smooth dielectric, and the transmissive share of a glTF metal/rough
//! material) sends `wi` below the local surface (`wi.z < 0`). Its weight carries the radiance
//! factor 1/η² of a ray crossing into a medium η times denser (pbrt-v4's `TransportMode::
//! Radiance`): light entering glass is compressed into a smaller solid angle, so the camera
//! path's throughput drops by 1/η² on entering and rises by η² on leaving.
use crate::sampling::warp::{pdf_cosine_hemisphere_solid_angle, sample_cosine_hemisphere};
use glam::Vec3;
use std::f32::consts::{FRAC_1_PI, PI};

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bsdf {
    Lambert {
        albedo: Vec3,
    },
    Mirror {
        reflectance: Vec3,
    },
    /// glTF metal/rough; `transmission` is KHR_materials_transmission's factor: that share of
    /// the dielectric base (not the metal) is a smooth dielectric of relative index `eta`
    /// (tinted by `base_color` in transmission, untinted in reflection).
    MetalRough {
        base_color: Vec3,
        metallic: f32,
        alpha: f32,
        transmission: f32,
        eta: f32,
    },
    /// A smooth dielectric interface: exact Fresnel reflection (tinted by `reflectance`) and
    /// refraction (tinted by `transmittance`), total internal reflection included. `eta` is
    /// the index on the far side of the surface over the index on `wo`'s side (Ni seen from
    /// outside, 1/Ni from inside).
    Dielectric {
        eta: f32,
        reflectance: Vec3,
        transmittance: Vec3,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BsdfSample {
    pub wi: Vec3,
    /// f·|cos θi| / pdf (for a delta lobe: the reflectance).
    pub weight: Vec3,
    /// Density per steradian; for a delta lobe the discrete probability of the lobe.
    pub pdf_solid_angle: f32,
    pub is_delta: bool,
    /// η² of a transmission (the factor the 1/η² radiance scaling took off the weight), 1
    /// otherwise: Russian roulette undoes it so that a path inside glass is not cut for it.
    pub eta_scale: f32,
}

/// Unpolarised Fresnel reflectance of a smooth dielectric interface for light arriving at
/// cos θi = `cos_i` (> 0) on the side of index 1 with index `eta` on the other side, and the
/// cosine of the refracted direction (`None` under total internal reflection, where F = 1).
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> (f32, Option<f32>) {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return (1.0, None);
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let r_s = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    let r_p = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    (0.5 * (r_s * r_s + r_p * r_p), Some(cos_t))
}

/// Samples the smooth dielectric: reflection with probability F, refraction with 1 − F, so
/// each weight is its tint alone (times 1/η² for refraction). `pdf_solid_angle` is the
/// lobe's discrete probability scaled by `lobe_probability` (the share of the material the
/// caller gave this lobe; the weight divides it out again).
pub fn sample_smooth_dielectric(
    wo: Vec3,
    eta: f32,
    reflectance: Vec3,
    transmittance: Vec3,
    u: f32,
    lobe_probability: f32,
) -> BsdfSample {
    let (f, cos_t) = fresnel_dielectric(wo.z, eta);
    match cos_t {
        Some(cos_t) if u >= f => BsdfSample {
            wi: Vec3::new(-wo.x / eta, -wo.y / eta, -cos_t),
            weight: transmittance / (eta * eta),
            pdf_solid_angle: lobe_probability * (1.0 - f),
            is_delta: true,
            eta_scale: eta * eta,
        },
        _ => BsdfSample {
            wi: Vec3::new(-wo.x, -wo.y, wo.z),
            weight: reflectance,
            pdf_solid_angle: lobe_probability * f,
            is_delta: true,
            eta_scale: 1.0,
        },
    }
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

    /// Probability of sampling the smooth-dielectric (delta) lobe of a transmissive metal/rough
    /// material: exactly its share of the BSDF, (1 − metallic) × transmission.
    pub fn transmission_lobe_probability(metallic: f32, transmission: f32) -> f32 {
        (1.0 - metallic.clamp(0.0, 1.0)) * transmission.clamp(0.0, 1.0)
    }

    /// True when every lobe is a delta (NEE cannot contribute: it is skipped).
    pub fn is_delta(&self) -> bool {
        match *self {
            Bsdf::Mirror { .. } | Bsdf::Dielectric { .. } => true,
            Bsdf::MetalRough { metallic, transmission, .. } => {
                Self::transmission_lobe_probability(metallic, transmission) >= 1.0
            }
            Bsdf::Lambert { .. } => false,
        }
    }

    /// f(wo, wi)·|cos θi| (zero for delta lobes, which only `sample` can produce).
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Vec3::ZERO;
        }
        match *self {
            Bsdf::Lambert { albedo } => albedo * FRAC_1_PI * wi.z,
            Bsdf::Mirror { .. } | Bsdf::Dielectric { .. } => Vec3::ZERO,
            Bsdf::MetalRough { base_color, metallic, alpha, transmission, .. } => {
                let h = (wo + wi).normalize();
                let vdoth = wo.dot(h).max(0.0);
                let spec = ggx_d(h, alpha) * ggx_g2(wo, wi, alpha) / (4.0 * wo.z * wi.z);
                let f_metal = fresnel_schlick(base_color, vdoth);
                let f_dielectric = fresnel_schlick(Vec3::splat(0.04), vdoth).x;
                let dielectric = base_color * FRAC_1_PI * (1.0 - f_dielectric) + Vec3::splat(f_dielectric * spec);
                let metal = f_metal * spec;
                (dielectric * ((1.0 - metallic) * (1.0 - transmission)) + metal * metallic) * wi.z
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
            Bsdf::Mirror { .. } | Bsdf::Dielectric { .. } => 0.0,
            Bsdf::MetalRough { metallic, alpha, transmission, .. } => {
                let ps = Self::specular_lobe_probability(metallic);
                (1.0 - Self::transmission_lobe_probability(metallic, transmission))
                    * (ps * pdf_ggx_vndf_reflect_solid_angle(wo, wi, alpha)
                        + (1.0 - ps) * pdf_cosine_hemisphere_solid_angle(wi))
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
                Some(BsdfSample { wi, weight: albedo, pdf_solid_angle: pdf, is_delta: false, eta_scale: 1.0 })
            }
            Bsdf::Mirror { reflectance } => Some(BsdfSample {
                wi: Vec3::new(-wo.x, -wo.y, wo.z),
                weight: reflectance,
                pdf_solid_angle: 1.0,
                is_delta: true,
                eta_scale: 1.0,
            }),
            Bsdf::Dielectric { eta, reflectance, transmittance } => {
                Some(sample_smooth_dielectric(wo, eta, reflectance, transmittance, u[0], 1.0))
            }
            Bsdf::MetalRough { base_color, metallic, alpha, transmission, eta } => {
                // u[0] picks the lobe: [0, pt) the dielectric (rescaled to [0, 1) for its own
                // Fresnel choice), the rest the metal/rough lobes (rescaled likewise).
                let pt = Self::transmission_lobe_probability(metallic, transmission);
                if u[0] < pt {
                    return Some(sample_smooth_dielectric(wo, eta, Vec3::ONE, base_color, u[0] / pt, pt));
                }
                let u0 = if pt > 0.0 { ((u[0] - pt) / (1.0 - pt)).min(1.0 - f32::EPSILON / 2.0) } else { u[0] };
                let ps = Self::specular_lobe_probability(metallic);
                let wi = if u0 < ps {
                    reflect(wo, sample_ggx_vndf(wo, alpha, [u[1], u[2]]))
                } else {
                    sample_cosine_hemisphere([u[1], u[2]]).0
                };
                let pdf = self.pdf_solid_angle(wo, wi);
                if wi.z <= 0.0 || pdf <= 0.0 {
                    return None;
                }
                Some(BsdfSample {
                    wi,
                    weight: self.eval(wo, wi) / pdf,
                    pdf_solid_angle: pdf,
                    is_delta: false,
                    eta_scale: 1.0,
                })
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
                Bsdf::MetalRough { base_color: Vec3::new(0.9, 0.6, 0.3), metallic, alpha, transmission: 0.0, eta: 1.5 },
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
            (Bsdf::MetalRough { base_color: Vec3::ONE, metallic: 1.0, alpha: 0.5, transmission: 0.0, eta: 1.5 }, 60.0),
            (
                Bsdf::MetalRough {
                    base_color: Vec3::splat(0.8),
                    metallic: 0.0,
                    alpha: 0.3,
                    transmission: 0.0,
                    eta: 1.5,
                },
                30.0,
            ),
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

    #[test]
    fn dielectric_fresnel_matches_closed_forms() {
        // Normal incidence: ((η − 1)/(η + 1))², from either side.
        for eta in [1.33f32, 1.5, 2.5] {
            let r0 = ((eta - 1.0) / (eta + 1.0)).powi(2);
            assert!((fresnel_dielectric(1.0, eta).0 - r0).abs() < 1e-6, "η {eta}");
            assert!((fresnel_dielectric(1.0, 1.0 / eta).0 - r0).abs() < 1e-6, "1/η {eta}");
        }
        // Brewster's angle tan θ = η: the p-polarised half vanishes, F = r_s²/2.
        let eta = 1.5f32;
        let theta_b = eta.atan();
        let (f, cos_t) = fresnel_dielectric(theta_b.cos(), eta);
        let cos_t = cos_t.unwrap();
        let r_s = (theta_b.cos() - eta * cos_t) / (theta_b.cos() + eta * cos_t);
        assert!((f - 0.5 * r_s * r_s).abs() < 1e-6);
        // Reciprocity: the refracted direction sees the same reflectance from the other side.
        for deg in [10.0f32, 40.0, 70.0, 89.0] {
            let (f_in, cos_t) = fresnel_dielectric(deg.to_radians().cos(), eta);
            let (f_out, _) = fresnel_dielectric(cos_t.unwrap(), 1.0 / eta);
            // (f32: at 89° the cosines carry ~1e-5 relative rounding, F a few 1e-5.)
            assert!((f_in - f_out).abs() < 1e-4, "{deg}°: {f_in} vs {f_out}");
        }
        // Total internal reflection beyond the critical angle asin(1/η), seen from inside.
        let critical = (1.0 / eta).asin();
        assert_eq!(fresnel_dielectric((critical + 0.01).cos(), 1.0 / eta), (1.0, None));
        assert!(fresnel_dielectric((critical - 0.01).cos(), 1.0 / eta).1.is_some());
    }

    #[test]
    fn dielectric_sampling_follows_snell_and_fresnel() {
        let eta = 1.5f32;
        for (theta, side_eta) in [(30.0, eta), (60.0, eta), (30.0, 1.0 / eta), (50.0, 1.0 / eta)] {
            let wo = wo_at(theta);
            let glass = Bsdf::Dielectric { eta: side_eta, reflectance: Vec3::ONE, transmittance: Vec3::splat(0.5) };
            let (f, cos_t) = fresnel_dielectric(wo.z, side_eta);
            let mut rng = Rng::new(5, 6, 7);
            let n = 100_000;
            let mut reflected = 0usize;
            for _ in 0..n {
                let s = glass.sample(wo, [rng.next_f32(), rng.next_f32(), rng.next_f32()]).unwrap();
                assert!(s.is_delta && (s.wi.length() - 1.0).abs() < 1e-5);
                assert_eq!(glass.eval(wo, s.wi), Vec3::ZERO);
                if s.wi.z > 0.0 {
                    reflected += 1;
                    assert!((s.wi - Vec3::new(-wo.x, -wo.y, wo.z)).length() < 1e-6);
                    assert_eq!((s.weight, s.pdf_solid_angle, s.eta_scale), (Vec3::ONE, f, 1.0));
                } else {
                    // Snell: η_i sin θi = η_t sin θt, in the plane of incidence, opposite side.
                    let sin_t = (s.wi.x * s.wi.x + s.wi.y * s.wi.y).sqrt();
                    assert!((sin_t * side_eta - wo.x).abs() < 1e-5 && s.wi.x * wo.x <= 0.0);
                    assert!((-s.wi.z - cos_t.unwrap()).abs() < 1e-5);
                    assert!((s.weight - Vec3::splat(0.5 / (side_eta * side_eta))).abs().max_element() < 1e-6);
                    assert!((s.pdf_solid_angle - (1.0 - f)).abs() < 1e-6 && s.eta_scale == side_eta * side_eta);
                }
            }
            // The reflected fraction is Fresnel's F, within 4 binomial standard errors.
            let frac = reflected as f64 / n as f64;
            let se = (f as f64 * (1.0 - f as f64) / n as f64).sqrt();
            assert!((frac - f as f64).abs() < 4.0 * se + 1e-9, "θ {theta}, η {side_eta}: {frac} vs F {f}");
        }
        // Beyond the critical angle every sample reflects, with the full weight.
        let glass = Bsdf::Dielectric { eta: 1.0 / eta, reflectance: Vec3::ONE, transmittance: Vec3::ONE };
        let s = glass.sample(wo_at(60.0), [0.999, 0.5, 0.5]).unwrap();
        assert!(s.wi.z > 0.0 && s.weight == Vec3::ONE && s.pdf_solid_angle == 1.0);
    }

    #[test]
    fn transmissive_metal_rough_splits_into_delta_and_glossy_without_bias() {
        // E[weight of non-delta samples] = ∫ eval (the glossy share); E[weight of delta
        // samples] = (1 − metallic)·t·(F + (1 − F)·base/η²), checked within 4 standard errors.
        let (metallic, transmission, eta) = (0.2f32, 0.7f32, 1.5f32);
        let base = Vec3::splat(0.6);
        let bsdf = Bsdf::MetalRough { base_color: base, metallic, alpha: 0.4, transmission, eta };
        let wo = wo_at(35.0);
        let (q1, q2) = (albedo_by_quadrature(&bsdf, wo, 200), albedo_by_quadrature(&bsdf, wo, 400));
        let (f, _) = fresnel_dielectric(wo.z, eta);
        let pt = (1.0 - metallic) * transmission;
        let delta_expected = (pt * (f + (1.0 - f) * base.x / (eta * eta))) as f64;
        let mut rng = Rng::new(9, 9, 9);
        let n = 200_000;
        let (mut glossy, mut glossy_sq, mut delta, mut delta_sq) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for _ in 0..n {
            let u = [rng.next_f32(), rng.next_f32(), rng.next_f32()];
            let Some(s) = bsdf.sample(wo, u) else { continue };
            let w = s.weight.x as f64;
            if s.is_delta {
                delta += w;
                delta_sq += w * w;
            } else {
                let pdf = bsdf.pdf_solid_angle(wo, s.wi);
                assert!((s.pdf_solid_angle - pdf).abs() <= 1e-3 * pdf.max(1e-3));
                glossy += w;
                glossy_sq += w * w;
            }
        }
        let nf = n as f64;
        let (gm, dm) = (glossy / nf, delta / nf);
        let (gse, dse) = (((glossy_sq / nf - gm * gm) / nf).sqrt(), ((delta_sq / nf - dm * dm) / nf).sqrt());
        assert!((gm - q2).abs() < 4.0 * gse + 2.0 * (q1 - q2).abs(), "glossy share {gm} ± {gse} vs {q2}");
        assert!((dm - delta_expected).abs() < 4.0 * dse, "delta share {dm} ± {dse} vs {delta_expected}");
        assert!(!bsdf.is_delta());
        let clear = Bsdf::MetalRough { base_color: base, metallic: 0.0, alpha: 0.4, transmission: 1.0, eta };
        assert!(clear.is_delta() && clear.eval(wo, Vec3::Z) == Vec3::ZERO);
    }
}
