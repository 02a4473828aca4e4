//! The bench's figure: relMSE against seconds, log-log, a curve per configuration: one colour
//! per estimator, solid with dots for independent sampling, dashed with triangles for Sobol.
//! The legend — one line per estimator, and the two styles — stands beside the chart, so that
//! with 25 estimators it covers no curve.
use super::analysis::Point;
use super::config::Config;
use crate::render::Integrator;
use crate::sampling::sobol::SamplerKind;
use anyhow::Result;
use plotters::prelude::*;
use std::path::Path;

const SYSTEM_FONTS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
];

/// Registers a system TrueType font as plotters' "sans-serif" (plotters draws no text
/// without one), once per process.
pub fn register_system_font() -> Result<()> {
    static REGISTERED: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            let path = SYSTEM_FONTS.iter().find(|p| Path::new(p).exists()).ok_or_else(|| {
                "no TrueType font for the plots: install fonts-dejavu-core (Debian) or DejaVu Sans".to_string()
            })?;
            let bytes: &'static [u8] =
                Box::leak(std::fs::read(path).map_err(|e| format!("{path}: {e}"))?.into_boxed_slice());
            plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
                .map_err(|_| format!("{path}: not a usable font"))
        })
        .clone()
        .map_err(anyhow::Error::msg)
}

/// A distinct colour per configuration: hue by index, darker for `nee+bsdf` (biased on purpose).
fn colour(k: usize, n: usize, integrator: Integrator) -> RGBColor {
    let h = k as f64 / n.max(1) as f64;
    let (r, g, b) = hsv(h, 0.75, if integrator == Integrator::NeeBsdf { 0.55 } else { 0.85 });
    RGBColor((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8)
}

fn hsv(h: f64, s: f64, v: f64) -> (f64, f64, f64) {
    let i = (h * 6.0).floor();
    let f = h * 6.0 - i;
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - f * s), v * (1.0 - (1.0 - f) * s));
    match i as i32 % 6 {
        0 => (v, t, p),
        1 => (q, v, p),
        2 => (p, v, t),
        3 => (p, q, v),
        4 => (t, p, v),
        _ => (v, p, q),
    }
}

pub fn convergence(path: &Path, scene: &str, runs: &[(Config, Vec<Point>, f64)]) -> Result<()> {
    let e = |x: DrawingAreaErrorKind<_>| anyhow::anyhow!("{path:?}: {x:?}");
    let root = BitMapBackend::new(path, (1280, 720)).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let (plot_area, legend_area) = root.split_horizontally(960);
    let pts = runs.iter().flat_map(|r| r.1.iter()).filter(|p| p.seconds > 0.0 && p.rel_mse > 0.0);
    let (mut t0, mut t1, mut e0, mut e1) = (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64);
    for p in pts {
        t0 = t0.min(p.seconds);
        t1 = t1.max(p.seconds);
        e0 = e0.min(p.rel_mse);
        e1 = e1.max(p.rel_mse);
    }
    if !(t0 < t1 && e0 < e1) {
        (t0, t1, e0, e1) = (1e-3, 1.0, 1e-4, 1.0);
    }
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(format!("{scene}: relMSE against time"), ("sans-serif", 22))
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d((t0 * 0.8..t1 * 1.25).log_scale(), (e0 * 0.7..e1 * 1.4).log_scale())
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_labels(6)
        .x_desc("seconds (GPU)")
        .y_desc("relMSE")
        .x_label_formatter(&|x| format!("{x:.0e}"))
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .draw()
        .map_err(e)?;
    // The estimators, in order of first appearance: a Sobol run takes its twin's colour.
    let mut estimators: Vec<Config> = Vec::new();
    for (config, _, _) in runs {
        let estimator = Config { sampler: SamplerKind::Independent, ..*config };
        if !estimators.contains(&estimator) {
            estimators.push(estimator);
        }
    }
    for (config, points, _) in runs {
        let estimator = Config { sampler: SamplerKind::Independent, ..*config };
        let k = estimators.iter().position(|c| *c == estimator).unwrap_or(0);
        let c = colour(k, estimators.len(), config.integrator);
        let line: Vec<(f64, f64)> =
            points.iter().filter(|p| p.seconds > 0.0 && p.rel_mse > 0.0).map(|p| (p.seconds, p.rel_mse)).collect();
        if config.sampler == SamplerKind::Sobol {
            chart.draw_series(DashedLineSeries::new(line.clone(), 6, 4, c.stroke_width(2))).map_err(e)?;
            chart.draw_series(line.into_iter().map(move |p| TriangleMarker::new(p, 4, c.filled()))).map_err(e)?;
        } else {
            chart.draw_series(LineSeries::new(line.clone(), c.stroke_width(2))).map_err(e)?;
            chart.draw_series(line.into_iter().map(move |p| Circle::new(p, 3, c.filled()))).map_err(e)?;
        }
    }
    // The legend beside the chart: the two styles, then a line per estimator.
    let font = ("sans-serif", 13).into_font();
    let row = 19;
    let mut y = 50;
    let style_rows: [(&str, bool); 2] = [("independent (solid, dots)", false), ("sobol (dashed, triangles)", true)];
    for (text, dashed) in style_rows {
        let grey = RGBColor(90, 90, 90);
        if dashed {
            for x in [8, 20] {
                legend_area.draw(&PathElement::new([(x, y), (x + 8, y)], grey.stroke_width(2))).map_err(e)?;
            }
            legend_area.draw(&TriangleMarker::new((18, y), 4, grey.filled())).map_err(e)?;
        } else {
            legend_area.draw(&PathElement::new([(8, y), (32, y)], grey.stroke_width(2))).map_err(e)?;
            legend_area.draw(&Circle::new((20, y), 3, grey.filled())).map_err(e)?;
        }
        legend_area.draw(&Text::new(text, (40, y - 7), font.clone())).map_err(e)?;
        y += row;
    }
    y += row / 2;
    for (k, estimator) in estimators.iter().enumerate() {
        let c = colour(k, estimators.len(), estimator.integrator);
        legend_area.draw(&PathElement::new([(8, y), (32, y)], c.stroke_width(3))).map_err(e)?;
        legend_area.draw(&Text::new(estimator.label(), (40, y - 7), font.clone())).map_err(e)?;
        y += row;
    }
    root.present().map_err(e)?;
    Ok(())
}
