//! A render's estimate of its own error, and when a progressive render stops: at its sample
//! count, or earlier at a target error (that estimate) or a time limit (`neelab render
//! --target-error E --time-limit S`; docs/next-event-estimation.md, "Samplers").
use super::{RenderError, Renderer};
use std::time::Duration;

/// A render's estimate of its own error (`Renderer::error_estimate`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ErrorEstimate {
    /// Estimated relMSE (mean over pixels and channels).
    pub rel_mse: f64,
    /// Pixels that had samples in both halves (the estimate's support).
    pub pixels: u64,
}

impl ErrorEstimate {
    /// From each pixel's (mean of all samples, n) and (mean of half 0, n0); `None` where no
    /// pixel has samples in both halves.
    pub fn from_halves(pixels: impl Iterator<Item = ([f32; 4], [f32; 4])>) -> Option<ErrorEstimate> {
        let (mut sum, mut count) = (0.0f64, 0u64);
        for (all, h0) in pixels {
            let (n, n0) = (all[3] as f64, h0[3] as f64);
            let n1 = n - n0;
            if !(n0 >= 1.0 && n1 >= 1.0) {
                continue;
            }
            for c in 0..3 {
                let (m, m0) = (all[c] as f64, h0[c] as f64);
                let m1 = (n * m - n0 * m0) / n1;
                let variance = (m0 - m1) * (m0 - m1) * n0 * n1 / (n * n);
                sum += variance / (m * m + 0.01);
            }
            count += 1;
        }
        (count > 0).then(|| ErrorEstimate { rel_mse: sum / (3 * count) as f64, pixels: count })
    }
}

/// What may end a render before its sample count.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StopRule {
    /// Stop once the estimated relMSE is at most this (needs `error_estimate`).
    pub target_error: Option<f64>,
    /// Stop once the sample passes have taken this long (device time as the renderer counts it).
    pub time_limit: Option<Duration>,
}

/// What ended a render.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// Every sample per pixel the settings ask for was taken.
    SampleCount,
    /// The estimated relMSE reached the target.
    TargetError,
    /// The time limit was reached.
    TimeLimit,
}

impl StopReason {
    pub fn describe(self) -> &'static str {
        match self {
            StopReason::SampleCount => "the sample count",
            StopReason::TargetError => "the target error",
            StopReason::TimeLimit => "the time limit",
        }
    }
}

/// The estimate is first consulted at this many samples per pixel (and at twice ReSTIR's chain
/// length: each half must hold a whole chain), then whenever the count has grown by a quarter:
/// each consultation reads the accumulation back, and an estimate from very few samples
/// per pixel is itself too noisy to stop on.
pub const MIN_SPP_FOR_TARGET: u32 = 8;

/// Renders passes until `renderer` is complete or `rule` stops it earlier; `progress` sees the
/// samples per pixel after each pass and the latest estimate.
pub fn render_until(
    renderer: &mut Renderer,
    rule: &StopRule,
    mut progress: impl FnMut(u32, Option<ErrorEstimate>),
) -> Result<(StopReason, Option<ErrorEstimate>), RenderError> {
    let block = if renderer.settings().uses_restir() { renderer.settings().restir.chain } else { 1 };
    let first_check = MIN_SPP_FOR_TARGET.max(2 * block);
    let mut next_check = first_check;
    let mut estimate = None;
    while !renderer.is_complete() {
        renderer.render_pass()?;
        let totals = renderer.totals();
        if rule.target_error.is_some() && totals.spp >= next_check {
            estimate = renderer.error_estimate()?;
            next_check = (totals.spp + totals.spp.div_ceil(4)).max(totals.spp + 1);
        }
        progress(totals.spp, estimate);
        if let (Some(target), Some(e)) = (rule.target_error, estimate) {
            if e.rel_mse <= target && totals.spp >= first_check {
                return Ok((StopReason::TargetError, estimate));
            }
        }
        if rule.time_limit.is_some_and(|limit| totals.render_time >= limit) {
            return Ok((StopReason::TimeLimit, renderer.error_estimate()?));
        }
    }
    Ok((StopReason::SampleCount, renderer.error_estimate()?))
}
