//! The inspector's race (docs/inspector.md, "Race"): several configurations of the estimator
//! rendered round-robin at equal device time on the same view, each with its relMSE against
//! seconds — against `--reference` where the view is the reference's, else the render's own
//! error estimate — and the leader named with its margin. No window here: the inspector drives
//! it (`Inspector::step`), the panel draws it.
use super::budget::FrameBudget;
use super::inspector::Curve;
use crate::render::{RenderSettings, Renderer};
use std::time::Duration;

/// The race's state: its configurations, whether it runs, and what it last measured.
#[derive(Default)]
pub struct Race {
    pub racers: Vec<Racer>,
    /// The racers render instead of A and B.
    pub running: bool,
    /// The next racer's id.
    pub next_id: u64,
    /// What the relMSE was last measured against.
    pub source: Option<ErrorSource>,
    /// The leader at equal device time, from the last statistics.
    pub leader: Option<Leader>,
}

impl Race {
    /// The racer shown: the leader, else the first with a sample.
    pub fn shown(&self) -> Option<&Racer> {
        let shows = |r: &&Racer| r.renderer.as_ref().is_some_and(|x| x.totals().spp > 0);
        self.leader
            .as_ref()
            .and_then(|l| self.racers.get(l.index))
            .filter(shows)
            .or_else(|| self.racers.iter().find(shows))
    }

    /// A one-line account of the race (the headless summary, the panel's headline).
    pub fn summary(&self) -> String {
        let Some(l) = &self.leader else {
            return format!("race of {}: waiting for two curves", self.racers.len());
        };
        format!(
            "leader {}: {:.2}× lower relMSE than {} at {:.2} s of device time each ({})",
            self.racers[l.index].label,
            l.factor,
            self.racers[l.runner_up].label,
            l.seconds,
            self.source.unwrap_or(ErrorSource::Estimate).describe()
        )
    }
}

/// One configuration in the race.
pub struct Racer {
    /// Stable across removals (background builds name their racer by it).
    pub id: u64,
    pub label: String,
    /// What it renders (size, AOVs and camera come from the view, as for A).
    pub settings: RenderSettings,
    /// Made when the race starts; its variant may still be compiling (`ready`).
    pub renderer: Option<Renderer>,
    pub budget: FrameBudget,
    /// relMSE against device seconds since the racer last reset.
    pub curve: Curve,
}

impl Racer {
    pub fn new(id: u64, label: String, settings: RenderSettings) -> Racer {
        Racer {
            id,
            curve: Curve { label: label.clone(), points: Vec::new() },
            label,
            settings,
            renderer: None,
            budget: FrameBudget::new(),
        }
    }

    /// Its renderer runs its own settings (not the one it was made from while its variant
    /// compiles).
    pub fn ready(&self, wanted: &RenderSettings) -> bool {
        self.renderer.as_ref().is_some_and(|r| r.settings() == wanted)
    }

    /// Device seconds spent: timestamp-query time where the queue has it, else the passes'
    /// submission-to-completion time.
    pub fn device_seconds(&self) -> f64 {
        self.renderer.as_ref().map_or(0.0, device_seconds)
    }

    /// Starts its curve again (the view or the settings changed).
    pub fn reset_curve(&mut self) {
        self.curve.points.clear();
    }
}

/// A renderer's device seconds (see [`Racer::device_seconds`]).
pub fn device_seconds(r: &Renderer) -> f64 {
    let t = r.totals();
    if t.gpu_time > Duration::ZERO {
        t.gpu_time.as_secs_f64()
    } else {
        t.render_time.as_secs_f64()
    }
}

/// What the race's relMSE is measured against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorSource {
    /// The `--reference` image (the view is the reference's, the size its size).
    Reference,
    /// Each render's own estimate (two independent half-accumulations per pixel).
    Estimate,
}

impl ErrorSource {
    pub fn describe(self) -> &'static str {
        match self {
            ErrorSource::Reference => "against the reference",
            ErrorSource::Estimate => "estimated (no reference for this view)",
        }
    }
}

/// The leader at equal device time.
#[derive(Debug, Clone, PartialEq)]
pub struct Leader {
    /// Index into the curves given to [`leader`].
    pub index: usize,
    /// The next best.
    pub runner_up: usize,
    /// The runner-up's relMSE over the leader's at `seconds` (≥ 1).
    pub factor: f64,
    /// The common time the curves are compared at: the shortest of their last points.
    pub seconds: f64,
    /// Each curve's relMSE at `seconds` (None: no point yet).
    pub rel_mse: Vec<Option<f64>>,
}

