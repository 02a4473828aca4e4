//! The numbers of the bench report, from a convergence series (relMSE against seconds): the
//! fitted slope, interpolation at equal time, time to reach an error, the bias flag. Pure
//! functions, unit-tested on synthetic data.

/// One snapshot of a progressive render.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Point {
    pub spp: u32,
    /// Device time of the passes so far (timestamps; wall clock where there are none).
    pub seconds: f64,
    pub wall_seconds: f64,
    /// relMSE against the reference, less the reference's own expected share (see
    /// `reference_noise`); what the analysis uses.
    pub rel_mse: f64,
    /// relMSE as measured against the (noisy) reference.
    pub rel_mse_raw: f64,
    pub flip: f64,
    /// Mean of the image over the reference's, and its standard error.
    pub ratio: f64,
    pub ratio_se: f64,
}

/// The relMSE a perfect image would show against a noisy reference: the mean over pixels and
/// channels of var(ref)/(ref² + 0.01), with var the variance of the reference's mean. The
/// candidate and the reference are independent, so their errors add: subtracting this from a
/// measured relMSE removes the reference's floor (a 1024-spp reference would otherwise flatten
/// every curve near 1/1024 of the 1-spp error).
pub fn reference_noise(reference: &crate::output::Image, reference_error: &crate::output::Image) -> f64 {
    let mut sum = 0.0;
    for (r, e) in reference.pixels.iter().zip(&reference_error.pixels) {
        for c in 0..3 {
            sum += e[c].max(0.0) as f64 / ((r[c] as f64).powi(2) + 0.01);
        }
    }
    sum / (3 * reference.pixels.len()).max(1) as f64
}

/// Least-squares slope of log10(y) against log10(x) over the points with positive x and y
/// (None with fewer than two distinct x).
pub fn fit_slope(points: &[(f64, f64)]) -> Option<f64> {
    let logs: Vec<(f64, f64)> =
        points.iter().filter(|(x, y)| *x > 0.0 && *y > 0.0).map(|(x, y)| (x.log10(), y.log10())).collect();
    let n = logs.len() as f64;
    if logs.len() < 2 {
        return None;
    }
    let (mx, my) = (logs.iter().map(|p| p.0).sum::<f64>() / n, logs.iter().map(|p| p.1).sum::<f64>() / n);
    let sxx: f64 = logs.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = logs.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// relMSE at time `x` for the equal-time comparison: interpolated (`interpolate_log`), or —
/// where `x` comes before the curve's first snapshot, which happens when one configuration
/// finishes before another has taken its first sample (a tiny scene on a busy machine) —
/// the first snapshot's value carried back along slope −1, the rate of an unbiased estimator.
pub fn value_at_equal_time(points: &[(f64, f64)], x: f64) -> Option<f64> {
    match points.first() {
        Some(&(x0, y0)) if x < x0 && x > 0.0 && y0 > 0.0 => Some(y0 * x0 / x),
        _ => interpolate_log(points, x),
    }
}

/// y at x, linear in log-log between the two points around it (points sorted by x); None
/// outside their range.
pub fn interpolate_log(points: &[(f64, f64)], x: f64) -> Option<f64> {
    for w in points.windows(2) {
        let ((x0, y0), (x1, y1)) = (w[0], w[1]);
        if x0 <= x && x <= x1 && x0 > 0.0 && y0 > 0.0 && y1 > 0.0 {
            if x1 == x0 {
                return Some(y0);
            }
            let t = (x.ln() - x0.ln()) / (x1.ln() - x0.ln());
            return Some((y0.ln() + t * (y1.ln() - y0.ln())).exp());
        }
    }
    points.iter().find(|p| p.0 == x).map(|p| p.1)
}

/// How long an estimator takes to reach an error.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "kind", content = "seconds", rename_all = "snake_case")]
pub enum TimeTo {
    /// Reached within the series (log-log interpolation between the snapshots around it).
    Measured(f64),
    /// Not reached yet; extrapolated along the fitted slope from the last snapshot.
    Extrapolated(f64),
    /// A biased estimator that stalls above it.
    Never,
}

/// Seconds to reach `target` relMSE (points sorted by time).
pub fn time_to(points: &[(f64, f64)], target: f64, slope: Option<f64>, biased: bool) -> TimeTo {
    if let Some(first) = points.first() {
        if first.1 <= target {
            return TimeTo::Measured(first.0);
        }
    }
    for w in points.windows(2) {
        let ((t0, e0), (t1, e1)) = (w[0], w[1]);
        if e0 > target && e1 <= target && e0 > 0.0 && e1 > 0.0 && t0 > 0.0 {
            let s = (target.ln() - e0.ln()) / (e1.ln() - e0.ln());
            return TimeTo::Measured((t0.ln() + s * (t1.ln() - t0.ln())).exp());
        }
    }
    match (points.last(), slope) {
        (Some(&(t, e)), Some(k)) if !biased && k < 0.0 && e > 0.0 => {
            TimeTo::Extrapolated(t * (target / e).powf(1.0 / k))
        }
        _ => TimeTo::Never,
    }
}

/// The slope over the later half of a series (at least 3 points): where a bias floor shows.
pub fn tail_slope(points: &[(f64, f64)]) -> Option<f64> {
    let n = points.len();
    (n >= 3).then(|| fit_slope(&points[n - (n / 2).max(3)..])).flatten()
}

/// What a series says about its estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Converging as an unbiased estimator does (or already exact).
    Converging,
    /// Off the reference, or stalled at a floor.
    Biased,
    /// relMSE still growing: rare large samples (fireflies) keep arriving; not converged, and
    /// not evidence of bias.
    HeavyTailed,
    /// Flatter than −0.5 but shorter than `MIN_SPP_FOR_A_FLOOR`: a few samples' slope says
    /// nothing about a floor (ReSTIR's chains and Sobol's first points fall slower than 1/t at
    /// first). Neither ranked nor called biased; a larger budget tells.
    TooShort,
}

