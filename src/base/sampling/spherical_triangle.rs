//! Uniform sampling of the solid angle a triangle subtends: Arvo 1995 ("Stratified Sampling
//! of Spherical Triangles", in the formulation of pbrt-v4) in the range where f32 holds it,
//! rejection from the hemisphere for triangles that fill much of it, area sampling for tiny
//! ones. Twin of the spherical-triangle routines in `shaders/lib/sampling.glsl`.
//!
//! The three regimes by the solid angle Ω (`solid_angle_method`; NEE and the MIS weight of
//! BSDF hits decide from the same Ω):
//! - Ω < `MIN_SPHERICAL_SOLID_ANGLE` (0.05 sr): area sampling. Arvo works on angle sums of
//!   size π whose f32 rounding (a few 1e-7 absolute) is a relative error of the density that
//!   grows as 1/Ω: measured ≤ 4.4e-6 above 0.05 sr, 2.2e-3 near pbrt-v4's 3e-4 sr (the
//!   `arvo_area_is_accurate_above_the_minimum` test); a light this small is sampled as well by
//!   area.
//! - up to `REJECTION_SOLID_ANGLE` (2 sr): Arvo, pdf 1/Ω.
//! - above, up to the whole hemisphere: directions uniform over the hemisphere facing the
//!   light's plane, kept when they hit the triangle, at most `REJECTION_TRIES` tries (the
//!   acceptance is Ω/2π ≥ 1/π). The pdf is exact including the chance that every try misses:
//!   (1 − (1 − Ω/2π)^K) / Ω. Arvo's construction divides by sin α, which vanishes as the
//!   triangle approaches a hemisphere (pbrt-v4 gives up above 6.22 sr): rejection does not.
use crate::sampling::frame::Frame;
use crate::sampling::rng::{pcg_hash, Rng};
use glam::Vec3;
use std::f32::consts::PI;

pub use crate::gpu_types::{MIN_SPHERICAL_SOLID_ANGLE, REJECTION_SOLID_ANGLE, REJECTION_TRIES};

/// Solid angle of triangle (v0, v1, v2) seen from `p` (Van Oosterom & Strackee 1983:
/// tan(Ω/2) = |a·(b×c)| / (1 + a·b + b·c + c·a) with unit a, b, c).
pub fn spherical_triangle_solid_angle(p: Vec3, v0: Vec3, v1: Vec3, v2: Vec3) -> f32 {
    let (Some(a), Some(b), Some(c)) = ((v0 - p).try_normalize(), (v1 - p).try_normalize(), (v2 - p).try_normalize())
    else {
        return 0.0;
    };
    let num = a.dot(b.cross(c)).abs();
    let den = 1.0 + a.dot(b) + b.dot(c) + c.dot(a);
    2.0 * num.atan2(den)
}

/// How a triangle of solid angle Ω is sampled in solid-angle mode (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolidAngleMethod {
    Area,
    Arvo,
    Rejection,
}

pub fn solid_angle_method(solid_angle: f32) -> SolidAngleMethod {
    if !(solid_angle >= MIN_SPHERICAL_SOLID_ANGLE) {
        SolidAngleMethod::Area
    } else if solid_angle < REJECTION_SOLID_ANGLE {
        SolidAngleMethod::Arvo
    } else {
        SolidAngleMethod::Rejection
    }
}

/// Whether solid-angle sampling (Arvo or rejection) is used for this (point, triangle) pair.
pub fn spherical_sampling_is_safe(solid_angle: f32) -> bool {
    solid_angle_method(solid_angle) != SolidAngleMethod::Area
}

/// Density per steradian, inside the triangle, of the solid-angle sampler Ω selects: 1/Ω for
/// Arvo, (1 − (1 − Ω/2π)^K)/Ω for rejection (the chance of a sample at all, spread uniformly).
pub fn pdf_solid_angle_sampling(solid_angle: f32) -> f32 {
    match solid_angle_method(solid_angle) {
        SolidAngleMethod::Area => 0.0,
        SolidAngleMethod::Arvo => pdf_spherical_triangle_solid_angle(solid_angle),
        SolidAngleMethod::Rejection => {
            let miss = (1.0 - solid_angle / (2.0 * PI)).max(0.0);
            (1.0 - miss.powi(REJECTION_TRIES as i32)) / solid_angle
        }
    }
}

