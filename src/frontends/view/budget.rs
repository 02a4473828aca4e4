//! How much to render per frame so the inspector stays responsive on any device: the cost
//! of a pixel sample is measured from every pass (an exponential moving average), and each
//! frame asks for as many pixel samples as fit in its render budget — several samples of the
//! whole image on a GPU, one sample of a band of rows on lavapipe.

use std::time::Duration;

/// One frame's work for one renderer: `Renderer::render_rows(rows, samples)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Work {
    pub rows: u32,
    pub samples: u32,
}

#[derive(Debug, Clone)]
pub struct FrameBudget {
    /// Seconds per pixel sample (None until the first pass was measured).
    seconds_per_pixel_sample: Option<f64>,
}

/// Weight of the newest pass in the moving average.
const SMOOTHING: f64 = 0.3;
/// At most this many samples per pixel in one launch (keeps launches short on fast devices).
const MAX_SAMPLES: u32 = 64;

impl FrameBudget {
    pub fn new() -> FrameBudget {
        FrameBudget { seconds_per_pixel_sample: None }
    }

    /// Work for a `width × height` image that should take about `budget`.
    pub fn plan(&self, width: u32, height: u32, budget: Duration) -> Work {
        let Some(cost) = self.seconds_per_pixel_sample else {
            // Nothing measured yet: a small band, cheap on any device.
            return Work { rows: (height / 16).max(1), samples: 1 };
        };
        let pixel_samples = budget.as_secs_f64() / cost.max(1e-15);
        let image = width as f64 * height as f64;
        if pixel_samples >= image {
            Work { rows: height, samples: ((pixel_samples / image) as u32).clamp(1, MAX_SAMPLES) }
        } else {
            Work { rows: ((pixel_samples / width as f64) as u32).clamp(1, height), samples: 1 }
        }
    }

    /// Records what a pass cost.
    pub fn record(&mut self, pixel_samples: u64, seconds: f64) {
        if pixel_samples == 0 || !(seconds > 0.0) {
            return;
        }
        let cost = seconds / pixel_samples as f64;
        self.seconds_per_pixel_sample = Some(match self.seconds_per_pixel_sample {
            Some(c) => c + SMOOTHING * (cost - c),
            None => cost,
        });
    }

    /// The measured cost (for the stats panel).
    pub fn seconds_per_pixel_sample(&self) -> Option<f64> {
        self.seconds_per_pixel_sample
    }
}

impl Default for FrameBudget {
    fn default() -> Self {
        FrameBudget::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A simulated device: `overhead` per launch plus `cost` per pixel sample. After a few
    /// frames the planned work fits the budget, slow device or fast.
    #[test]
    fn plans_converge_to_the_budget() {
        let budget = Duration::from_millis(80);
        for (cost, overhead) in [(2e-6, 1e-3), (1e-9, 2e-4), (5e-5, 5e-3)] {
            let mut b = FrameBudget::new();
            let (w, h) = (512u32, 512u32);
            let mut seconds = 0.0;
            for _ in 0..20 {
                let work = b.plan(w, h, budget);
                let ps = w as u64 * work.rows as u64 * work.samples as u64;
                seconds = overhead + cost * ps as f64;
                b.record(ps, seconds);
            }
            let work = b.plan(w, h, budget);
            assert!(seconds <= 0.1, "cost {cost}: a frame takes {seconds} s");
            let saturated = work.samples == MAX_SAMPLES || work.rows == 1;
            assert!(seconds >= 0.5 * budget.as_secs_f64() || saturated, "cost {cost}: only {seconds} s of 0.08");
        }
    }

    #[test]
    fn bands_below_one_sample_of_the_image() {
        let mut b = FrameBudget::new();
        assert_eq!(b.plan(100, 64, Duration::from_millis(10)), Work { rows: 4, samples: 1 });
        b.record(1000, 1.0); // 1 ms per pixel sample
        assert_eq!(b.plan(100, 64, Duration::from_millis(500)), Work { rows: 5, samples: 1 });
        b.record(1, 1e-9); // the average moves 30 % of the way: 0.7 ms
        assert_eq!(b.plan(100, 64, Duration::from_secs(1)), Work { rows: 14, samples: 1 });
    }
}
