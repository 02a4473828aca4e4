//! The overlay: every NEE switch (A and, in compare mode, B), the view, statistics with the
//! relMSE-against-time plot, the path probe, camera choice and the save buttons — and the
//! image area's input (orbit, pan, zoom, fly, click to probe).
use super::inspector::{CompareMode, Curve, Inspector, Mapping};
use crate::cli::keys::value_name;
use crate::gpu_types::{DISPLAY_COMPARE_DIFFERENCE, DISPLAY_MAP_FALSE_COLOUR};
use crate::lights::LightSamplerKind;
use crate::output::viridis;
use crate::render::probe::{Probe, ProbeVertex};
use crate::render::{Aov, Backend, Integrator, OffsetMode, RenderSettings, ShadowEnd, TriangleSampling};
use crate::sampling::mis::MisHeuristic;
use clap::ValueEnum;
use egui::{Color32, RichText};
use std::time::Duration;

/// What the overlay asks the window to do this frame.
#[derive(Debug, Default)]
pub struct Actions {
    /// The image area, in points.
    pub image_area: Option<egui::Rect>,
    /// Where the image is drawn inside it (the render's aspect), in points.
    pub image_rect: Option<egui::Rect>,
    pub screenshot: bool,
}

const RED: Color32 = Color32::from_rgb(255, 90, 90);
const WEIGHT_TOLERANCE: f32 = 1e-4;

/// An enum's values as radio buttons, at most three to a row: a grid cell's height is the
/// height its content asks for only when the rows are explicit — `horizontal_wrapped` in a
/// grid cell wrapped "restir" onto the next row, over "triangle sampling".
fn radio_enum<T: ValueEnum + crate::setting::SettingValue + PartialEq + Copy>(ui: &mut egui::Ui, value: &mut T) {
    ui.vertical(|ui| {
        for row in T::value_variants().chunks(3) {
            ui.horizontal(|ui| {
                for v in row {
                    ui.radio_value(value, *v, value_name(*v));
                }
            });
        }
    });
}

/// The light samplers ReSTIR can draw from or hand its later vertices to (not itself).
fn basic_light_sampler_radio(ui: &mut egui::Ui, value: &mut LightSamplerKind) {
    ui.horizontal(|ui| {
        for k in [LightSamplerKind::Uniform, LightSamplerKind::Power, LightSamplerKind::Tree] {
            ui.radio_value(value, k, value_name(k));
        }
    });
}

/// What the device offers beyond what neelab needs, and so which controls the panel shows.
#[derive(Clone, Copy)]
struct DeviceOffers {
    /// Ray queries: the trace backend can be chosen.
    ray_query: bool,
    /// VK_NV_ray_tracing_invocation_reorder: `invocation_reorder` can be switched on.
    invocation_reorder: bool,
}

impl DeviceOffers {
    fn of(info: &crate::vk::DeviceInfo) -> DeviceOffers {
        DeviceOffers { ray_query: info.ray_query, invocation_reorder: info.invocation_reorder }
    }
}