/// Where the ray p + t·w meets triangle (v0, v1, v2) (Möller–Trumbore), if it does.
pub fn ray_triangle_distance(p: Vec3, w: Vec3, v0: Vec3, v1: Vec3, v2: Vec3) -> Option<f32> {
    let (e1, e2) = (v1 - v0, v2 - v0);
    let q = w.cross(e2);
    let det = e1.dot(q);
    if det == 0.0 {
        return None;
    }
    let inv = 1.0 / det;
    let s = p - v0;
    let b1 = s.dot(q) * inv;
    let r = s.cross(e1);
    let b2 = w.dot(r) * inv;
    let t = e2.dot(r) * inv;
    (b1 >= 0.0 && b2 >= 0.0 && b1 + b2 <= 1.0 && t > 0.0 && t.is_finite()).then_some(t)
}

/// The random stream of the rejection sampler's further tries, from its first two numbers.
pub fn rejection_stream(u: [f32; 2]) -> Rng {
    Rng { state: pcg_hash(u[0].to_bits() ^ pcg_hash(u[1].to_bits().wrapping_add(0x9e37_79b9))) }
}

/// Rejection sampling (see the module docs): a direction uniform over the triangle's solid
/// angle and its distance to it, or `None` when all `REJECTION_TRIES` tries missed.
/// `normal` is the triangle's front normal; `p` must be on its front side.
pub fn sample_triangle_by_rejection(
    u: [f32; 2],
    p: Vec3,
    v0: Vec3,
    v1: Vec3,
    v2: Vec3,
    normal: Vec3,
) -> Option<(Vec3, f32)> {
    let frame = Frame::from_normal(-normal);
    let mut retry = rejection_stream(u);
    for k in 0..REJECTION_TRIES {
        let uk = if k == 0 { u } else { retry.next_2d() };
        // Uniform over the hemisphere around −normal (the side the triangle is on).
        let z = uk[0];
        let r = (1.0 - z * z).max(0.0).sqrt();
        let phi = 2.0 * PI * uk[1];
        let w = frame.to_world(Vec3::new(r * phi.cos(), r * phi.sin(), z));
        if let Some(t) = ray_triangle_distance(p, w, v0, v1, v2) {
            return Some((w, t));
        }
    }
    None
}

/// Density per steradian of [`sample_spherical_triangle`] for any direction inside the
/// triangle: 1 / Ω (0 when Ω is 0).
pub fn pdf_spherical_triangle_solid_angle(solid_angle: f32) -> f32 {
    if solid_angle > 0.0 {
        1.0 / solid_angle
    } else {
        0.0
    }
}

fn angle_between(a: Vec3, b: Vec3) -> f32 {
    // atan2 form, robust for nearly (anti)parallel vectors and accurate on GPUs too (see
    // `angle_between` in shaders/lib/sampling.glsl).
    a.cross(b).length().atan2(a.dot(b))
}

fn gram_schmidt(v: Vec3, w: Vec3) -> Vec3 {
    v - v.dot(w) * w
}

/// A direction from `p` uniformly distributed over the solid angle of (v0, v1, v2), and its
/// pdf per steradian. `None` for degenerate configurations (the caller falls back to area
/// sampling, which [`spherical_sampling_is_safe`] decides identically on the MIS side).
pub fn sample_spherical_triangle(u: [f32; 2], p: Vec3, v0: Vec3, v1: Vec3, v2: Vec3) -> Option<(Vec3, f32)> {
    let a = (v0 - p).try_normalize()?;
    let b = (v1 - p).try_normalize()?;
    let c = (v2 - p).try_normalize()?;
    let n_ab = a.cross(b).try_normalize()?;
    let n_bc = b.cross(c).try_normalize()?;
    let n_ca = c.cross(a).try_normalize()?;
    let alpha = angle_between(n_ab, -n_ca);
    let beta = angle_between(n_bc, -n_ab);
    let gamma = angle_between(n_ca, -n_bc);
    // Pick the sub-triangle area A' uniformly in [0, A], via the angle sum A' + π.
    let a_pi = alpha + beta + gamma;
    let ap_pi = PI + u[0] * (a_pi - PI);
    let area = a_pi - PI;
    if area <= 0.0 {
        return None;
    }
    let (sin_alpha, cos_alpha) = alpha.sin_cos();
    let (sin_ap, cos_ap) = ap_pi.sin_cos();
    let sin_phi = sin_ap * cos_alpha - cos_ap * sin_alpha;
    let cos_phi = cos_ap * cos_alpha + sin_ap * sin_alpha;
    let k1 = cos_phi + cos_alpha;
    let k2 = sin_phi - sin_alpha * a.dot(b);
    let denom = (k2 * sin_phi + k1 * cos_phi) * sin_alpha;
    let cos_bp =
        if denom != 0.0 { ((k2 + (k2 * cos_phi - k1 * sin_phi) * cos_alpha) / denom).clamp(-1.0, 1.0) } else { 1.0 };
    let sin_bp = (1.0 - cos_bp * cos_bp).max(0.0).sqrt();
    let cp = cos_bp * a + sin_bp * gram_schmidt(c, a).try_normalize()?;
    // Then a point on the arc between b and c' uniformly in cos θ.
    let cos_theta = 1.0 - u[1] * (1.0 - cp.dot(b));
    let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    let w = cos_theta * b + sin_theta * gram_schmidt(cp, b).try_normalize().unwrap_or(Vec3::ZERO);
    let w = w.try_normalize()?;
    Some((w, pdf_spherical_triangle_solid_angle(spherical_triangle_solid_angle(p, v0, v1, v2))))
}

