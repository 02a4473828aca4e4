//! Light selection: which light NEE samples. Twin of `light_select`/`light_pmf` in
//! `shaders/lib/lights.glsl`. The same pmf function serves NEE and the MIS weight of BSDF hits.
//!
//! `power` uses inverse-CDF sampling by binary search rather than an alias table: the pmf is
//! *defined* as the difference of adjacent f32 CDF entries, so the sampled frequencies and
//! `pmf()` agree to the last bit (an alias table's pmf is a sum over two table slots and is
//! harder to evaluate exactly), and O(log N) is negligible next to a shadow ray.

use crate::sampling::warp::{build_cdf, sample_discrete_cdf};

/// `--light-sampler`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LightSamplerKind {
    /// One light of N uniformly: pmf 1/N.
    Uniform,
    /// Proportional to the lights' power estimates.
    Power,
}

impl LightSamplerKind {
    pub fn gpu_value(self) -> u32 {
        match self {
            LightSamplerKind::Uniform => 0,
            LightSamplerKind::Power => 1,
        }
    }
}

/// Where a light is chosen for: unused by `uniform` and `power`, there for samplers that
/// depend on the shading point (a light tree, ReSTIR).
#[derive(Debug, Clone, Copy, Default)]
pub struct ShadingContext {
    pub position: glam::Vec3,
    pub normal: glam::Vec3,
}

/// The CDF over light powers (N + 1 entries, first 0, last exactly 1).
#[derive(Debug, Clone, PartialEq)]
pub struct LightSelection {
    pub power_cdf: Vec<f32>,
}

impl LightSelection {
    /// Builds the CDF in f64; all-zero powers fall back to uniform.
    pub fn new(powers: &[f64]) -> LightSelection {
        LightSelection { power_cdf: build_cdf(powers) }
    }

    pub fn light_count(&self) -> usize {
        self.power_cdf.len() - 1
    }

    /// Chooses a light with `u` ∈ [0, 1): (index, pmf). `None` without lights.
    pub fn sample(&self, kind: LightSamplerKind, _ctx: &ShadingContext, u: f32) -> Option<(usize, f32)> {
        let n = self.light_count();
        if n == 0 {
            return None;
        }
        let i = match kind {
            LightSamplerKind::Uniform => ((u * n as f32) as usize).min(n - 1),
            LightSamplerKind::Power => sample_discrete_cdf(&self.power_cdf, u).0,
        };
        Some((i, self.pmf(kind, _ctx, i)))
    }

    /// Probability that `sample` chooses light `index`.
    pub fn pmf(&self, kind: LightSamplerKind, _ctx: &ShadingContext, index: usize) -> f32 {
        let n = self.light_count();
        if index >= n {
            return 0.0;
        }
        match kind {
            LightSamplerKind::Uniform => 1.0 / n as f32,
            LightSamplerKind::Power => self.power_cdf[index + 1] - self.power_cdf[index],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::chi2_from_bins;
    use crate::sampling::rng::Rng;

    #[test]
    fn sampled_frequencies_match_the_pmf() {
        let powers = [1.0, 0.0, 10.0, 0.5, 3.0, 1e-3, 7.0];
        let sel = LightSelection::new(&powers);
        let ctx = ShadingContext::default();
        for kind in [LightSamplerKind::Uniform, LightSamplerKind::Power] {
            let total: f32 = (0..powers.len()).map(|i| sel.pmf(kind, &ctx, i)).sum();
            assert!((total - 1.0).abs() < 1e-6);
            let mut rng = Rng::new(1, 2, 3);
            let n = 200_000;
            let mut counts = vec![0.0; powers.len()];
            for _ in 0..n {
                let (i, pmf) = sel.sample(kind, &ctx, rng.next_f32()).unwrap();
                assert_eq!(pmf, sel.pmf(kind, &ctx, i), "returned pmf == pmf()");
                assert!(pmf > 0.0, "a zero-power light was chosen");
                counts[i] += 1.0;
            }
            let expected: Vec<f64> = (0..powers.len()).map(|i| n as f64 * sel.pmf(kind, &ctx, i) as f64).collect();
            chi2_from_bins(&counts, &expected, 0).assert_passes("light selection");
        }
        let p = |i| sel.pmf(LightSamplerKind::Power, &ctx, i) as f64;
        assert!((p(2) - 10.0 / 21.501).abs() < 1e-6 && p(1) == 0.0);
    }

    #[test]
    fn edges_of_the_unit_interval() {
        let sel = LightSelection::new(&[1.0, 1.0]);
        let ctx = ShadingContext::default();
        assert_eq!(sel.sample(LightSamplerKind::Power, &ctx, 0.0).unwrap().0, 0);
        assert_eq!(sel.sample(LightSamplerKind::Power, &ctx, 0.999_999_9).unwrap().0, 1);
        assert_eq!(sel.sample(LightSamplerKind::Uniform, &ctx, 0.999_999_9).unwrap().0, 1);
        assert!(LightSelection::new(&[]).sample(LightSamplerKind::Power, &ctx, 0.5).is_none());
        let zero = LightSelection::new(&[0.0, 0.0]);
        assert_eq!(zero.pmf(LightSamplerKind::Power, &ctx, 1), 0.5, "all-zero powers: uniform");
    }
}
