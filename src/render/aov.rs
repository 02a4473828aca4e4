//! Arbitrary output variables: per-technique layers filled by the same paths that make the
//! beauty image. Only the AOVs asked for are compiled in (`#define AOV_<NAME> <slot>`); each
//! has its own vec4 accumulation slot per pixel.
//!
//! Decompositions (every contribution of a path lands in exactly one layer of each):
//! - beauty = emission + nee + bsdf_hit
//! - beauty = emission + direct + indirect = emission + bounce1 + bounce2 + bounce3plus
//!
//! where `emission` is what the camera sees directly (0 scattering events), a NEE contribution
//! made at the vertex after k scattering events has k + 1, and an emitter found by a BSDF ray
//! after k scattering events has k; `direct` = 1 event, `indirect` = 2 or more.

use crate::image::Image;

/// How an AOV's accumulated vec4 becomes a pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Normalization {
    /// Σ value / finite samples: a decomposition of beauty.
    PerSample,
    /// Σ value / Σ events (stored in .w): a mean over events (NEE samples, shadow rays).
    PerEvent,
    /// Written by the pixel's first sample: geometry of the first hit.
    FirstSample,
    /// Counts of four classes (.xyzw) as fractions of their sum.
    ClassFractions,
}

macro_rules! aovs {
    ($($variant:ident => $name:literal, $norm:ident, $channels:literal, $doc:literal;)*) => {
        /// An AOV. Its EXR layer name is [`Aov::name`].
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Aov { $(#[doc = $doc] $variant,)* }

        impl Aov {
            pub const ALL: &'static [Aov] = &[$(Aov::$variant,)*];

            pub fn name(self) -> &'static str {
                match self { $(Aov::$variant => $name,)* }
            }

            pub fn normalization(self) -> Normalization {
                match self { $(Aov::$variant => Normalization::$norm,)* }
            }

            /// Channels written to EXR (3 = R, G, B; 4 adds A).
            pub fn channels(self) -> usize {
                match self { $(Aov::$variant => $channels,)* }
            }

            pub fn description(self) -> &'static str {
                match self { $(Aov::$variant => $doc,)* }
            }
        }
    };
}

aovs! {
    Beauty => "beauty", PerSample, 3, "The image (the mean of the finite samples).";
    Emission => "emission", PerSample, 3, "Emitters and environment seen directly by the camera.";
    Nee => "nee", PerSample, 3, "All NEE contributions, at every vertex, MIS-weighted as used.";
    BsdfHit => "bsdf_hit", PerSample, 3, "All emission found by BSDF-sampled rays, MIS-weighted as used.";
    NeeUnweighted => "nee_unweighted", PerSample, 3, "The NEE contributions before MIS weights.";
    BsdfHitUnweighted => "bsdf_hit_unweighted", PerSample, 3, "The BSDF-hit contributions before MIS weights (counted even where the integrator discards them).";
    Direct => "direct", PerSample, 3, "Contributions with one scattering event.";
    Indirect => "indirect", PerSample, 3, "Contributions with two or more scattering events.";
    Bounce1 => "bounce1", PerSample, 3, "Contributions with one scattering event (= direct).";
    Bounce2 => "bounce2", PerSample, 3, "Contributions with two scattering events.";
    Bounce3Plus => "bounce3plus", PerSample, 3, "Contributions with three or more scattering events.";
    MisWeightNee => "mis_weight_nee", PerEvent, 3, "Mean MIS weight given to NEE samples (1 for delta lights and non-MIS integrators).";
    MisAudit => "mis_audit", PerEvent, 3, "Per NEE sample, |w_nee + w_bsdf − 1| with w_bsdf recomputed as the BSDF-hit side would: R = mean, G = max. Must be 0.";
    LightPmf => "light_pmf", PerEvent, 3, "Mean selection probability of the sampled light.";
    LightId => "light_id", PerSample, 3, "False colour of the light NEE chose at the first vertex (averaged over samples).";
    LightPdfSa => "light_pdf_sa", PerEvent, 3, "Mean solid-angle pdf of the sampled light point (selection excluded).";
    RestirW => "restir_w", PerEvent, 3, "ReSTIR: mean unbiased contribution weight W of the reservoir shaded at the first hit.";
    RestirM => "restir_m", PerEvent, 3, "ReSTIR: mean candidate count M of the reservoir shaded at the first hit.";
    ShadowVisible => "shadow_visible", PerEvent, 3, "Fraction of shadow rays that were unoccluded.";
    ShadowClass => "shadow_class", ClassFractions, 4, "Occluded shadow rays: R = hit the shading point's own triangle (self-intersection), G = hit the light's own triangle (t_max overshoot), B = hit within ε of the light point, A = a real occluder.";
    Albedo => "albedo", FirstSample, 3, "First hit: Lambert/base colour, mirror reflectance, or glass transmittance.";
    Normal => "normal", FirstSample, 3, "First hit: shading normal (world space, facing the camera).";
    Depth => "depth", FirstSample, 3, "First hit: distance from the camera (0 = no hit).";
    Position => "position", FirstSample, 3, "First hit: world position.";
    PrimId => "prim_id", FirstSample, 3, "First hit: primitive index (−1 = no hit).";
    MaterialId => "material_id", FirstSample, 3, "First hit: material index (−1 = no hit).";
    NanInf => "nan_inf", PerSample, 3, "Non-finite samples caught and dropped (count per pixel).";
    Spp => "spp", PerSample, 3, "Finite samples accumulated.";
    Variance => "variance", PerSample, 3, "Per-pixel sample variance of beauty (Welford).";
}