/// The controls of one configuration (A or B); the trace backend is offered only where the
/// device has ray queries, invocation reordering only where the device offers it.
fn settings_ui(ui: &mut egui::Ui, s: &mut RenderSettings, salt: &str, offers: DeviceOffers) {
    egui::Grid::new(format!("settings-{salt}")).num_columns(2).striped(true).show(ui, |ui| {
        ui.label("integrator");
        egui::ComboBox::from_id_salt(format!("integrator-{salt}")).selected_text(s.integrator.name()).show_ui(
            ui,
            |ui| {
                for i in Integrator::ALL {
                    ui.selectable_value(&mut s.integrator, i, i.name());
                }
            },
        );
        ui.end_row();
        ui.label("MIS heuristic");
        radio_enum::<MisHeuristic>(ui, &mut s.mis_heuristic);
        ui.end_row();
        // NEE splitting (docs/next-event-estimation.md, "NEE splitting"): N light samples per
        // vertex, at the first D vertices (0: all).
        ui.label("light samples");
        ui.horizontal(|ui| {
            ui.add(egui::DragValue::new(&mut s.light_samples).range(1..=crate::render::MAX_LIGHT_SAMPLES));
            ui.label("at depth <");
            ui.add(egui::DragValue::new(&mut s.light_samples_depth).range(0..=64)).on_hover_text("0: every vertex");
        });
        ui.end_row();
        ui.label("light sampler");
        radio_enum::<LightSamplerKind>(ui, &mut s.light_sampler);
        ui.end_row();
        if s.light_sampler == LightSamplerKind::Restir {
            ui.label("ReSTIR mode");
            radio_enum::<crate::render::RestirMode>(ui, &mut s.restir.mode);
            ui.end_row();
            if s.restir.mode == crate::render::RestirMode::Unbiased {
                ui.label("ReSTIR MIS weights");
                radio_enum::<crate::render::RestirWeights>(ui, &mut s.restir.weights);
                ui.end_row();
            }
            ui.label("ReSTIR visibility");
            radio_enum::<crate::render::RestirVisibility>(ui, &mut s.restir.visibility);
            ui.end_row();
            ui.label("ReSTIR candidates");
            ui.add(egui::Slider::new(&mut s.restir.candidates, 1..=64));
            ui.end_row();
            ui.label("ReSTIR neighbours");
            ui.add(egui::Slider::new(&mut s.restir.neighbours, 0..=crate::render::RESTIR_MAX_NEIGHBOURS));
            ui.end_row();
            ui.label("ReSTIR radius (px)");
            ui.horizontal(|ui| {
                let auto_radius = s.restir.radius_pixels(s.width, s.height);
                let mut auto = s.restir.radius.is_none();
                if ui.checkbox(&mut auto, "auto").on_hover_text("4 % of the image's smaller side").changed() {
                    s.restir.radius = if auto { None } else { Some(auto_radius) };
                }
                match &mut s.restir.radius {
                    Some(radius) => {
                        ui.add(egui::Slider::new(radius, 1.0..=64.0));
                    }
                    None => {
                        ui.label(format!("{auto_radius:.1}"));
                    }
                }
            });
            ui.end_row();
            ui.label("ReSTIR history × M").on_hover_text("0: no temporal reuse");
            ui.add(egui::Slider::new(&mut s.restir.history, 0..=50));
            ui.end_row();
            ui.label("ReSTIR chain (samples)");
            ui.add(egui::Slider::new(&mut s.restir.chain, 1..=256));
            ui.end_row();
            ui.label("candidates from");
            basic_light_sampler_radio(ui, &mut s.restir.source);
            ui.end_row();
            ui.label("later vertices");
            basic_light_sampler_radio(ui, &mut s.restir.secondary);
            ui.end_row();
        }
        ui.label("triangle sampling");
        radio_enum::<TriangleSampling>(ui, &mut s.triangle_sampling);
        ui.end_row();
        ui.label("offset mode");
        radio_enum::<OffsetMode>(ui, &mut s.offset_mode);
        ui.end_row();
        ui.label("shadow ray end");
        radio_enum::<ShadowEnd>(ui, &mut s.shadow_end);
        ui.end_row();
        ui.label("sampler");
        radio_enum::<crate::sampling::sobol::SamplerKind>(ui, &mut s.sampler);
        ui.end_row();
        if offers.ray_query {
            ui.label("trace backend");
            radio_enum::<Backend>(ui, &mut s.backend);
            ui.end_row();
        }
        if offers.invocation_reorder {
            // Needs the pipeline backend: set_settings refuses it with another, and says so.
            ui.label("invocation reorder");
            ui.checkbox(&mut s.invocation_reorder, "regroup path rays by their hits (pipeline backend)");
            ui.end_row();
        }
        ui.label("ray offset");
        ui.add(
            egui::Slider::new(&mut s.ray_offset, 1e-8..=1e-1)
                .logarithmic(true)
                .custom_formatter(|v, _| format!("{v:.1e}")),
        );
        ui.end_row();
        ui.label("t_max ε");
        ui.add(
            egui::Slider::new(&mut s.tmax_epsilon, 1e-8..=0.5)
                .logarithmic(true)
                .custom_formatter(|v, _| format!("{v:.1e}")),
        );
        ui.end_row();
        ui.label("max bounces");
        ui.add(egui::Slider::new(&mut s.max_bounces, 0..=64));
        ui.end_row();
        ui.label("roulette after");
        ui.add(egui::Slider::new(&mut s.rr_start_bounce, 0..=64));
        ui.end_row();
        ui.label("target spp");
        ui.add(egui::DragValue::new(&mut s.spp).range(1..=1 << 20).speed(16));
        ui.end_row();
        ui.label("seed");
        ui.add(egui::DragValue::new(&mut s.seed));
        ui.end_row();
        ui.label("debug light-pdf scale").on_hover_text(
            "Planted MIS bug: the BSDF-hit side uses S × the light pdf. 1 = correct; watch mis_audit light up.",
        );
        ui.add(egui::Slider::new(&mut s.debug_light_pdf_scale, 0.25..=4.0).logarithmic(true));
        ui.end_row();
    });
}

