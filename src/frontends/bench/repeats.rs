//! `--repeats N`: the whole set of configurations rendered N times, with seeds `seed`,
//! `seed + 1`, …, so that an equal-time comparison comes with its spread. One run's relMSE at
//! equal time is a single draw: the image's own error (a few bright pixels carry much of it)
//! and the machine's timing noise (up to 35 % on the 2-core VM) both move it, and a ratio near a
//! goal from one run decides nothing. Each repeat takes its own equal time (its cheapest
//! configuration's total), so the timing noise is part of the spread, as it is of the
//! measure. The gain of a configuration over the baseline is taken per repeat (the two
//! rendered minutes apart on the same machine) and summarised by its geometric mean with a
//! Student-t 95 % interval on the logarithm (the gains are ratios: their logarithm is the
//! nearer to normal).
use super::analysis::{value_at_equal_time, Point};
use super::config::Config;
use crate::stats::{mean_and_standard_error, student_t_two_sided_quantile};
use serde_json::{json, Value};
use std::fmt::Write as _;

/// One repeat: every configuration's series, in the same order in every repeat.
pub type Repeat = Vec<(Config, Vec<Point>, f64)>;

/// A ratio's geometric mean over the repeats and its two-sided 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gain {
    pub geometric_mean: f64,
    pub low: f64,
    pub high: f64,
}

impl Gain {
    /// From per-repeat ratios (all > 0); `None` if any is not, or there are none.
    pub fn of(ratios: &[f64]) -> Option<Gain> {
        if ratios.is_empty() || !ratios.iter().all(|r| r.is_finite() && *r > 0.0) {
            return None;
        }
        let logs: Vec<f64> = ratios.iter().map(|r| r.ln()).collect();
        let (mean, se) = mean_and_standard_error(&logs);
        let t = if logs.len() > 1 { student_t_two_sided_quantile(0.05, (logs.len() - 1) as f64) } else { 0.0 };
        Some(Gain { geometric_mean: mean.exp(), low: (mean - t * se).exp(), high: (mean + t * se).exp() })
    }

    fn markdown(&self, repeats: usize) -> String {
        if repeats < 2 {
            format!("{:.2}×", self.geometric_mean)
        } else {
            format!("{:.2}× [{:.2}, {:.2}]", self.geometric_mean, self.low, self.high)
        }
    }
}

/// A configuration's measures in one repeat: relMSE at that repeat's equal time (none where its
/// curve does not reach it), and the final relMSE × its seconds.
type Measure = (Option<f64>, f64);

/// Every configuration's measures in one repeat.
fn measures(repeat: &Repeat) -> Vec<Measure> {
    let curves: Vec<Vec<(f64, f64)>> =
        repeat.iter().map(|(_, p, _)| p.iter().map(|p| (p.seconds, p.rel_mse)).collect()).collect();
    let equal_time = curves.iter().filter_map(|c| c.last().map(|p| p.0)).fold(f64::INFINITY, f64::min);
    curves
        .iter()
        .zip(repeat)
        .map(|(curve, (_, points, _))| {
            let last = points.last().expect("a series has points");
            (value_at_equal_time(curve, equal_time), last.rel_mse * last.seconds)
        })
        .collect()
}

