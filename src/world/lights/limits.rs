//! The numeric limits a scene's lights and geometry sit near, for `neelab info` (docs/next-event-estimation.md,
//! "Precision" lists each limit and what happens past it).
use super::{Light, LightList};
use crate::scene::numeric::{closer_than, Extremes};
use crate::scene::{Environment, Scene};

/// Radiance (and intensity / d², irradiance) above which a sample's square, the per-pixel
/// variance's M2, overflows f32: 2⁶⁴ ≈ 1.8e19. The mean holds up to f32's largest value.
pub const RADIANCE_LIMIT: f64 = 18_446_744_073_709_551_616.0;

/// A point light closer to the largest triangle than this many times that triangle's centroid
/// error bound lights it with an error above 1e-4 relative.
pub const NEAR_FACTOR: f64 = 1e4;

/// The lights' extremes.
#[derive(Debug, Clone, PartialEq)]
pub struct LightExtremes {
    /// Largest and smallest positive power (f64, W, luminance-weighted), if any light has one.
    pub power_range: Option<(f64, f64)>,
    /// The largest emission value of any light (radiance, intensity or irradiance channel).
    pub brightest_emission: f64,
}

impl LightExtremes {
    pub fn of(scene: &Scene, lights: &LightList) -> LightExtremes {
        let positive: Vec<f64> = lights.powers.iter().copied().filter(|p| p.is_finite() && *p > 0.0).collect();
        let power_range = (!positive.is_empty())
            .then(|| (positive.iter().copied().fold(0.0, f64::max), positive.iter().copied().fold(f64::MAX, f64::min)));
        let mut brightest = 0.0f64;
        for l in &lights.lights {
            let e = match l {
                Light::Triangle { emission, .. } => emission.max_element(),
                Light::Point { intensity, .. } | Light::Spot { intensity, .. } => intensity.max_element(),
                Light::Directional { irradiance, .. } => irradiance.max_element(),
                Light::Environment => 0.0,
            };
            brightest = brightest.max(e as f64);
        }
        match &scene.environment {
            Environment::Color(c) => brightest = brightest.max(c.max_element() as f64),
            Environment::Map { map, scale } => {
                let texel = map.texels.iter().fold(0.0f32, |m, t| m.max(t.max_element()));
                brightest = brightest.max(texel as f64 * *scale as f64);
            }
        }
        LightExtremes { power_range, brightest_emission: brightest }
    }
}

/// What `neelab info` warns about: each a limit the scene crosses, with what happens there.
pub fn numeric_warnings(lights: &LightList, geometry: &Extremes, ex: &LightExtremes) -> Vec<String> {
    let mut warnings = Vec::new();
    if let Some(largest) = &geometry.largest {
        // (Point lights only: their light goes as 1/d², so an error in where the surface is
        // shows in what it receives. A camera that near sees the surface where it is.)
        let mut near: Vec<(String, f64)> = Vec::new();
        for (i, l) in lights.lights.iter().enumerate() {
            if let Light::Point { position, .. } | Light::Spot { position, .. } = l {
                if let Some(d) = closer_than(largest, position.as_dvec3(), NEAR_FACTOR) {
                    near.push((format!("{} light {i}", l.kind_name()), d));
                }
            }
        }
        if let Some((what, d)) = near.first() {
            warnings.push(format!(
                "{what}{} is {d:.3e} from the largest triangle (edge {:.3e}), whose surface f32 places only to ±{:.3e} \
                 near its middle: the light there is off by up to {:.1e} relative; split that triangle (a vertex near the \
                 light makes the bound small there)",
                if near.len() > 1 { format!(" (and {} more)", near.len() - 1) } else { String::new() },
                largest.longest_edge,
                largest.centroid_error,
                largest.centroid_error as f64 / d.max(f64::MIN_POSITIVE),
            ));
        }
    }
    if ex.brightest_emission > RADIANCE_LIMIT {
        warnings.push(format!(
            "a light's emission reaches {:.3e}, beyond {RADIANCE_LIMIT:.3e}: the per-pixel variance (and the variance AOV) \
             overflows f32 where such light arrives; the mean image holds values up to {:.3e}",
            ex.brightest_emission,
            f32::MAX
        ));
    }
    if let Some((hi, lo)) = ex.power_range {
        if lo < hi * 2f64.powi(-64) {
            warnings.push(format!(
                "light powers span {:.3e} to {lo:.3e}: the tree samples lights dimmer than 2^-64 of the brightest as if they \
                 had that much power (their pmf stays positive), and the power sampler gives no light less than 2^-32",
                hi
            ));
        }
    }
    if let Some((i, c)) = lights.surface_contacts.iter().max_by(|a, b| a.1.moved.total_cmp(&b.1.moved)) {
        let n = lights.surface_contacts.len();
        warnings.push(format!(
            "{n} point/spot light(s) lie in a surface, within its rounding, and were moved off it to its front side so \
             that shadow rays to them do not hit the surface they lie in (the farthest: {} light {i}, moved {:.3e}, in \
             {} triangle(s))",
            lights.lights[*i].kind_name(),
            c.moved,
            c.triangles
        ));
    }
    warnings
}