fn view_ui(ui: &mut egui::Ui, insp: &mut Inspector) {
    let v = &mut insp.view;
    egui::Grid::new("view").num_columns(2).show(ui, |ui| {
        ui.label("layer");
        egui::ComboBox::from_id_salt("layer").selected_text(v.layer.name()).show_ui(ui, |ui| {
            for &a in Aov::ALL {
                ui.selectable_value(&mut v.layer, a, a.name()).on_hover_text(a.description());
            }
        });
        ui.end_row();
        ui.label("mapping");
        ui.horizontal(|ui| {
            ui.radio_value(&mut v.mapping, Mapping::Auto, "auto");
            ui.radio_value(&mut v.mapping, Mapping::Tonemap, "tone map");
            ui.radio_value(&mut v.mapping, Mapping::FalseColour, "false colour");
        });
        ui.end_row();
        ui.label("exposure (EV)");
        ui.add(egui::Slider::new(&mut v.exposure_ev, -10.0..=10.0));
        ui.end_row();
        ui.label("render scale");
        egui::ComboBox::from_id_salt("scale").selected_text(format!("{}", v.render_scale)).show_ui(ui, |ui| {
            for s in [1.0, 0.5, 0.25] {
                ui.selectable_value(&mut v.render_scale, s, format!("{s}"));
            }
        });
        ui.end_row();
        ui.checkbox(&mut v.nan_highlight, "NaN/Inf in magenta");
        ui.checkbox(&mut v.record_all_aovs, "record all AOVs")
            .on_hover_text("Off: only the viewed AOV is compiled in (faster; switching layers re-renders).");
        ui.end_row();
    });
    ui.label(RichText::new(insp.view.layer.description()).weak().small());
}

fn compare_ui(ui: &mut egui::Ui, insp: &mut Inspector) {
    ui.horizontal(|ui| {
        ui.radio_value(&mut insp.view.compare, CompareMode::Off, "off");
        ui.radio_value(&mut insp.view.compare, CompareMode::Split, "split wipe");
        ui.radio_value(&mut insp.view.compare, CompareMode::Difference, "relative difference");
    });
    if insp.view.compare == CompareMode::Off {
        ui.label(RichText::new("Two settings side by side, e.g. mis against nee+bsdf.").weak().small());
        return;
    }
    if insp.view.compare == CompareMode::Split {
        ui.add(egui::Slider::new(&mut insp.view.split, 0.0..=1.0).text("split"));
    } else {
        let mut auto = insp.view.difference_range.is_none();
        ui.horizontal(|ui| {
            ui.checkbox(&mut auto, "auto range");
            let mut r = insp.view.difference_range.unwrap_or(insp.range.1.max(1e-3));
            if !auto {
                ui.add(egui::Slider::new(&mut r, 1e-3..=10.0).logarithmic(true).text("±"));
            }
            insp.view.difference_range = (!auto).then_some(r);
        });
    }
    match insp.ratio {
        Some((r, se)) => {
            let z = if se > 0.0 { (r - 1.0) / se } else { 0.0 };
            let text = format!("mean A/B = {r:.5} ± {se:.5}  (z = {z:+.1} against 1)");
            ui.label(if z.abs() > 4.0 { RichText::new(text).color(RED) } else { RichText::new(text) });
        }
        None => {
            ui.label("mean A/B: waiting for samples");
        }
    }
    ui.horizontal(|ui| {
        if ui.button("B = A").clicked() {
            insp.wanted_b = RenderSettings { seed: insp.wanted_a.seed.wrapping_add(1), ..insp.wanted_a.clone() };
        }
        if ui.button("swap").clicked() {
            std::mem::swap(&mut insp.wanted_a, &mut insp.wanted_b);
        }
    });
    ui.label(RichText::new("Settings B (its own seed, so A and B are independent):").strong());
    let offers = DeviceOffers::of(&insp.a.device().info);
    settings_ui(ui, &mut insp.wanted_b, "b", offers);
}

fn rate(count: u64, time: Duration) -> String {
    let s = time.as_secs_f64();
    if s <= 0.0 {
        return "—".into();
    }
    let r = count as f64 / s;
    if r >= 1e6 {
        format!("{:.2} M/s", r / 1e6)
    } else {
        format!("{:.0} k/s", r / 1e3)
    }
}