/// A stalled slope is called a floor (bias) only from this many spp on: the tail the slope is
/// fitted to then starts at 16 spp or later.
pub const MIN_SPP_FOR_A_FLOOR: u32 = 64;

/// The verdict on a series (`tail_slope` over its later half):
/// - relMSE growing (tail slope > 0): heavy-tailed;
/// - its mean off the reference's by more than 4 standard errors (≈ the Šidák threshold of
///   the report's ~150 tests at 1 %) and by more than 2 % (an unbiased heavy-tailed estimator —
///   BSDF sampling of a tiny sun — underestimates its error; 2 % keeps it from being flagged):
///   biased;
/// - relMSE stalled (tail slope above −0.5 where an unbiased estimator's is −1) above 1e-6
///   (below that it is f32 rounding of an exact estimator): biased — from
///   `MIN_SPP_FOR_A_FLOOR` spp on; in a shorter series, too short to tell;
/// - otherwise converging.
pub fn verdict(last: &Point, tail_slope: Option<f64>) -> Verdict {
    let z = if last.ratio_se > 0.0 { (last.ratio - 1.0).abs() / last.ratio_se } else { 0.0 };
    if tail_slope.is_some_and(|k| k > 0.0) && last.rel_mse > 1e-6 {
        Verdict::HeavyTailed
    } else if z > 4.0 && (last.ratio - 1.0).abs() > 0.02 {
        Verdict::Biased
    } else if tail_slope.is_some_and(|k| k > -0.5) && last.rel_mse > 1e-6 {
        if last.spp >= MIN_SPP_FOR_A_FLOOR {
            Verdict::Biased
        } else {
            Verdict::TooShort
        }
    } else {
        Verdict::Converging
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An unbiased estimator: relMSE = c / t. A biased one: relMSE = c / t + b².
    #[test]
    fn slopes_floors_and_times_on_synthetic_series() {
        let times: Vec<f64> = (0..9).map(|k| 0.01 * 2f64.powi(k)).collect();
        let unbiased: Vec<(f64, f64)> = times.iter().map(|&t| (t, 0.02 / t)).collect();
        let biased: Vec<(f64, f64)> = times.iter().map(|&t| (t, 0.02 / t + 0.09)).collect();
        assert!((fit_slope(&unbiased).unwrap() + 1.0).abs() < 1e-12);
        let k = fit_slope(&biased).unwrap();
        let tail = tail_slope(&biased).unwrap();
        assert!(k < tail && tail > -0.5, "a floor flattens the later slope: {k} overall, {tail} at the end");
        assert!((tail_slope(&unbiased).unwrap() + 1.0).abs() < 1e-12);
        // relMSE 1e-1 is reached at t = 0.2 exactly (between 0.16 and 0.32).
        match time_to(&unbiased, 0.1, Some(-1.0), false) {
            TimeTo::Measured(t) => assert!((t - 0.2).abs() < 1e-9, "{t}"),
            other => panic!("{other:?}"),
        }
        // 1e-3 needs t = 20: beyond the series (2.56 s), extrapolated along the slope.
        match time_to(&unbiased, 1e-3, Some(-1.0), false) {
            TimeTo::Extrapolated(t) => assert!((t - 20.0).abs() < 1e-6, "{t}"),
            other => panic!("{other:?}"),
        }
        assert_eq!(time_to(&biased, 1e-3, Some(k), true), TimeTo::Never);
        assert!((interpolate_log(&unbiased, 0.03).unwrap() - 0.02 / 0.03).abs() < 1e-9);
        assert_eq!(interpolate_log(&unbiased, 100.0), None);
        // Before the first snapshot (0.01 s): carried back along slope −1.
        assert!((value_at_equal_time(&unbiased, 0.005).unwrap() - 0.02 / 0.005).abs() < 1e-9);
        assert_eq!(value_at_equal_time(&unbiased, 0.03), interpolate_log(&unbiased, 0.03));
        assert_eq!(fit_slope(&[(1.0, 1.0)]), None);
    }

    #[test]
    fn bias_needs_both_a_large_z_and_a_visible_offset() {
        let p = |ratio: f64, se: f64| Point {
            spp: 64,
            seconds: 1.0,
            wall_seconds: 1.0,
            rel_mse: 0.01,
            rel_mse_raw: 0.01,
            flip: 0.0,
            ratio,
            ratio_se: se,
        };
        use Verdict::*;
        assert_eq!(verdict(&p(1.8, 0.01), Some(-1.0)), Biased, "double counting");
        assert_eq!(verdict(&p(1.01, 1e-4), Some(-1.0)), Converging, "100 σ but 1 %: heavy tails, not bias");
        assert_eq!(verdict(&p(1.03, 0.01), Some(-1.0)), Converging, "3 σ");
        assert_eq!(verdict(&p(0.9, 0.01), Some(-1.0)), Biased, "nee missing a mirrored light");
        assert_eq!(verdict(&p(1.0, 0.01), Some(-0.2)), Biased, "a stalled slope");
        let short = Point { spp: 8, ..p(1.0, 0.01) };
        assert_eq!(verdict(&short, Some(-0.2)), TooShort, "8 spp cannot show a floor");
        assert_eq!(
            verdict(&Point { spp: 8, ..p(1.8, 0.01) }, Some(-0.2)),
            Biased,
            "but an offset mean is bias at any spp"
        );
        assert_eq!(verdict(&p(0.6, 0.1), Some(1.4)), HeavyTailed, "fireflies still arriving");
        let exact = Point { rel_mse: 1e-10, ..p(1.0, 0.0) };
        assert_eq!(verdict(&exact, Some(0.0)), Converging, "an exact estimator is not stalled");
    }
}
