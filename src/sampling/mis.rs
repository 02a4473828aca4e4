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
}