fn renderer_stats(ui: &mut egui::Ui, name: &str, r: &crate::render::Renderer, live: &super::inspector::LiveStats) {
    let t = r.totals();
    let s = r.settings();
    let pixels = s.width as u64 * s.height as u64;
    let partial = t.pixel_samples.saturating_sub(t.spp as u64 * pixels) as f64 / pixels.max(1) as f64;
    egui::Grid::new(format!("stats-{name}")).num_columns(2).show(ui, |ui| {
        ui.label(format!("{name}: {}×{}", s.width, s.height));
        ui.label(format!("{} spp (+{:.0} %) of {}", t.spp, 100.0 * partial, s.spp));
        ui.end_row();
        ui.label("ms per pass");
        ui.label(format!("{:.1} GPU, {:.1} wall", live.gpu_ms_per_pass, live.wall_ms_per_pass));
        ui.end_row();
        ui.label("samples");
        ui.label(rate(t.pixel_samples, t.render_time));
        ui.end_row();
        ui.label("rays");
        ui.label(rate(t.rays_traced, t.render_time));
        ui.end_row();
        ui.label("non-finite samples");
        let text = RichText::new(t.nonfinite_samples.to_string());
        ui.label(if t.nonfinite_samples > 0 { text.color(RED).strong() } else { text });
        ui.end_row();
    });
}

fn stats_ui(ui: &mut egui::Ui, insp: &Inspector) {
    ui.label(format!(
        "frame {:.0} ms (render budget {:.0} ms)",
        insp.frame_time.as_secs_f64() * 1e3,
        (super::inspector::FRAME_TARGET.saturating_sub(insp.frame_overhead)).as_secs_f64() * 0.85e3
    ));
    renderer_stats(ui, "A", &insp.a, &insp.stats_a);
    if let Some(b) = &insp.b {
        renderer_stats(ui, "B", b, &insp.stats_b);
    }
    let Some((path, reference)) = &insp.reference else {
        ui.label(RichText::new("relMSE: start with --reference PATH.exr").weak().small());
        return;
    };
    ui.label(format!("reference {} ({}×{})", path.display(), reference.width, reference.height));
    if insp.a.camera() != &insp.initial_camera {
        ui.label(RichText::new("the camera moved: relMSE needs the reference's view").color(RED));
    }
    let fmt = |e: Option<f64>| e.map_or("—".to_string(), |e| format!("{e:.3e}"));
    ui.label(format!("relMSE A {}   B {}", fmt(insp.rel_mse), fmt(insp.rel_mse_b)));
    rel_mse_plot(ui, "relmse", "log10 seconds", &insp.curves.iter().collect::<Vec<_>>());
}

/// A log-log plot of relMSE against seconds, one line per curve (the stats' configurations,
/// the race's racers).
fn rel_mse_plot(ui: &mut egui::Ui, id: &str, x_label: &str, curves: &[&Curve]) {
    egui_plot::Plot::new(id)
        .height(170.0)
        .legend(egui_plot::Legend::default())
        .x_axis_label(x_label)
        .y_axis_label("log10 relMSE")
        .show(ui, |plot| {
            for c in curves {
                let pts: Vec<[f64; 2]> = c.points.iter().map(|&(t, e)| [t.log10(), e.log10()]).collect();
                plot.line(egui_plot::Line::new(c.label.clone(), pts));
            }
        });
}

const GREEN: Color32 = Color32::from_rgb(120, 220, 120);

