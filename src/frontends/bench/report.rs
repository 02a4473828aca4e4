//! The report's per-scene analysis (tables, verdicts, the winner's sentence) and the
//! suite-wide sampler verdict, from the measured series.
use super::analysis::{fit_slope, tail_slope, time_to, value_at_equal_time, verdict, Point, TimeTo, Verdict};
use super::config::Config;
use crate::lights::LightSamplerKind;
use crate::render::{Integrator, RenderSettings};
use crate::sampling::sobol::SamplerKind;
use serde_json::{json, Value};
use std::fmt::Write as _;

pub fn fmt_time(t: &TimeTo) -> String {
    match t {
        TimeTo::Measured(s) => format!("{s:.3} s"),
        TimeTo::Extrapolated(s) => format!("≈ {s:.3e} s (extrapolated)"),
        TimeTo::Never => "never (biased or not converging)".into(),
    }
}

/// What one scene's series show.
pub struct SceneResult {
    pub name: String,
    pub json: Value,
    pub markdown: String,
    /// The configurations that converge, best first by relMSE at equal time (with it).
    pub ranking: Vec<(Config, f64)>,
}

pub fn analyse(name: &str, runs: &[(Config, Vec<Point>, f64)]) -> SceneResult {
    let curves: Vec<Vec<(f64, f64)>> =
        runs.iter().map(|(_, p, _)| p.iter().map(|p| (p.seconds, p.rel_mse)).collect()).collect();
    // Equal time: the shortest total time of any configuration, so every curve covers it.
    let equal_time = curves.iter().filter_map(|c| c.last().map(|p| p.0)).fold(f64::INFINITY, f64::min);
    let bsdf_at = runs
        .iter()
        .zip(&curves)
        .find(|(r, _)| r.0.integrator == Integrator::Bsdf && r.0.sampler == SamplerKind::Independent)
        .and_then(|(_, c)| value_at_equal_time(c, equal_time));
    let mut rows = Vec::new();
    let mut json_runs = Vec::new();
    let mut outcomes: Vec<(Config, Option<f64>, Verdict)> = Vec::new();
    for ((config, points, rays), curve) in runs.iter().zip(&curves) {
        // The slope over snapshots from 4 spp on (the first ones are dominated by setup noise).
        let fit: Vec<(f64, f64)> = points.iter().filter(|p| p.spp >= 4).map(|p| (p.seconds, p.rel_mse)).collect();
        let slope = fit_slope(if fit.len() >= 2 { &fit } else { curve });
        let last = points.last().expect("a series has points");
        let verdict = verdict(last, tail_slope(curve));
        let biased = verdict != Verdict::Converging;
        let at_equal = value_at_equal_time(curve, equal_time);
        let efficiency = match (at_equal, bsdf_at) {
            (Some(e), Some(b)) if e > 0.0 => Some(b / e),
            _ => None,
        };
        outcomes.push((*config, at_equal, verdict));
        let t2 = time_to(curve, 1e-2, slope, biased);
        let t3 = time_to(curve, 1e-3, slope, biased);
        rows.push((
            config.label(),
            at_equal,
            efficiency,
            t2,
            t3,
            slope,
            verdict,
            last.rel_mse,
            last.rel_mse * last.seconds,
            last.ratio,
            last.ratio_se,
            *rays,
        ));
        json_runs.push(json!({
            "config": {
                "integrator": config.integrator.name(),
                "light_sampler": crate::cli::keys::value_name(config.light_sampler),
                "restir_mode": (config.light_sampler == LightSamplerKind::Restir).then(|| crate::cli::keys::value_name(config.restir)),
                "triangle_sampling": crate::cli::keys::value_name(config.triangle_sampling),
                "mis_heuristic": crate::cli::keys::value_name(config.mis_heuristic),
                "sampler": crate::cli::keys::value_name(config.sampler),
                "light_samples": config.light_samples,
                "label": config.label(),
            },
            "series": points,
            "analysis": {
                "slope": slope,
                "verdict": verdict,
                "biased": verdict == Verdict::Biased,
                "floor": if verdict == Verdict::Biased { Some(last.rel_mse) } else { None },
                "rel_mse_at_equal_time": at_equal,
                "rel_mse_seconds_final": last.rel_mse * last.seconds,
                "efficiency_vs_bsdf": efficiency,
                "time_to_1e-2": t2,
                "time_to_1e-3": t3,
                "rays_per_second": rays,
            },
        }));
    }
    let mut md = String::new();
    let _ = writeln!(md, "### {name}\n\n![{name}]({name}.png)\n");
    let _ = writeln!(
        md,
        "| configuration | relMSE at {equal_time:.3} s | efficiency vs bsdf | to 1e-2 | to 1e-3 | slope | final relMSE | relMSE·s | mean / ref |"
    );
    let _ = writeln!(md, "|---|---:|---:|---|---|---:|---:|---:|---:|");
    for (label, at, eff, t2, t3, slope, verdict, last, rel_mse_seconds, ratio, se, _) in &rows {
        let _ = writeln!(
            md,
            "| {label}{} | {} | {} | {} | {} | {} | {last:.2e} | {rel_mse_seconds:.3e} | {ratio:.4} ± {se:.4} |",
            match verdict {
                Verdict::Biased => " **(biased)**",
                Verdict::HeavyTailed => " *(heavy tails: not converged)*",
                Verdict::TooShort => " *(too few samples to judge)*",
                Verdict::Converging => "",
            },
            at.map_or("—".into(), |e| format!("{e:.3e}")),
            eff.map_or("—".into(), |e| format!("{e:.2}×")),
            fmt_time(t2),
            fmt_time(t3),
            slope.map_or("—".into(), |k| format!("{k:.2}")),
        );
    }
    let mut ranked: Vec<_> = rows.iter().filter(|r| r.6 == Verdict::Converging && r.1.is_some()).collect();
    ranked.sort_by(|a, b| a.1.unwrap().total_cmp(&b.1.unwrap()));
    let sentence = match (ranked.first(), ranked.get(1)) {
        (Some(w), second) => {
            let vs_bsdf = match w.2 {
                _ if w.0 == "bsdf" => "the lowest".to_string(),
                Some(e) => format!("{e:.1}× lower than bsdf's"),
                None => String::new(),
            };
            let vs_second = second.map_or(String::new(), |s| {
                format!(" and {:.2}× lower than the runner-up's ({})", s.1.unwrap() / w.1.unwrap(), s.0)
            });
            format!(
                "On {name}, **{}** wins: at equal time ({equal_time:.3} s) its relMSE is {vs_bsdf}{vs_second}.",
                w.0
            )
        }
        _ => format!("On {name}, no configuration has converged at this sample count."),
    };
    let biased: Vec<String> =
        rows.iter().filter(|r| r.6 == Verdict::Biased).map(|r| format!("{} (stalls near {:.2e})", r.0, r.7)).collect();
    let heavy: Vec<String> = rows.iter().filter(|r| r.6 == Verdict::HeavyTailed).map(|r| r.0.clone()).collect();
    let _ = writeln!(md, "\n{sentence}");
    if !biased.is_empty() {
        let _ = writeln!(
            md,
            " Biased — or so heavy-tailed that the samples carrying the mean have not been drawn yet, which looks \
             the same at a finite sample count: {}.",
            biased.join(", ")
        );
    }
    if !heavy.is_empty() {
        let _ =
            writeln!(md, " Not converged (relMSE still rising as rare large samples arrive): {}.", heavy.join(", "));
    }
    // NEE splitting against the same estimator without it, both as efficiency against bsdf.
    for split in rows.iter().filter(|r| r.0.contains(" · N=")) {
        let (estimator, rest) = split.0.split_once(" · N=").unwrap_or((&split.0, ""));
        let sampler = rest.split_once(' ').map_or("", |(_, s)| s);
        let single = if sampler.is_empty() { estimator.to_string() } else { format!("{estimator} {sampler}") };
        if let (Some(one), Some(e_split)) = (rows.iter().find(|r| r.0 == single), split.2) {
            let _ = writeln!(
                md,
                " NEE splitting: **{}** is {e_split:.2}× bsdf's efficiency, {} without splitting ({}): {}.",
                split.0,
                one.2.map_or("—".into(), |e| format!("{e:.2}×")),
                one.0,
                one.2.map_or("no ratio".into(), |e| format!("{:.2}× from splitting", e_split / e)),
            );
        }
    }
    let short: Vec<String> = rows.iter().filter(|r| r.6 == Verdict::TooShort).map(|r| r.0.clone()).collect();
    if !short.is_empty() {
        let _ = writeln!(
            md,
            " Too few samples to judge (under {} spp, falling slower than 1/t; a larger budget tells): {}.",
            super::analysis::MIN_SPP_FOR_A_FLOOR,
            short.join(", ")
        );
    }
    // Sobol against independent sampling, configuration by configuration, at equal time
    // (only where both converge: a biased or heavy-tailed curve says nothing about QMC).
    let mut gains = Vec::new();
    for (sobol, at_sobol, verdict) in outcomes.iter().filter(|o| o.0.sampler == SamplerKind::Sobol) {
        let independent = Config { sampler: SamplerKind::Independent, ..*sobol };
        let Some((_, at_independent, verdict_independent)) = outcomes.iter().find(|o| o.0 == independent) else {
            continue;
        };
        if let (Some(a), Some(b), Verdict::Converging, Verdict::Converging) =
            (at_independent, at_sobol, verdict, verdict_independent)
        {
            if *b > 0.0 {
                gains.push(json!({ "config": independent.label(), "gain": a / b }));
            }
        }
    }
    if !gains.is_empty() {
        let list: Vec<String> = gains
            .iter()
            .map(|g| format!("{} {:.2}×", g["config"].as_str().unwrap_or(""), g["gain"].as_f64().unwrap_or(0.0)))
            .collect();
        let _ = writeln!(
            md,
            " Sobol against independent sampling, relMSE ratio at equal time (> 1: Sobol better): {}.",
            list.join(", ")
        );
    }
    let mut ranking: Vec<(Config, f64)> = outcomes
        .iter()
        .filter_map(|(c, at, v)| match (at, v) {
            (Some(a), Verdict::Converging) => Some((*c, *a)),
            _ => None,
        })
        .collect();
    ranking.sort_by(|a, b| a.1.total_cmp(&b.1));
    SceneResult {
        name: name.to_string(),
        json: json!({ "equal_time_seconds": equal_time, "winner": sentence, "runs": json_runs, "sobol_gains": gains }),
        markdown: md,
        ranking,
    }
}