/// The repeats' summary: JSON (every repeat's numbers, the means, the gains over `baseline`)
/// and a markdown table.
pub fn summarise(repeats: &[Repeat], first_seed: u32, baseline: &str) -> (Value, String) {
    let per_repeat: Vec<Vec<Measure>> = repeats.iter().map(measures).collect();
    let configs: Vec<Config> = repeats[0].iter().map(|(c, _, _)| *c).collect();
    let base = configs.iter().position(|c| c.label() == baseline);
    let n = repeats.len();
    let mut rows = Vec::new();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "\nOver {n} repeats (seeds {first_seed}–{}; each at its own equal time): relMSE mean ± standard error; gain = {}'s \
         relMSE ÷ the configuration's, per repeat, geometric mean [95 % interval].\n",
        first_seed as usize + n - 1,
        if base.is_some() { format!("`{baseline}`") } else { format!("`{baseline}` (not in this run)") },
    );
    let _ = writeln!(md, "| configuration | relMSE at equal time | gain at equal time | relMSE·s | gain by relMSE·s |");
    let _ = writeln!(md, "|---|---:|---:|---:|---:|");
    for (c, config) in configs.iter().enumerate() {
        let at: Option<Vec<f64>> = per_repeat.iter().map(|r| r[c].0).collect();
        let seconds: Vec<f64> = per_repeat.iter().map(|r| r[c].1).collect();
        // The baseline's measure ÷ this configuration's, per repeat.
        let gain = |of: fn(&Measure) -> Option<f64>| -> Option<Gain> {
            let b = base?;
            let ratios: Option<Vec<f64>> = per_repeat
                .iter()
                .map(|r| match (of(&r[b]), of(&r[c])) {
                    (Some(x), Some(y)) if y > 0.0 => Some(x / y),
                    _ => None,
                })
                .collect();
            Gain::of(&ratios?)
        };
        let gain_at = gain(|m| m.0);
        let gain_seconds = gain(|m| Some(m.1));
        let at_stats = at.as_deref().map(mean_and_standard_error);
        let seconds_stats = mean_and_standard_error(&seconds);
        let fmt_gain = |g: Option<Gain>| g.map_or("—".to_string(), |g| g.markdown(n));
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.3e} ± {:.1e} | {} |",
            config.label(),
            at_stats.map_or("—".to_string(), |(m, se)| format!("{m:.3e} ± {se:.1e}")),
            fmt_gain(gain_at),
            seconds_stats.0,
            seconds_stats.1,
            fmt_gain(gain_seconds),
        );
        let gain_json = |g: Option<Gain>| {
            g.map(|g| json!({ "geometric_mean": g.geometric_mean, "low_95": g.low, "high_95": g.high }))
        };
        rows.push(json!({
            "label": config.label(),
            "rel_mse_at_equal_time": per_repeat.iter().map(|r| r[c].0).collect::<Vec<_>>(),
            "rel_mse_seconds_final": seconds,
            "rel_mse_at_equal_time_mean": at_stats.map(|s| s.0),
            "rel_mse_at_equal_time_se": at_stats.map(|s| s.1),
            "gain_at_equal_time": gain_json(gain_at),
            "gain_rel_mse_seconds": gain_json(gain_seconds),
        }));
    }
    (json!({ "repeats": n, "first_seed": first_seed, "baseline": baseline, "configs": rows }), md)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lights::LightSamplerKind;
    use crate::render::{Integrator, RestirMode, TriangleSampling};
    use crate::sampling::mis::MisHeuristic;
    use crate::sampling::sobol::SamplerKind;

    fn config(light_sampler: LightSamplerKind) -> Config {
        Config {
            integrator: Integrator::Mis,
            light_sampler,
            triangle_sampling: TriangleSampling::Area,
            mis_heuristic: MisHeuristic::Power,
            sampler: SamplerKind::Independent,
            restir: RestirMode::Unbiased,
            light_samples: 1,
        }
    }

    /// A series whose relMSE is `k / seconds`, at seconds 1, 2, 4 × `scale`.
    fn series(k: f64, scale: f64) -> Vec<Point> {
        [1.0, 2.0, 4.0]
            .iter()
            .enumerate()
            .map(|(i, s)| Point {
                spp: 1 << i,
                seconds: s * scale,
                wall_seconds: s * scale,
                rel_mse: k / (s * scale),
                rel_mse_raw: k / (s * scale),
                flip: 0.0,
                ratio: 1.0,
                ratio_se: 0.0,
            })
            .collect()
    }

    #[test]
    fn gains_are_per_repeat_ratios_summarised_by_their_geometric_mean() {
        let power = config(LightSamplerKind::Power);
        let tree = config(LightSamplerKind::Tree);
        // The tree 2×, 4× and 8× better than power per unit time (relMSE = k / t); its run
        // twice as long as power's, so equal time is power's total (4 s).
        let repeats: Vec<Repeat> = [2.0, 4.0, 8.0]
            .iter()
            .map(|g| vec![(power, series(1.0, 1.0), 0.0), (tree, series(1.0 / g, 2.0), 0.0)])
            .collect();
        let (json, md) = summarise(&repeats, 7, &power.label());
        let tree_row = &json["configs"][1];
        let gain = &tree_row["gain_at_equal_time"];
        // Geometric mean of 2, 4, 8 is 4; log s.e. = ln 2 / √3, t(0.975; 2) = 4.303.
        assert!((gain["geometric_mean"].as_f64().unwrap() - 4.0).abs() < 1e-9, "{gain}");
        let half_width = 4.302_653 * std::f64::consts::LN_2 / 3f64.sqrt();
        assert!((gain["low_95"].as_f64().unwrap() - 4.0 * (-half_width).exp()).abs() < 1e-4, "{gain}");
        assert!((gain["high_95"].as_f64().unwrap() - 4.0 * half_width.exp()).abs() < 1e-3, "{gain}");
        // relMSE·s is budget-free here (relMSE ∝ 1/t): the same gains.
        assert!((tree_row["gain_rel_mse_seconds"]["geometric_mean"].as_f64().unwrap() - 4.0).abs() < 1e-9);
        // The baseline against itself: exactly 1, no spread.
        assert_eq!(json["configs"][0]["gain_at_equal_time"]["low_95"].as_f64().unwrap(), 1.0);
        // relMSE at equal time (4 s) of the tree: 1 / (g · 4), mean over g = 2, 4, 8.
        let mean = (1.0 / 8.0 + 1.0 / 16.0 + 1.0 / 32.0) / 3.0;
        assert!((tree_row["rel_mse_at_equal_time_mean"].as_f64().unwrap() - mean).abs() < 1e-12);
        assert!(md.contains("seeds 7–9"), "{md}");
        // A baseline that is not in the run: no gains, said so.
        let (json, md) = summarise(&repeats, 1, "mis · uniform · area · power");
        assert!(json["configs"][1]["gain_at_equal_time"].is_null());
        assert!(md.contains("not in this run"));
    }
}