/// The race (docs/inspector.md, "Race"): its configurations, the leader at equal device time,
/// the curves, and the buttons that add, start, stop and adopt.
fn race_ui(ui: &mut egui::Ui, insp: &mut Inspector) {
    if insp.race.running {
        let headline = RichText::new(insp.race.summary()).strong();
        ui.add(egui::Label::new(if insp.race.leader.is_some() { headline.color(GREEN) } else { headline }).wrap());
    } else {
        ui.label(
            RichText::new(
                "Configurations rendered in turn at equal device time on this view; the lowest relMSE leads.",
            )
            .weak()
            .small(),
        );
    }
    if let Some(shown) = insp.race.shown().filter(|_| insp.race.running) {
        ui.label(RichText::new(format!("showing {}", shown.label)).weak().small());
    }
    let leader = insp.race.leader.as_ref().map(|l| l.index);
    let mut remove = None;
    egui::Grid::new("racers").num_columns(3).striped(true).show(ui, |ui| {
        for (i, r) in insp.race.racers.iter().enumerate() {
            let text = RichText::new(&r.label).small();
            ui.label(if leader == Some(i) { text.color(GREEN).strong() } else { text });
            let spp = r.renderer.as_ref().map_or(0, |x| x.totals().spp);
            let e = insp.race.leader.as_ref().and_then(|l| l.rel_mse.get(i).copied().flatten());
            ui.label(
                RichText::new(format!(
                    "{spp} spp, {:.2} s, {}",
                    r.device_seconds(),
                    e.map_or("—".into(), |e| format!("{e:.2e}"))
                ))
                .small(),
            );
            if ui.small_button("×").on_hover_text("remove from the race").clicked() {
                remove = Some(r.id);
            }
            ui.end_row();
        }
    });
    if let Some(id) = remove {
        insp.remove_racer(id);
    }
    ui.horizontal(|ui| {
        if ui.button("add current").on_hover_text("Settings A as they are now").clicked() {
            insp.add_current_to_race();
        }
        let mut picked = None;
        egui::ComboBox::from_id_salt("race-add").selected_text("add…").show_ui(ui, |ui| {
            for c in crate::bench::configs(true) {
                if ui.selectable_label(false, c.label()).clicked() {
                    picked = Some(c);
                }
            }
        });
        if let Some(c) = picked {
            let settings = c.settings(&insp.wanted_a);
            insp.add_racer(c.label(), settings);
        }
    });
    ui.horizontal(|ui| {
        let can_start = insp.race.racers.len() >= 2;
        let start = if insp.race.running { "restart" } else { "start race" };
        if ui.add_enabled(can_start, egui::Button::new(start)).clicked() {
            if let Err(e) = insp.start_race() {
                insp.error = Some(e.to_string());
            }
        }
        if insp.race.running && ui.button("stop").clicked() {
            insp.stop_race();
        }
        if ui.add_enabled(insp.race.leader.is_some(), egui::Button::new("use the winner")).clicked() {
            insp.use_race_winner();
        }
    });
    if insp.race.racers.iter().any(|r| !r.curve.points.is_empty()) {
        let curves: Vec<&Curve> = insp.race.racers.iter().map(|r| &r.curve).collect();
        rel_mse_plot(ui, "race", "log10 device seconds", &curves);
    }
}

fn vertex_lines(ui: &mut egui::Ui, k: usize, v: &ProbeVertex, names: &[String]) {
    let f3 = |p: [f32; 3]| format!("({:.3}, {:.3}, {:.3})", p[0], p[1], p[2]);
    let material = v.material.map_or("—".to_string(), |m| names.get(m as usize).cloned().unwrap_or_default());
    match v.position {
        Some(p) => ui.label(RichText::new(format!("v{k}  {material} at {}", f3(p))).strong()),
        None => ui.label(
            RichText::new(format!("v{k}  escaped along {}", f3(v.escape_direction.unwrap_or_default()))).strong(),
        ),
    };
    if let Some(n) = &v.nee {
        let sum = n.weight + n.weight_bsdf_side;
        let vis = if n.visible {
            "visible".to_string()
        } else {
            format!("blocked by {}", n.blocked_by.map_or("?", |b| b.name()))
        };
        let text = format!(
            "  NEE light {}{}: pmf {:.3e}  p_light {:.3e}  p_bsdf {:.3e}\n    w {:.4} + w_bsdf {:.4} = {:.4}, {vis}, adds {}",
            n.light,
            if n.delta_light { " (delta)" } else { "" },
            n.pmf,
            n.pdf_light_solid_angle,
            n.pdf_bsdf_solid_angle,
            n.weight,
            n.weight_bsdf_side,
            sum,
            f3(n.contribution)
        );
        let t = RichText::new(text).monospace().small();
        ui.label(if n.weight_sum_error() > WEIGHT_TOLERANCE { t.color(RED) } else { t });
    }
    if let Some(r) = &v.restir {
        let l = r.light.map_or("—".to_string(), |l| l.to_string());
        ui.label(
            RichText::new(format!(
                "  ReSTIR reservoir: light {l}, W {:.3e}, M {:.0}, {}, adds {}",
                r.w,
                r.m,
                if r.visible { "visible" } else { "not visible" },
                f3(r.contribution)
            ))
            .monospace()
            .small(),
        );
    }
    if let Some((light, pmf, why)) = v.nee_rejected {
        let l = light.map_or("—".to_string(), |l| l.to_string());
        ui.label(
            RichText::new(format!("  NEE light {l} (pmf {pmf:.3e}): no shadow ray, {}", why.name()))
                .monospace()
                .small(),
        );
    }
    if let Some(h) = &v.emitter_hit {
        let l = h.light.map_or("not a light".to_string(), |l| format!("light {l}"));
        ui.label(
            RichText::new(format!(
                "  emitter hit, {l}: pmf {:.3e}  p_light {:.3e}  p_bsdf {:.3e}  w {:.4}, adds {}",
                h.pmf,
                h.pdf_light_solid_angle,
                h.pdf_bsdf_solid_angle,
                h.weight,
                f3(h.contribution)
            ))
            .monospace()
            .small(),
        );
    }
}