/// Distance along `dir` from `p` to the plane of the triangle (None if parallel or behind).
pub fn distance_to_triangle_plane(p: Vec3, dir: Vec3, v0: Vec3, normal: Vec3) -> Option<f32> {
    let denom = dir.dot(normal);
    if denom.abs() < 1e-12 {
        return None;
    }
    let t = (v0 - p).dot(normal) / denom;
    (t > 0.0 && t.is_finite()).then_some(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::chi2_test_sphere;
    use crate::sampling::rng::Rng;

    /// Whether the ray p + t·d hits triangle (v0, v1, v2) (Möller–Trumbore, in f64, with the
    /// edges widened by 1e-4: the f32 spherical construction lands up to ~1e-5 outside).
    const EDGE: f64 = 1e-4;
    fn hits(p: Vec3, d: Vec3, v0: Vec3, v1: Vec3, v2: Vec3) -> bool {
        let (p, d, v0, v1, v2) = (p.as_dvec3(), d.as_dvec3(), v0.as_dvec3(), v1.as_dvec3(), v2.as_dvec3());
        let (e1, e2) = (v1 - v0, v2 - v0);
        let q = d.cross(e2);
        let det = e1.dot(q);
        if det.abs() < 1e-12 {
            return false;
        }
        let s = p - v0;
        let u = s.dot(q) / det;
        let r = s.cross(e1);
        let v = d.dot(r) / det;
        let t = e2.dot(r) / det;
        u >= -EDGE && v >= -EDGE && u + v <= 1.0 + EDGE && t > 0.0
    }

    #[test]
    fn distance_to_the_light_plane() {
        let (v0, n) = (Vec3::new(0.0, 2.0, 0.0), -Vec3::Y);
        let d = distance_to_triangle_plane(Vec3::ZERO, Vec3::new(0.6, 0.8, 0.0), v0, n).unwrap();
        assert!((d - 2.5).abs() < 1e-6, "{d}");
        assert!(distance_to_triangle_plane(Vec3::ZERO, Vec3::X, v0, n).is_none(), "parallel");
        assert!(distance_to_triangle_plane(Vec3::ZERO, -Vec3::Y, v0, n).is_none(), "behind");
    }

    #[test]
    fn solid_angle_of_an_octant() {
        // The triangle (X, Y, Z) seen from the origin covers one octant: 4π/8.
        let o = spherical_triangle_solid_angle(Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z);
        assert!((o - std::f32::consts::PI / 2.0).abs() < 1e-5, "{o}");
    }

    #[test]
    fn samples_are_uniform_in_the_triangles_solid_angle() {
        for (p, v0, v1, v2) in [
            (Vec3::ZERO, Vec3::new(-1.0, 1.0, -1.0), Vec3::new(1.0, 1.2, -1.0), Vec3::new(0.2, 1.0, 1.0)),
            (Vec3::new(0.3, -0.2, 0.1), Vec3::X * 2.0, Vec3::Y * 2.0, Vec3::Z * 2.0),
            (Vec3::ZERO, Vec3::new(-0.2, 0.1, -1.0), Vec3::new(0.3, 0.0, -1.2), Vec3::new(0.0, 0.4, -0.9)),
        ] {
            let omega = spherical_triangle_solid_angle(p, v0, v1, v2);
            assert!(spherical_sampling_is_safe(omega));
            let mut rng = Rng::new(21, 22, 23);
            let mut dirs = Vec::new();
            for _ in 0..200_000 {
                let (w, pdf) = sample_spherical_triangle(rng.next_2d(), p, v0, v1, v2).expect("non-degenerate");
                assert!((pdf - 1.0 / omega).abs() < 1e-3 * pdf);
                dirs.push(w);
            }
            let inside = dirs.iter().filter(|w| hits(p, **w, v0, v1, v2)).count();
            assert!(inside as f64 > 0.999 * dirs.len() as f64, "samples leave the triangle: {inside}");
            chi2_test_sphere(&dirs, |w| if hits(p, w, v0, v1, v2) { 1.0 / omega as f64 } else { 0.0 }, 64, 128)
                .assert_passes("spherical triangle");
        }
    }

    #[test]
    fn tiny_and_degenerate_triangles_are_not_sampled_spherically() {
        let far = spherical_triangle_solid_angle(
            Vec3::ZERO,
            Vec3::new(0.0, 0.0, -100.0),
            Vec3::new(0.1, 0.0, -100.0),
            Vec3::new(0.0, 0.1, -100.0),
        );
        assert!(!spherical_sampling_is_safe(far));
        let edge_on = spherical_triangle_solid_angle(
            Vec3::ZERO,
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 1.0),
        );
        assert!(!spherical_sampling_is_safe(edge_on) && edge_on.abs() < 1e-6);
        assert!(sample_spherical_triangle([0.5, 0.5], Vec3::ZERO, Vec3::X, Vec3::X * 2.0, Vec3::new(1.0, 0.0, 1.0))
            .is_none());
    }
}

