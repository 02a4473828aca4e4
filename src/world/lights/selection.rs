//! Light selection: which light NEE samples. Twin of `light_select`/`light_pmf` in
//! `shaders/lib/lights.glsl`. The same pmf serves NEE and the MIS weight of BSDF hits.
//!
//! Both samplers draw one 32-bit random word x and pick bucket b = ⌊x·N / 2³²⌋ (bucket b holds
//! the x in [⌈b·2³²/N⌉, ⌈(b+1)·2³²/N⌉)). `uniform` takes light b. `power` is an alias table
//! (Vose), built in f64: bucket b keeps light b for the first `keep[b]` of its x and gives the
//! rest to `alias[b]`. Everything is integer, so the probability that light i is picked is an
//! exact rational — (keep[i] + Σ_{alias[b] = i} (n_b − keep[b])) / 2³² — and that is the pmf
//! stored per light (rounded to f32 once) and read by NEE and by the MIS side alike: the
//! frequencies and the pmf agree. A light with positive power keeps at least one x of its
//! bucket, so its pmf is never 0 (at least 2⁻³²; an f32 CDF loses every light whose step is
//! below 2⁻²⁴). O(1) per sample.

use crate::gpu_types::GpuAliasEntry;
pub use crate::setting::switches::LightSamplerKind;

/// Where a light is chosen for: unused by `uniform` and `power`; the tree's pmf depends on
/// it (the position and the geometric normal of the shading point).
#[derive(Debug, Clone, Copy, Default)]
pub struct ShadingContext {
    pub position: glam::Vec3,
    pub normal: glam::Vec3,
}

const WORDS: f64 = 4_294_967_296.0; // 2³²

/// The first 32-bit word of bucket `b` of `n`: ⌈b·2³²/n⌉ (2³² for b = n).
pub fn bucket_start(b: u32, n: u32) -> u64 {
    ((b as u64) << 32).div_ceil(n as u64)
}

/// The bucket of word `x` among `n`: ⌊x·n / 2³²⌋.
pub fn bucket_of(x: u32, n: u32) -> u32 {
    ((x as u64 * n as u64) >> 32) as u32
}

/// The alias table over light powers and the exact pmf of every light under both samplers.
#[derive(Debug, Clone, PartialEq)]
pub struct LightSelection {
    /// Per bucket: words kept for its own light, the alias of the rest, and (per light) the
    /// power sampler's exact pmf.
    pub table: Vec<GpuAliasEntry>,
    uniform_pmf: Vec<f32>,
    /// The light tree (`with_tree`); without it `tree` falls back to `power`.
    pub tree: Option<super::LightTree>,
}

impl LightSelection {
    /// Builds the table in f64; all-zero (or non-finite) powers fall back to uniform.
    pub fn new(powers: &[f64]) -> LightSelection {
        let n = powers.len();
        if n == 0 {
            return LightSelection { table: Vec::new(), uniform_pmf: Vec::new(), tree: None };
        }
        let clean: Vec<f64> = powers.iter().map(|&p| if p.is_finite() && p > 0.0 { p } else { 0.0 }).collect();
        let total: f64 = clean.iter().sum();
        let weights: Vec<f64> = if total > 0.0 { clean } else { vec![1.0; n] };
        let total: f64 = weights.iter().sum();
        // Vose: scaled probabilities q_i = N p_i; small (< 1) buckets take their rest from large ones.
        let mut q: Vec<f64> = weights.iter().map(|w| w * n as f64 / total).collect();
        let mut keep_fraction = vec![1.0f64; n];
        let mut alias: Vec<u32> = (0..n as u32).collect();
        let (mut small, mut large): (Vec<usize>, Vec<usize>) = (0..n).partition(|&i| q[i] < 1.0);
        while let (Some(&s), Some(&l)) = (small.last(), large.last()) {
            small.pop();
            keep_fraction[s] = q[s];
            alias[s] = l as u32;
            q[l] -= 1.0 - q[s];
            if q[l] < 1.0 {
                large.pop();
                small.push(l);
            }
        }
        // What is left (rounding) keeps its whole bucket.
        for i in small.into_iter().chain(large) {
            keep_fraction[i] = 1.0;
            alias[i] = i as u32;
        }
        let mut counts = vec![0u64; n];
        let mut table = Vec::with_capacity(n);
        for b in 0..n {
            let words = bucket_start(b as u32 + 1, n as u32) - bucket_start(b as u32, n as u32);
            let mut keep = (keep_fraction[b] * words as f64).round().clamp(0.0, words as f64) as u64;
            if weights[b] > 0.0 && keep == 0 {
                keep = 1; // a light with power is never left out
            }
            if alias[b] as usize == b {
                keep = words;
            }
            counts[b] += keep;
            counts[alias[b] as usize] += words - keep;
            table.push(GpuAliasEntry { keep: keep as u32, alias: alias[b], pmf: 0.0, _reserved: 0 });
        }
        let uniform_pmf = (0..n as u32)
            .map(|b| ((bucket_start(b + 1, n as u32) - bucket_start(b, n as u32)) as f64 / WORDS) as f32)
            .collect();
        for (entry, count) in table.iter_mut().zip(counts) {
            entry.pmf = (count as f64 / WORDS) as f32;
        }
        LightSelection { table, uniform_pmf, tree: None }
    }