fn probe_ui(ui: &mut egui::Ui, insp: &mut Inspector) {
    let Some((x, y)) = insp.probe_pixel else {
        ui.label(
            RichText::new("Click the image (or --probe X,Y) to see a pixel's next samples, event by event.").weak(),
        );
        return;
    };
    ui.horizontal(|ui| {
        ui.label(format!("pixel ({x}, {y})"));
        if ui.button("clear").clicked() {
            insp.set_probe(None);
        }
    });
    let Some(p) = &insp.probe else {
        ui.label("probing…");
        return;
    };
    probe_details(ui, p, insp);
}

fn probe_details(ui: &mut egui::Ui, p: &Probe, insp: &Inspector) {
    let bad = p.weight_pair_violations(WEIGHT_TOLERANCE);
    if bad.is_empty() {
        ui.label(format!("samples {}…: every NEE direction's two weights add to 1", p.first_sample));
    } else {
        ui.label(
            RichText::new(format!(
                "{} NEE events whose two weights do not add to 1: double counting or a pdf mismatch",
                bad.len()
            ))
            .color(RED)
            .strong(),
        );
    }
    for (i, s) in p.samples.iter().enumerate() {
        let title = format!(
            "sample {}: L = ({:.3}, {:.3}, {:.3}), {} vertices{}",
            s.index,
            s.radiance[0],
            s.radiance[1],
            s.radiance[2],
            s.vertices.len(),
            if s.truncated { " (cut)" } else { "" }
        );
        egui::CollapsingHeader::new(title).id_salt(("probe-sample", i)).default_open(i == 0).show(ui, |ui| {
            for (k, v) in s.vertices.iter().enumerate() {
                vertex_lines(ui, k, v, &insp.material_names);
            }
        });
    }
    egui::CollapsingHeader::new("this pixel's AOVs").default_open(false).show(ui, |ui| {
        egui::Grid::new("pixel-aovs").num_columns(2).striped(true).show(ui, |ui| {
            for (aov, v) in &insp.pixel_aovs {
                ui.label(aov.name());
                ui.label(
                    RichText::new(format!("{:.4e} {:.4e} {:.4e} {:.4e}", v[0], v[1], v[2], v[3])).monospace().small(),
                );
                ui.end_row();
            }
        });
    });
    let pmfs = insp.light_pmfs();
    let total: f32 = p.lights.iter().map(|l| l.contribution()).sum();
    egui::CollapsingHeader::new(format!("top lights by selection probability ({} samples)", p.stat_samples))
        .default_open(true)
        .show(ui, |ui| {
            egui::Grid::new("probe-lights").num_columns(4).striped(true).show(ui, |ui| {
                ui.label("light");
                ui.label("pmf");
                ui.label("share of the pixel");
                ui.label("NEE visible");
                ui.end_row();
                for l in p.top_lights(8, |l| pmfs.get(l.index as usize).copied().unwrap_or(0.0)) {
                    ui.label(l.index.to_string());
                    ui.label(format!("{:.3e}", pmfs.get(l.index as usize).copied().unwrap_or(0.0)));
                    ui.label(if total > 0.0 {
                        format!("{:.1} %", 100.0 * l.contribution() / total)
                    } else {
                        "—".into()
                    });
                    ui.label(format!("{}/{}", l.nee_unoccluded, l.nee_selections));
                    ui.end_row();
                }
            });
        });
}

fn camera_ui(ui: &mut egui::Ui, insp: &mut Inspector) {
    let scene_camera = insp.scene.camera_or_default();
    ui.horizontal_wrapped(|ui| {
        if ui.button("scene camera").clicked() {
            insp.camera.camera = scene_camera.clone();
        }
        for (name, cam) in &insp.scene.cameras {
            if ui.button(name).clicked() {
                insp.camera.camera = cam.clone();
            }
        }
        if ui.button("frame scene (F)").clicked() {
            insp.camera.frame(insp.scene.bounds());
        }
    });
    ui.label(
        RichText::new(
            "drag: orbit · right/middle or shift-drag: pan · wheel: zoom · WASD, Q/E: fly · F: frame · click: probe",
        )
        .weak()
        .small(),
    );
}