/// A curve's relMSE at `t`: interpolated linearly in log–log between the points around it;
/// before its first point, that point carried back by the 1/t law of an unbiased estimator
/// (the race compares at the shortest curve's end, so this covers only a few passes).
pub fn rel_mse_at(points: &[(f64, f64)], t: f64) -> Option<f64> {
    let usable: Vec<(f64, f64)> = points.iter().copied().filter(|&(s, e)| s > 0.0 && e > 0.0).collect();
    let &(t0, e0) = usable.first()?;
    if t <= t0 {
        return Some(e0 * t0 / t);
    }
    for w in usable.windows(2) {
        let ((ta, ea), (tb, eb)) = (w[0], w[1]);
        if t <= tb {
            if tb <= ta {
                return Some(eb);
            }
            let f = (t.ln() - ta.ln()) / (tb.ln() - ta.ln());
            return Some((ea.ln() + f * (eb.ln() - ea.ln())).exp());
        }
    }
    usable.last().map(|&(_, e)| e)
}

/// The curve with the lowest relMSE at equal time, and by how much, once two have points.
pub fn leader(curves: &[&Curve]) -> Option<Leader> {
    let ends: Vec<f64> = curves.iter().filter_map(|c| c.points.last().map(|p| p.0)).filter(|&t| t > 0.0).collect();
    if ends.len() < 2 {
        return None;
    }
    let seconds = ends.iter().copied().fold(f64::INFINITY, f64::min);
    let rel_mse: Vec<Option<f64>> = curves.iter().map(|c| rel_mse_at(&c.points, seconds)).collect();
    let mut ranked: Vec<(usize, f64)> = rel_mse.iter().enumerate().filter_map(|(i, e)| e.map(|e| (i, e))).collect();
    ranked.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (index, best) = ranked[0];
    let (runner_up, next) = ranked[1];
    Some(Leader { index, runner_up, factor: next / best.max(f64::MIN_POSITIVE), seconds, rel_mse })
}

/// The racer that renders next: the ready one, not yet at its sample count, with the least
/// device time — round-robin at equal device time, whatever each configuration costs.
pub fn next_racer(racers: &[(f64, bool)]) -> Option<usize> {
    racers
        .iter()
        .enumerate()
        .filter(|(_, &(_, can_render))| can_render)
        .min_by(|a, b| a.1 .0.total_cmp(&b.1 .0))
        .map(|(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(label: &str, points: &[(f64, f64)]) -> Curve {
        Curve { label: label.into(), points: points.to_vec() }
    }

    #[test]
    fn rel_mse_interpolates_in_log_log_and_carries_back_by_one_over_t() {
        let p = [(1.0, 1e-2), (4.0, 2.5e-3)];
        assert!((rel_mse_at(&p, 2.0).unwrap() - 5e-3).abs() < 1e-12);
        assert!((rel_mse_at(&p, 0.5).unwrap() - 2e-2).abs() < 1e-12);
        assert_eq!(rel_mse_at(&p, 9.0), Some(2.5e-3));
        assert_eq!(rel_mse_at(&[], 1.0), None);
        assert_eq!(rel_mse_at(&[(0.0, 1.0)], 1.0), None);
    }

    /// Equal time is the shortest curve's end: a configuration that ran longer is not
    /// credited with its extra seconds.
    #[test]
    fn the_leader_is_judged_at_equal_time() {
        let a = curve("a", &[(1.0, 1e-2), (2.0, 5e-3)]);
        // b is better per second but has run 4 s: at 2 s it had 4e-3.
        let b = curve("b", &[(1.0, 8e-3), (2.0, 4e-3), (4.0, 2e-3)]);
        let c = curve("c", &[]);
        let l = leader(&[&a, &b, &c]).unwrap();
        assert_eq!((l.index, l.runner_up), (1, 0));
        assert!((l.factor - 1.25).abs() < 1e-12, "{l:?}");
        assert_eq!(l.seconds, 2.0);
        assert_eq!(l.rel_mse[2], None);
        assert!(leader(&[&a, &c]).is_none(), "one curve is no race");
    }

    #[test]
    fn the_next_racer_is_the_one_behind_in_device_time() {
        assert_eq!(next_racer(&[(0.3, true), (0.1, true), (0.0, false)]), Some(1));
        assert_eq!(next_racer(&[(0.3, false)]), None);
        // Simulated: three configurations of costs 1, 2 and 5 per pass share 300 units.
        let cost = [1.0, 2.0, 5.0];
        let mut spent = [0.0f64; 3];
        for _ in 0..200 {
            let i = next_racer(&spent.map(|s| (s, true))).unwrap();
            spent[i] += cost[i];
        }
        let (lo, hi) = spent.iter().fold((f64::MAX, 0.0f64), |(lo, hi), &s| (lo.min(s), hi.max(s)));
        assert!(hi - lo <= 5.0, "equal device time within one pass of the slowest: {spent:?}");
    }
}