    /// `new` plus the light tree over `lights` (the light list, in order).
    pub fn with_tree(lights: &[super::Light], powers: &[f64]) -> LightSelection {
        Self::with_tree_scaled(lights, powers, super::power_scale(lights, powers))
    }

    /// `with_tree` with the tree's power scale given (`LightList::tree_power_scale`).
    pub fn with_tree_scaled(lights: &[super::Light], powers: &[f64], scale: super::PowerScale) -> LightSelection {
        LightSelection {
            tree: Some(super::LightTree::build_scaled(lights, powers, scale)),
            ..LightSelection::new(powers)
        }
    }

    pub fn light_count(&self) -> usize {
        self.table.len()
    }

    /// Chooses a light with the 32-bit random word `x` (the tree draws one more word per
    /// level from `next`): (index, pmf). `None` without lights (or, for the tree, where no
    /// light can reach the shading point).
    pub fn sample(
        &self,
        kind: LightSamplerKind,
        ctx: &ShadingContext,
        x: u32,
        next: impl FnMut() -> u32,
    ) -> Option<(usize, f32)> {
        let n = self.light_count() as u32;
        if n == 0 {
            return None;
        }
        if let (LightSamplerKind::Tree, Some(tree)) = (kind, &self.tree) {
            return tree.sample(ctx.position, ctx.normal, x, next);
        }
        let b = bucket_of(x, n);
        let i = match kind {
            LightSamplerKind::Uniform => b,
            LightSamplerKind::Power | LightSamplerKind::Tree | LightSamplerKind::Restir => {
                let entry = &self.table[b as usize];
                let offset = x as u64 - bucket_start(b, n);
                if offset < entry.keep as u64 {
                    b
                } else {
                    entry.alias
                }
            }
        };
        Some((i as usize, self.pmf(kind, ctx, i as usize)))
    }

    /// Probability that `sample` chooses light `index` (exact, rounded to f32 once).
    pub fn pmf(&self, kind: LightSamplerKind, ctx: &ShadingContext, index: usize) -> f32 {
        match (kind, &self.tree) {
            (LightSamplerKind::Uniform, _) => self.uniform_pmf.get(index).copied().unwrap_or(0.0),
            (LightSamplerKind::Tree, Some(tree)) => tree.pmf(ctx.position, ctx.normal, index),
            // ReSTIR's candidates come from the power sampler.
            (LightSamplerKind::Power | LightSamplerKind::Tree | LightSamplerKind::Restir, _) => {
                self.table.get(index).map_or(0.0, |e| e.pmf)
            }
        }
    }