#[cfg(test)]
mod irradiance_tests {
    use super::*;
    use crate::sampling::rng::Rng;

    /// ∫ cos θ dω over the light by solid-angle sampling equals π × the closed-form form factor
    /// of a rectangle (split into two triangles) above the point.
    #[test]
    fn solid_angle_sampling_estimates_rectangle_irradiance() {
        let (x1, x2, z1, z2, h) = (-0.5f32, 0.5f32, -0.25f32, 0.25f32, 1.0f32);
        let p = Vec3::new(0.1, 0.0, 0.05);
        let quad = [Vec3::new(x1, h, z1), Vec3::new(x2, h, z1), Vec3::new(x2, h, z2), Vec3::new(x1, h, z2)];
        let corner = |a: f64, b: f64| {
            let (x, y) = (a / h as f64, b / h as f64);
            let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
            (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / (2.0 * std::f64::consts::PI)
        };
        let (px, pz) = (p.x as f64, p.z as f64);
        let ff = corner(x2 as f64 - px, z2 as f64 - pz)
            - corner(x1 as f64 - px, z2 as f64 - pz)
            - corner(x2 as f64 - px, z1 as f64 - pz)
            + corner(x1 as f64 - px, z1 as f64 - pz);
        let mut rng = Rng::new(1, 1, 1);
        let n = 400_000;
        let mut total = 0.0f64;
        let mut var = 0.0f64;
        for tri in [[quad[0], quad[1], quad[2]], [quad[0], quad[2], quad[3]]] {
            let (mut s, mut s2) = (0.0f64, 0.0f64);
            for _ in 0..n {
                let (w, pdf) = sample_spherical_triangle(rng.next_2d(), p, tri[0], tri[1], tri[2]).unwrap();
                let v = (w.y.max(0.0) / pdf) as f64;
                s += v;
                s2 += v * v;
            }
            let m = s / n as f64;
            total += m;
            var += (s2 / n as f64 - m * m) / n as f64;
        }
        let expected = std::f64::consts::PI * ff;
        assert!((total - expected).abs() < 4.0 * var.sqrt(), "{total} ± {} vs {expected}", var.sqrt());
    }
}

#[cfg(test)]
mod regime_tests {
    use super::*;
    use crate::sampling::chi2::chi2_test_sphere;
    use glam::DVec3;

    /// ∫ cos θ dω over a polygon seen from p, about the polygon's plane normal at p (Lambert's
    /// formula, in f64): Σ_edges angle(v_i, v_i+1) · n·normalize(v_i × v_i+1) / 2.
    fn projected_solid_angle(p: Vec3, axis: Vec3, poly: &[Vec3]) -> f64 {
        let (p, axis) = (p.as_dvec3(), axis.as_dvec3());
        let mut sum = 0.0;
        for i in 0..poly.len() {
            let (a, b) =
                ((poly[i].as_dvec3() - p).normalize(), (poly[(i + 1) % poly.len()].as_dvec3() - p).normalize());
            let c = a.cross(b);
            sum += c.length().atan2(a.dot(b)) * axis.dot(c.normalize());
        }
        (sum / 2.0).abs()
    }

    fn exact_solid_angle(p: Vec3, v: [Vec3; 3]) -> f64 {
        let [a, b, c] = v.map(|x| (x.as_dvec3() - p.as_dvec3()).normalize());
        2.0 * a.dot(b.cross(c)).abs().atan2(1.0 + a.dot(b) + b.dot(c) + c.dot(a))
    }