fn save_ui(ui: &mut egui::Ui, insp: &mut Inspector, actions: &mut Actions) {
    ui.horizontal_wrapped(|ui| {
        if ui.button("save EXR + AOVs").clicked() {
            match insp.save_exr() {
                Ok(p) => insp.message = Some(format!("wrote {}", p.display())),
                Err(e) => insp.error = Some(e),
            }
        }
        if ui.button("screenshot PNG").clicked() {
            actions.screenshot = true;
        }
        if ui.button("copy neelab render …").clicked() {
            let line = insp.command_line();
            ui.ctx().copy_text(line.clone());
            println!("{line}");
            insp.message = Some(format!("copied (and printed): {line}"));
        }
        if ui.button("save settings TOML").clicked() {
            match insp.save_settings() {
                Ok(p) => insp.message = Some(format!("wrote {}", p.display())),
                Err(e) => insp.error = Some(e),
            }
        }
    });
}

fn controls(ui: &mut egui::Ui, insp: &mut Inspector, actions: &mut Actions) {
    ui.heading(format!("neelab · {}", insp.scene.name));
    ui.label(RichText::new(insp.a.device().info.name.clone()).weak().small());
    for (what, time) in insp.compiling() {
        ui.horizontal(|ui| {
            ui.spinner();
            ui.label(RichText::new(format!("compiling {what} ({:.1} s)", time.as_secs_f64())).small());
        });
    }
    if let Some(e) = insp.error.clone() {
        ui.horizontal(|ui| {
            ui.label(RichText::new(e).color(RED));
            if ui.small_button("×").clicked() {
                insp.error = None;
            }
        });
    }
    if let Some(m) = insp.message.clone() {
        ui.horizontal(|ui| {
            ui.add(egui::Label::new(RichText::new(m).small()).wrap());
            if ui.small_button("×").clicked() {
                insp.message = None;
            }
        });
    }
    // A race started from the command line opens first, over the settings it replaces.
    egui::CollapsingHeader::new("Race").default_open(!insp.race.racers.is_empty()).show(ui, |ui| race_ui(ui, insp));
    egui::CollapsingHeader::new(if insp.comparing() { "Settings A" } else { "Settings" })
        .default_open(insp.race.racers.is_empty())
        .show(ui, |ui| {
            let offers = DeviceOffers::of(&insp.a.device().info);
            settings_ui(ui, &mut insp.wanted_a, "a", offers);
        });
    egui::CollapsingHeader::new("View").default_open(true).show(ui, |ui| view_ui(ui, insp));
    egui::CollapsingHeader::new("Compare (double-counting debugger)")
        .default_open(false)
        .show(ui, |ui| compare_ui(ui, insp));
    egui::CollapsingHeader::new("Stats").default_open(true).show(ui, |ui| stats_ui(ui, insp));
    egui::CollapsingHeader::new("Path probe").default_open(true).show(ui, |ui| probe_ui(ui, insp));
    egui::CollapsingHeader::new("Camera").default_open(false).show(ui, |ui| camera_ui(ui, insp));
    egui::CollapsingHeader::new("Save").default_open(true).show(ui, |ui| save_ui(ui, insp, actions));
}

/// The image rectangle inside `area` with the render's aspect ratio (centred).
fn fit(area: egui::Rect, width: u32, height: u32) -> egui::Rect {
    let aspect = width as f32 / height.max(1) as f32;
    let size = if area.width() / area.height().max(1.0) > aspect {
        egui::vec2(area.height() * aspect, area.height())
    } else {
        egui::vec2(area.width(), area.width() / aspect)
    };
    egui::Rect::from_center_size(area.center(), size)
}

fn scale_bar(ui: &egui::Ui, rect: egui::Rect, lo: f32, hi: f32, diverging: bool) {
    let bar = egui::Rect::from_min_size(
        rect.left_bottom() + egui::vec2(12.0, -34.0),
        egui::vec2(rect.width().min(260.0) - 24.0, 10.0),
    );
    let painter = ui.painter_at(rect);
    painter.rect_filled(bar.expand(6.0).with_max_y(bar.max.y + 18.0), 3.0, Color32::from_black_alpha(170));
    let mut mesh = egui::Mesh::default();
    let steps = 32;
    for i in 0..=steps {
        let t = i as f32 / steps as f32;
        let c = if diverging {
            let d = 2.0 * t - 1.0;
            let towards = if d < 0.0 { [0.23, 0.30, 0.75] } else { [0.71, 0.02, 0.15] };
            [0, 1, 2].map(|k| 0.87 + (towards[k] - 0.87) * d.abs())
        } else {
            viridis(t)
        };
        let colour = Color32::from_rgb((c[0] * 255.0) as u8, (c[1] * 255.0) as u8, (c[2] * 255.0) as u8);
        let x = bar.left() + t * bar.width();
        mesh.colored_vertex(egui::pos2(x, bar.top()), colour);
        mesh.colored_vertex(egui::pos2(x, bar.bottom()), colour);
        if i > 0 {
            let b = 2 * i as u32;
            mesh.add_triangle(b - 2, b - 1, b);
            mesh.add_triangle(b - 1, b, b + 1);
        }
    }
    painter.add(egui::Shape::mesh(mesh));
    let font = egui::FontId::proportional(11.0);
    let (lo_text, hi_text) = if diverging {
        (format!("−{hi:.2e}"), format!("+{hi:.2e}"))
    } else {
        (format!("{lo:.3e}"), format!("{hi:.3e}"))
    };
    painter.text(
        bar.left_bottom() + egui::vec2(0.0, 2.0),
        egui::Align2::LEFT_TOP,
        lo_text,
        font.clone(),
        Color32::WHITE,
    );
    painter.text(bar.right_bottom() + egui::vec2(0.0, 2.0), egui::Align2::RIGHT_TOP, hi_text, font, Color32::WHITE);
}

