//! Multiple importance sampling weights. Twin of `shaders/lib/mis.glsl`. The integrator calls
//! these only from its NEE branch and its emitter-hit branch.
pub use crate::setting::switches::MisHeuristic;

impl MisHeuristic {
    /// The weight of the strategy with density `pdf_this` against the other's `pdf_other`
    /// (both per steradian, including light-selection probability). Guarded: an infinite
    /// `pdf_this` (a delta-like density) gets weight 1, an infinite `pdf_other` weight 0, two
    /// zeros weight 0 — never NaN.
    pub fn weight(self, pdf_this: f32, pdf_other: f32) -> f32 {
        if pdf_this.is_infinite() {
            return 1.0;
        }
        if pdf_other.is_infinite() || !(pdf_this > 0.0) {
            return 0.0;
        }
        let (a, b) = match self {
            MisHeuristic::Power => (pdf_this * pdf_this, pdf_other * pdf_other),
            MisHeuristic::Balance => (pdf_this, pdf_other.max(0.0)),
        };
        let w = a / (a + b);
        if w.is_finite() {
            w
        } else {
            1.0
        }
    }

    /// NEE splitting's weights (`light_samples`, docs/next-event-estimation.md, "NEE
    /// splitting"): Veach's multi-sample model with `light_samples` light samples and one BSDF
    /// sample, (light side, BSDF side) for a direction of light density `pdf_light` and BSDF
    /// density `pdf_bsdf`. The light strategy's density counts `light_samples` times on both
    /// sides; each light sample's contribution is divided by `light_samples`. Twin of the
    /// integrator's `mis_weight(n·p_L, p_B)` and `previous_vertex_light_pmf`.
    pub fn split_weights(self, light_samples: u32, pdf_light: f32, pdf_bsdf: f32) -> (f32, f32) {
        let n_pdf_light = light_samples as f32 * pdf_light;
        (self.weight(n_pdf_light, pdf_bsdf), self.weight(pdf_bsdf, n_pdf_light))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_of_both_strategies_sum_to_one() {
        for h in [MisHeuristic::Power, MisHeuristic::Balance] {
            for (a, b) in [(1.0f32, 1.0f32), (0.1, 30.0), (1e-20, 1e20), (1e30, 1e-30), (5.0, 0.0)] {
                let s = h.weight(a, b) + h.weight(b, a);
                assert!((s - 1.0).abs() < 1e-6, "{h:?} {a} {b}: {s}");
            }
            assert_eq!(h.weight(f32::INFINITY, 3.0), 1.0);
            assert_eq!(h.weight(3.0, f32::INFINITY), 0.0);
            assert_eq!(h.weight(0.0, 0.0), 0.0);
        }
        assert!((MisHeuristic::Power.weight(1.0, 2.0) - 0.2).abs() < 1e-7);
        assert!((MisHeuristic::Balance.weight(1.0, 3.0) - 0.25).abs() < 1e-7);
    }

    /// The multi-sample estimator of ∫₀¹ x² dx = 1/3 with N samples of p_L(x) = 2x (x = √u)
    /// and one of p_B = 1, weighted by `split_weights`: unbiased for N = 1, 2, 4 under both
    /// heuristics (within 4 standard errors of its own sample variance), and a BSDF side that
    /// forgets N (the bug the emitter-hit side could have) is detectably biased.
    #[test]
    fn split_weights_keep_the_multi_sample_estimator_unbiased() {
        use crate::sampling::rng::Rng;
        let f = |x: f64| x * x;
        let estimate = |h: MisHeuristic, n: u32, forget_n_on_the_bsdf_side: bool| {
            let trials = 200_000u32;
            let (mut sum, mut sum2) = (0.0f64, 0.0f64);
            for t in 0..trials {
                let mut rng = Rng::new(t, n, 7);
                let mut value = 0.0f64;
                for _ in 0..n {
                    let x = rng.next_f32().sqrt().max(f32::MIN_POSITIVE);
                    let (p_l, p_b) = (2.0 * x, 1.0);
                    let (w_l, _) = h.split_weights(n, p_l, p_b);
                    value += w_l as f64 * f(x as f64) / p_l as f64 / n as f64;
                }
                let y = rng.next_f32();
                let (p_l, p_b) = (2.0 * y, 1.0);
                let w_b = if forget_n_on_the_bsdf_side { h.weight(p_b, p_l) } else { h.split_weights(n, p_l, p_b).1 };
                value += w_b as f64 * f(y as f64) / p_b as f64;
                sum += value;
                sum2 += value * value;
            }
            let mean = sum / trials as f64;
            let standard_error = ((sum2 / trials as f64 - mean * mean) / trials as f64).sqrt();
            (mean - 1.0 / 3.0) / standard_error
        };
        for h in [MisHeuristic::Power, MisHeuristic::Balance] {
            for n in [1, 2, 4] {
                let z = estimate(h, n, false);
                assert!(z.abs() < 4.0, "{h:?} N={n}: z = {z:.2}");
            }
            let z = estimate(h, 4, true);
            assert!(z.abs() > 10.0, "{h:?}: a BSDF side without N went unnoticed (z = {z:.2})");
        }
    }
}