impl Aov {
    /// Whether the AOV comes from the main accumulation (no slot, no shader code).
    pub fn from_main_accumulation(self) -> bool {
        matches!(self, Aov::Beauty | Aov::NanInf | Aov::Spp | Aov::Variance)
    }

    pub fn define(self) -> String {
        format!("AOV_{}", self.name().to_ascii_uppercase())
    }

    pub fn parse(name: &str) -> Option<Aov> {
        Aov::ALL.iter().copied().find(|a| a.name() == name)
    }

    /// `all` or a comma-separated list of names.
    pub fn parse_list(list: &str) -> Result<Vec<Aov>, String> {
        if list.trim() == "all" {
            return Ok(Aov::ALL.to_vec());
        }
        let mut out = Vec::new();
        for name in list.split(',').map(str::trim).filter(|n| !n.is_empty()) {
            let aov = Aov::parse(name).ok_or_else(|| {
                format!(
                    "unknown AOV '{name}'; known: all, {}",
                    Aov::ALL.iter().map(|a| a.name()).collect::<Vec<_>>().join(", ")
                )
            })?;
            if !out.contains(&aov) {
                out.push(aov);
            }
        }
        out.sort();
        Ok(out)
    }
}

/// The slot of every enabled shader-side AOV, in `Aov` order.
pub fn slots(aovs: &[Aov]) -> Vec<(Aov, u32)> {
    let mut enabled: Vec<Aov> = aovs.iter().copied().filter(|a| !a.from_main_accumulation()).collect();
    enabled.sort();
    enabled.dedup();
    enabled.into_iter().enumerate().map(|(i, a)| (a, i as u32)).collect()
}

/// The shader defines of an AOV set: `AOV_<NAME>` = slot and `AOV_COUNT`.
pub fn defines(aovs: &[Aov]) -> Vec<(String, String)> {
    let slots = slots(aovs);
    let mut d: Vec<(String, String)> = slots.iter().map(|(a, s)| (a.define(), s.to_string())).collect();
    if !slots.is_empty() {
        d.push(("AOV_COUNT".into(), slots.len().to_string()));
    }
    d
}

/// One AOV layer of a finished render (RGB or RGBA per pixel).
#[derive(Debug, Clone, PartialEq)]
pub struct AovLayer {
    pub aov: Aov,
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<[f32; 4]>,
}

impl AovLayer {
    pub fn rgb(&self) -> Image {
        Image {
            width: self.width,
            height: self.height,
            pixels: self.pixels.iter().map(|p| [p[0], p[1], p[2]]).collect(),
        }
    }
}

/// Turns one AOV's accumulated vec4s into pixel values.
pub fn normalize(aov: Aov, sums: &[[f32; 4]], finite_samples: &[f32]) -> Vec<[f32; 4]> {
    sums.iter()
        .zip(finite_samples)
        .map(|(s, &n)| match aov.normalization() {
            Normalization::PerSample => {
                if n > 0.0 {
                    [s[0] / n, s[1] / n, s[2] / n, 0.0]
                } else {
                    [0.0; 4]
                }
            }
            Normalization::PerEvent => {
                if s[3] > 0.0 {
                    // mis_audit keeps a running max in G: not divided.
                    let g = if aov == Aov::MisAudit { s[1] } else { s[1] / s[3] };
                    [s[0] / s[3], g, s[2] / s[3], 0.0]
                } else {
                    [0.0; 4]
                }
            }
            Normalization::FirstSample => *s,
            Normalization::ClassFractions => {
                let total = s[0] + s[1] + s[2] + s[3];
                if total > 0.0 {
                    s.map(|c| c / total)
                } else {
                    [0.0; 4]
                }
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_slots_are_dense() {
        assert_eq!(Aov::parse_list("all").unwrap().len(), Aov::ALL.len());
        let l = Aov::parse_list("nee, beauty,bsdf_hit,nee").unwrap();
        assert_eq!(l, vec![Aov::Beauty, Aov::Nee, Aov::BsdfHit]);
        assert!(Aov::parse_list("nee,bogus").unwrap_err().contains("bogus"));
        let s = slots(&l);
        assert_eq!(s, vec![(Aov::Nee, 0), (Aov::BsdfHit, 1)]);
        let d = defines(&l);
        assert!(d.contains(&("AOV_NEE".into(), "0".into())) && d.contains(&("AOV_COUNT".into(), "2".into())));
        assert!(defines(&[Aov::Beauty, Aov::Variance]).is_empty(), "main-accumulation AOVs need no shader code");
        let names: std::collections::HashSet<_> = Aov::ALL.iter().map(|a| a.name()).collect();
        assert_eq!(names.len(), Aov::ALL.len());
    }
}