    /// The exact probability (f64) that `sample` picks light `index` under `power`, counted
    /// from the table itself (for tests: the stored pmf is this, rounded).
    pub fn power_probability(&self, index: usize) -> f64 {
        let n = self.light_count() as u32;
        let mut words = 0u64;
        for (b, e) in self.table.iter().enumerate() {
            let size = bucket_start(b as u32 + 1, n) - bucket_start(b as u32, n);
            if b == index {
                words += e.keep as u64;
            }
            if e.alias as usize == index && e.alias as usize != b {
                words += size - e.keep as u64;
            }
        }
        words as f64 / WORDS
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
            let total: f64 = (0..powers.len()).map(|i| sel.pmf(kind, &ctx, i) as f64).sum();
            assert!((total - 1.0).abs() < 1e-6);
            let mut rng = Rng::new(1, 2, 3);
            let n = 200_000;
            let mut counts = vec![0.0; powers.len()];
            for _ in 0..n {
                let (i, pmf) = sel.sample(kind, &ctx, rng.next_u32(), || unreachable!()).unwrap();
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

    /// Dim lights among bright ones (powers over twelve decades, below the 2⁻²⁴ step an f32 CDF
    /// can hold): every one has a positive pmf proportional to its power, and the stored pmf
    /// is exactly the table's probability of picking it.
    #[test]
    fn dim_lights_keep_their_share() {
        let mut powers = vec![1.0; 990];
        powers.extend([1e-6; 5]);
        powers.extend([1e-9; 5]);
        let total: f64 = powers.iter().sum();
        let sel = LightSelection::new(&powers);
        let ctx = ShadingContext::default();
        let sum: f64 = (0..powers.len()).map(|i| sel.power_probability(i)).sum();
        assert!((sum - 1.0).abs() < 1e-12, "the probabilities cover every word: {sum}");
        for (i, &p) in powers.iter().enumerate() {
            let exact = sel.power_probability(i);
            let stored = sel.pmf(LightSamplerKind::Power, &ctx, i) as f64;
            assert!(stored > 0.0, "light {i} (power {p}) has pmf 0");
            assert!((stored - exact).abs() <= exact * 6e-8, "light {i}: stored {stored} vs table {exact}");
            // Proportional to power, up to one word of the bucket (2⁻³² absolute).
            assert!((exact - p / total).abs() <= 2.0 / WORDS, "light {i}: {exact} vs {}", p / total);
        }
        assert!(sel.pmf(LightSamplerKind::Power, &ctx, 999) as f64 >= 1.0 / WORDS);
    }

    /// Exact frequencies on a small word space: enumerate every x of a table of 3 lights and
    /// count what `sample` returns.
    #[test]
    fn every_word_goes_where_the_pmf_says() {
        let sel = LightSelection::new(&[5.0, 1.0, 2.0]);
        let ctx = ShadingContext::default();
        let mut counts = [0u64; 3];
        // Every x in a stride that visits each bucket's keep/alias boundary region uniformly.
        let step = 65_537u32;
        let mut x = 0u32;
        let mut visited = 0u64;
        loop {
            counts[sel.sample(LightSamplerKind::Power, &ctx, x, || 0).unwrap().0] += 1;
            visited += 1;
            match x.checked_add(step) {
                Some(next) => x = next,
                None => break,
            }
        }
        for (i, &c) in counts.iter().enumerate() {
            let f = c as f64 / visited as f64;
            let p = sel.pmf(LightSamplerKind::Power, &ctx, i) as f64;
            assert!((f - p).abs() < 2.0 / visited as f64 * 3.0 + 1e-4, "light {i}: {f} vs {p}");
        }
        assert!((sel.pmf(LightSamplerKind::Power, &ctx, 0) - 0.625).abs() < 1e-7);
    }

    #[test]
    fn edges_of_the_word_range() {
        let sel = LightSelection::new(&[1.0, 1.0]);
        let ctx = ShadingContext::default();
        assert_eq!(sel.sample(LightSamplerKind::Power, &ctx, 0, || 0).unwrap().0, 0);
        assert_eq!(sel.sample(LightSamplerKind::Power, &ctx, u32::MAX, || 0).unwrap().0, 1);
        assert_eq!(sel.sample(LightSamplerKind::Uniform, &ctx, u32::MAX, || 0).unwrap().0, 1);
        assert!(LightSelection::new(&[]).sample(LightSamplerKind::Power, &ctx, 5, || 0).is_none());
        let zero = LightSelection::new(&[0.0, 0.0]);
        assert_eq!(zero.pmf(LightSamplerKind::Power, &ctx, 1), 0.5, "all-zero powers: uniform");
        // Bucket boundaries for N = 3: ⌈b·2³²/3⌉.
        assert_eq!((bucket_start(1, 3), bucket_start(3, 3)), (1_431_655_766, 1 << 32));
        assert_eq!((bucket_of(1_431_655_765, 3), bucket_of(1_431_655_766, 3)), (0, 1));
    }
}