/// Which sampler wins at equal time across the suite: the geometric mean over every scene ×
/// configuration where both samplers converge of relMSE(independent) / relMSE(Sobol), with
/// its range, and whether the default (`RenderSettings::default().sampler`) is the winner.
pub fn sampler_verdict(scenes: &serde_json::Map<String, Value>) -> Value {
    let gains: Vec<f64> = scenes
        .values()
        .flat_map(|s| s["sobol_gains"].as_array().cloned().unwrap_or_default())
        .filter_map(|g| g["gain"].as_f64())
        .filter(|g| g.is_finite() && *g > 0.0)
        .collect();
    if gains.is_empty() {
        return json!({ "pairs": 0 });
    }
    let geometric_mean = (gains.iter().map(|g| g.ln()).sum::<f64>() / gains.len() as f64).exp();
    let (low, high) = gains.iter().fold((f64::INFINITY, 0.0f64), |(l, h), g| (l.min(*g), h.max(*g)));
    let winner = if geometric_mean > 1.0 { SamplerKind::Sobol } else { SamplerKind::Independent };
    let default = RenderSettings::default().sampler;
    let name = crate::cli::keys::value_name;
    let sentence = format!(
        "Sobol against independent sampling at equal time, over {} scene × configuration pairs: relMSE {:.2}× lower \
         (geometric mean; from {low:.2}× to {high:.2}×). Winner: **{}**; the default (`--sampler {}`) {}.",
        gains.len(),
        geometric_mean,
        name(winner),
        name(default),
        if winner == default { "is the winner" } else { "is NOT the winner" },
    );
    json!({
        "pairs": gains.len(),
        "geometric_mean_gain": geometric_mean,
        "min_gain": low,
        "max_gain": high,
        "winner": name(winner),
        "default": name(default),
        "sentence": sentence,
    })
}