/// The image area: input, probe marker, scale bar.
fn image_area(ui: &mut egui::Ui, insp: &mut Inspector, actions: &mut Actions) {
    let area = ui.max_rect();
    actions.image_area = Some(area);
    let (w, h) = (insp.a.settings().width, insp.a.settings().height);
    let rect = if insp.fixed_size.is_some() { fit(area, w, h) } else { area };
    actions.image_rect = Some(rect);
    let response = ui.allocate_rect(rect, egui::Sense::click_and_drag());
    let shift = ui.input(|i| i.modifiers.shift);
    let delta = response.drag_delta();
    if response.dragged_by(egui::PointerButton::Primary) && !shift {
        insp.camera.orbit(delta.x, delta.y);
    } else if response.dragged_by(egui::PointerButton::Secondary)
        || response.dragged_by(egui::PointerButton::Middle)
        || (response.dragged_by(egui::PointerButton::Primary) && shift)
    {
        insp.camera.pan(delta.x, delta.y, rect.height());
    }
    if response.hovered() {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            insp.camera.zoom(scroll / 50.0);
        }
    }
    if response.clicked() {
        if let Some(pos) = response.interact_pointer_pos() {
            let u = ((pos - rect.min) / rect.size()).clamp(egui::Vec2::ZERO, egui::Vec2::splat(0.9999));
            insp.set_probe(Some(((u.x * w as f32) as u32, (u.y * h as f32) as u32)));
        }
    }
    if !ui.ctx().egui_wants_keyboard_input() {
        let (dt, keys) = ui.input(|i| {
            let k = |key| if i.key_down(key) { 1.0f32 } else { 0.0 };
            (
                i.stable_dt.min(0.1),
                [
                    k(egui::Key::W) - k(egui::Key::S),
                    k(egui::Key::D) - k(egui::Key::A),
                    k(egui::Key::E) - k(egui::Key::Q),
                ],
            )
        });
        if keys != [0.0; 3] {
            insp.camera.fly(keys[0], keys[1], keys[2], dt);
            ui.ctx().request_repaint();
        }
        if ui.input(|i| i.key_pressed(egui::Key::F)) {
            insp.camera.frame(insp.scene.bounds());
        }
    }
    if let Some((px, py)) = insp.probe_pixel {
        let centre = rect.min
            + egui::vec2((px as f32 + 0.5) / w as f32 * rect.width(), (py as f32 + 0.5) / h as f32 * rect.height());
        let painter = ui.painter_at(rect);
        let stroke = egui::Stroke::new(1.5, Color32::from_rgb(255, 220, 0));
        painter.circle_stroke(centre, 6.0, stroke);
        painter.line_segment([centre - egui::vec2(10.0, 0.0), centre + egui::vec2(10.0, 0.0)], stroke);
        painter.line_segment([centre - egui::vec2(0.0, 10.0), centre + egui::vec2(0.0, 10.0)], stroke);
    }
    let params = insp.display_params(false);
    if params.compare == DISPLAY_COMPARE_DIFFERENCE {
        scale_bar(ui, rect, 0.0, params.range_max, true);
    } else if params.mapping == DISPLAY_MAP_FALSE_COLOUR {
        scale_bar(ui, rect, params.range_min, params.range_max, false);
    }
}

/// Builds the overlay and handles the image area's input.
pub fn build(ui: &mut egui::Ui, insp: &mut Inspector, actions: &mut Actions) {
    if insp.view.overlay {
        egui::Panel::left("controls").resizable(true).default_size(360.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| controls(ui, insp, actions));
        });
    }
    egui::CentralPanel::default().frame(egui::Frame::NONE).show(ui, |ui| image_area(ui, insp, actions));
}