    /// Arvo's area, from the same f32 angles the sampler uses: its relative error against f64 is
    /// what biases the density. Measured on these 200 triangles: at most 4.4e-6 from
    /// MIN_SPHERICAL_SOLID_ANGLE (0.05 sr) up; 2.2e-3 between 1e-4 and 1e-3 sr, around the old
    /// pbrt-v4 threshold of 3e-4 sr (the error grows as 1/Ω).
    #[test]
    fn arvo_area_is_accurate_above_the_minimum() {
        let p = Vec3::new(0.013, -0.021, 0.007);
        let mut worst_above = 0.0f64;
        let mut at_old_threshold = 0.0f64;
        for k in 0..200 {
            // Triangles of decreasing size at distance 1, varied shapes.
            let s = 2.0f32.powf(-(k as f32) / 20.0);
            let t = k as f32 * 0.37;
            let v = [
                Vec3::new(-s * t.cos(), -s * 0.5, -1.0),
                Vec3::new(s * 0.8, s * (0.3 + 0.2 * t.sin()), -1.1),
                Vec3::new(0.1 * s, s, -0.95),
            ];
            let omega = exact_solid_angle(p, v);
            let (a, b, c) = ((v[0] - p).normalize(), (v[1] - p).normalize(), (v[2] - p).normalize());
            let (n_ab, n_bc, n_ca) = (a.cross(b).normalize(), b.cross(c).normalize(), c.cross(a).normalize());
            let area = angle_between(n_ab, -n_ca) + angle_between(n_bc, -n_ab) + angle_between(n_ca, -n_bc) - PI;
            let rel = ((area as f64 - omega) / omega).abs();
            if omega >= MIN_SPHERICAL_SOLID_ANGLE as f64 {
                worst_above = worst_above.max(rel);
            } else if (1e-4..1e-3).contains(&omega) {
                at_old_threshold = at_old_threshold.max(rel);
            }
        }
        assert!(worst_above < 2e-5, "relative error of Arvo's area above the minimum: {worst_above}");
        assert!(at_old_threshold > 1e-4, "the old threshold was too low: {at_old_threshold}");
    }

    /// A triangle filling most of the hemisphere (the point 1e-3 under its interior) is sampled
    /// by rejection: uniform over its solid angle (chi-square), and ∫cos dω estimated with the
    /// pdf matches Lambert's exact formula.
    #[test]
    fn rejection_sampling_of_a_near_hemisphere() {
        let p = Vec3::ZERO;
        let v = [Vec3::new(-3.0, 1e-3, -2.0), Vec3::new(3.0, 1e-3, -2.0), Vec3::new(0.0, 1e-3, 4.0)];
        let normal = -Vec3::Y;
        let omega = spherical_triangle_solid_angle(p, v[0], v[1], v[2]);
        assert_eq!(solid_angle_method(omega), SolidAngleMethod::Rejection, "Ω = {omega}");
        assert!(omega > 6.22, "beyond pbrt-v4's limit: {omega}");
        let pdf = pdf_solid_angle_sampling(omega);
        let mut rng = Rng::new(5, 6, 7);
        let (n, mut dirs, mut sum, mut sum2) = (200_000, Vec::new(), 0.0f64, 0.0f64);
        for _ in 0..n {
            let (w, t) =
                sample_triangle_by_rejection(rng.next_2d(), p, v[0], v[1], v[2], normal).expect("Ω ≈ 2π: a hit");
            assert!(t > 0.0);
            let x = w.y as f64 / pdf as f64;
            sum += x;
            sum2 += x * x;
            dirs.push(w);
        }
        let inside = |w: Vec3| ray_triangle_distance(p, w, v[0], v[1], v[2]).is_some();
        chi2_test_sphere(&dirs, |w| if inside(w) { 1.0 / omega as f64 } else { 0.0 }, 64, 128)
            .assert_passes("rejection");
        let mean = sum / n as f64;
        let se = ((sum2 / n as f64 - mean * mean) / n as f64).sqrt();
        let exact = projected_solid_angle(p, Vec3::Y, &v);
        assert!((mean - exact).abs() < 4.0 * se, "∫cos dω: {mean} ± {se} vs {exact}");
        // The pdf counts the (tiny) chance that every try misses.
        let q = omega / (2.0 * PI);
        assert!((pdf * omega - (1.0 - (1.0 - q).powi(REJECTION_TRIES as i32))).abs() < 1e-6);
        let _ = DVec3::ZERO;
    }
}
