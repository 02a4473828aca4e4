//! The window: winit's event loop, the device opened for it, and one frame = the inspector's
//! step (render within the frame budget), the overlay (egui), the display pass and present.
use super::display::DisplayPass;
use super::inspector::{Inspector, FRAME_TARGET};
use super::panel::{self, Actions};
use super::{Startup, ViewError};
use crate::output::{false_colour_range, write_atomically};
use crate::render::{RenderSettings, Renderer};
use crate::vk::{Device, DeviceOptions, FrameStatus, Overlay, PixelRect, PresentTarget, Presenter, Screenshot};
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};
use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, ControlFlow};
use winit::window::{Window, WindowId};

/// Width of the overlay panel in points (its default; the user can drag it).
const PANEL_POINTS: f32 = 360.0;

struct Running {
    // GPU users first: every one of them holds the device, which is released last.
    inspector: Inspector,
    display: DisplayPass,
    overlay: Overlay,
    presenter: Presenter,
    device: Arc<Device>,
    egui_ctx: egui::Context,
    egui_state: egui_winit::State,
    window: Arc<Window>,
    /// The last image rectangle in framebuffer pixels (printed at exit for tests).
    image_rect: PixelRect,
    minimised: bool,
}

impl Drop for Running {
    fn drop(&mut self) {
        // The last frame may still read the renderers' buffers, which drop first.
        let _ = self.presenter.wait_for_previous_frame();
    }
}

/// A headless run waiting for `--until-spp` gives up (an error) after this many frames.
const MAX_HEADLESS_FRAMES: u32 = 100_000;

pub(super) struct App {
    startup: Option<Startup>,
    running: Option<Running>,
    pub(super) result: Result<(), ViewError>,
    frames: u32,
    /// Wall time of all frames (for the mean frame time in the summary).
    frame_total: Duration,
    frame_max: Duration,
    frame_limit: Option<u32>,
    /// `--until-spp`: a headless run also waits for this many samples per pixel.
    until_spp: Option<u32>,
    resize_at: Vec<(u32, (u32, u32))>,
    screenshot_at_end: Option<std::path::PathBuf>,
    probe_json: Option<std::path::PathBuf>,
}

impl App {
    pub(super) fn new(startup: Startup) -> App {
        App {
            frame_limit: startup.args.frames,
            until_spp: startup.args.until_spp,
            resize_at: startup.args.resize_at.clone(),
            screenshot_at_end: startup.args.screenshot.clone(),
            probe_json: startup.args.probe_json.clone(),
            startup: Some(startup),
            running: None,
            result: Ok(()),
            frames: 0,
            frame_total: Duration::ZERO,
            frame_max: Duration::ZERO,
        }
    }

    fn start(&mut self, event_loop: &ActiveEventLoop) -> Result<(), ViewError> {
        let Some(s) = self.startup.take() else { return Ok(()) };
        let (ww, wh) = s.args.window.unwrap_or((1280, 800));
        let attributes = Window::default_attributes()
            .with_title(format!("neelab · {}", s.scene.name))
            .with_inner_size(PhysicalSize::new(ww.max(64), wh.max(64)));
        let window = Arc::new(
            event_loop.create_window(attributes).map_err(|e| ViewError::new(format!("cannot open a window: {e}")))?,
        );
        let mut options = DeviceOptions::from_env(s.args.device.clone());
        options.window = Some(window.clone() as Arc<dyn PresentTarget>);
        let device = Device::new(&options).map_err(ViewError::from_vk)?;
        let size = window.inner_size();
        let presenter = Presenter::new(&device, size.width, size.height).map_err(ViewError::from_vk)?;
        let overlay =
            Overlay::new(&device, presenter.format(), presenter.is_srgb_format()).map_err(ViewError::from_vk)?;
        let display = DisplayPass::new(&device, presenter.format()).map_err(ViewError::from_render)?;
        // The first render resolution: the window less the panel (the overlay corrects it
        // on the first frame).
        let panel = if s.view.overlay { (PANEL_POINTS * window.scale_factor() as f32) as u32 } else { 0 };
        let area = (size.width.saturating_sub(panel).max(1), size.height.max(1));
        let scale = s.view.render_scale;
        let (w, h) = s.fixed_size.unwrap_or((
            ((area.0 as f32 * scale).round() as u32).max(1),
            ((area.1 as f32 * scale).round() as u32).max(1),
        ));
        let aovs = if s.view.record_all_aovs { crate::render::Aov::ALL.to_vec() } else { Vec::new() };
        let settings = RenderSettings { width: w, height: h, aovs, ..s.settings.clone() };
        let mut renderer =
            Renderer::new(&device, &s.scene, settings, s.sources.clone()).map_err(ViewError::from_render)?;
        renderer.set_camera(s.camera.clone()).map_err(ViewError::from_render)?;
        let mut inspector =
            Inspector::new(renderer, s.scene, s.view, Some(s.settings_b), s.args.shader_dir.clone(), s.out_dir);
        inspector.initial_camera = s.camera;
        inspector.fixed_size = s.fixed_size;
        inspector.image_area = area;
        inspector.reference = s.reference;
        inspector.wanted_a.spp = s.settings.spp;
        if let Some(n) = s.args.probe_samples {
            inspector.probe_detail_samples = n;
        }
        if let Some(p) = s.args.probe {
            inspector.set_probe(Some(p));
        }
        if !s.race.is_empty() {
            for config in &s.race {
                let settings = config.settings(&inspector.wanted_a);
                inspector.add_racer(config.label(), settings);
            }
            inspector.start_race().map_err(ViewError::from_render)?;
        }
        let egui_ctx = egui::Context::default();
        let egui_state = egui_winit::State::new(
            egui_ctx.clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            window.theme(),
            None,
        );
        window.request_redraw();
        self.running = Some(Running {
            inspector,
            display,
            overlay,
            presenter,
            device,
            egui_ctx,
            egui_state,
            window,
            image_rect: PixelRect { x: 0, y: 0, width: 0, height: 0 },
            minimised: false,
        });
        Ok(())
    }

    /// Applies the `--resize-at` test hook for frame `self.frames`.
    fn resize_hooks(&mut self) {
        let Some(r) = self.running.as_mut() else { return };
        for &(frame, (w, h)) in &self.resize_at {
            if frame != self.frames {
                continue;
            }
            if w == 0 || h == 0 {
                // What a compositor reports for a minimised window: a zero-size surface.
                // (A real minimise request too, which needs a window manager to act on it.)
                r.window.set_minimized(true);
                r.presenter.resize(0, 0);
                r.minimised = true;
            } else {
                if r.minimised {
                    r.window.set_minimized(false);
                    r.minimised = false;
                }
                let _ = r.window.request_inner_size(PhysicalSize::new(w, h));
            }
        }
    }

    /// One frame. Returns false when the headless frame count is reached.
    fn frame(&mut self) -> Result<bool, ViewError> {
        self.frames += 1;
        self.resize_hooks();
        let Some(r) = self.running.as_mut() else { return Ok(true) };
        let start = Instant::now();
        // The last frame's display pass read the accumulation buffers that this frame's
        // settings changes may reallocate: let it finish first.
        r.presenter.wait_for_previous_frame().map_err(ViewError::from_vk)?;
        // Render for what the frame target leaves after the overlay and present, with a 15 %
        // margin for passes that cost more than the last ones predicted.
        let budget =
            FRAME_TARGET.saturating_sub(r.inspector.frame_overhead).mul_f64(0.85).max(Duration::from_millis(5));
        let step = r.inspector.step(budget).map_err(ViewError::from_render)?;
        // A headless run ends after `--frames` frames and once `--until-spp` samples per pixel
        // are in: a stop that does not depend on how fast the machine is.
        // In a race, every racer counts: the slowest one's samples.
        let spp = if r.inspector.race.running {
            r.inspector.race.racers.iter().map(|x| x.renderer.as_ref().map_or(0, |r| r.totals().spp)).min().unwrap_or(0)
        } else {
            r.inspector.a.totals().spp
        };
        let headless = self.frame_limit.is_some() || self.until_spp.is_some();
        let last =
            headless && self.frame_limit.is_none_or(|n| self.frames >= n) && self.until_spp.is_none_or(|n| spp >= n);
        if self.until_spp.is_some_and(|n| spp < n) && self.frames >= MAX_HEADLESS_FRAMES {
            return Err(ViewError::new(format!(
                "--until-spp {}: the render reached {spp} spp in {MAX_HEADLESS_FRAMES} frames",
                self.until_spp.unwrap_or(0)
            )));
        }
        let screenshot_at_end = if last { self.screenshot_at_end.clone() } else { None };
        let insp = &mut r.inspector;
        if insp.wants_stats() || last {
            insp.update_stats().map_err(ViewError::from_render)?;
            let params = insp.display_params(false);
            let difference = params.compare == crate::gpu_types::DISPLAY_COMPARE_DIFFERENCE;
            if params.mapping == crate::gpu_types::DISPLAY_MAP_FALSE_COLOUR || difference {
                let values =
                    r.display.scalars(insp.displayed(), insp.b.as_ref(), &params).map_err(ViewError::from_vk)?;
                let range = false_colour_range(values.into_iter());
                insp.set_range(range);
            }
        }

        let raw = r.egui_state.take_egui_input(&r.window);
        let mut actions = Actions::default();
        let output = r.egui_ctx.run_ui(raw, |ui| panel::build(ui, &mut r.inspector, &mut actions));
        r.egui_state.handle_platform_output(&r.window, output.platform_output);
        let ppp = output.pixels_per_point;
        let primitives = r.egui_ctx.tessellate(output.shapes, ppp);
        if let Some(area) = actions.image_area {
            r.inspector.image_area =
                ((area.width() * ppp).round().max(1.0) as u32, (area.height() * ppp).round().max(1.0) as u32);
        }

        r.overlay.begin_frame(output.textures_delta).map_err(ViewError::from_vk)?;
        let params = r.inspector.display_params(!r.presenter.is_srgb_format());
        let mut params = DisplayPass::with_addresses(&params, r.inspector.displayed(), r.inspector.b.as_ref());
        let size = r.window.inner_size();
        let viewport = actions.image_rect.map_or(PixelRect { x: 0, y: 0, width: 0, height: 0 }, |rect| {
            let x0 = (rect.min.x * ppp).round().clamp(0.0, size.width as f32);
            let y0 = (rect.min.y * ppp).round().clamp(0.0, size.height as f32);
            let x1 = (rect.max.x * ppp).round().clamp(0.0, size.width as f32);
            let y1 = (rect.max.y * ppp).round().clamp(0.0, size.height as f32);
            PixelRect { x: x0 as i32, y: y0 as i32, width: (x1 - x0) as u32, height: (y1 - y0) as u32 }
        });
        params.viewport_origin = [viewport.x as f32, viewport.y as f32];
        params.viewport_size = [viewport.width.max(1) as f32, viewport.height.max(1) as f32];
        r.image_rect = viewport;
        let want_shot = actions.screenshot || screenshot_at_end.is_some();
        let mut overlay_result = Ok(());
        let Running { presenter, display, overlay, .. } = r;
        let (status, shot) = presenter
            .present([0.06, 0.06, 0.06, 1.0], want_shot, |rec, extent| {
                if viewport.width > 0 && viewport.height > 0 {
                    display.draw(rec, &params, viewport);
                }
                overlay_result = overlay.draw(rec, extent, ppp, &primitives);
            })
            .map_err(ViewError::from_vk)?;
        overlay_result.map_err(ViewError::from_vk)?;
        if let Some(shot) = shot {
            let path = match screenshot_at_end {
                Some(p) => p,
                None => r.inspector.screenshot_path(),
            };
            save_screenshot(&path, &shot)?;
            r.inspector.message = Some(format!("wrote {}", path.display()));
        } else if status == FrameStatus::Skipped && screenshot_at_end.is_some() {
            return Err(ViewError::new("the last frame was not presented (zero-size window): no screenshot".into()));
        }
        let total = start.elapsed();
        self.frame_total += total;
        // The first frames compile shaders and size the budget: they do not count as slow.
        if self.frames > 3 {
            self.frame_max = self.frame_max.max(total);
        }
        let overhead = total.saturating_sub(step.render_time);
        let insp = &mut r.inspector;
        insp.frame_overhead += (overhead.min(FRAME_TARGET) / 5).saturating_sub(insp.frame_overhead / 5);
        insp.frame_time = total;
        Ok(!last)
    }

    /// Headless end: finish builds, write the probe JSON, check validation.
    fn finish(&mut self) -> Result<(), ViewError> {
        let Some(r) = self.running.as_mut() else { return Ok(()) };
        r.inspector.finish_jobs().map_err(ViewError::from_render)?;
        if let Some(path) = &self.probe_json {
            let (x, y) = r
                .inspector
                .probe_pixel
                .ok_or_else(|| ViewError::new("--probe-json needs --probe X,Y (or a clicked pixel)".into()))?;
            if r.inspector.probe.is_none() {
                r.inspector.probe_now(x, y).map_err(ViewError::from_render)?;
            }
            let probe = r.inspector.probe.as_ref().expect("probed above");
            let json =
                serde_json::to_string_pretty(&probe.to_json(&r.inspector.material_names, &r.inspector.light_pmfs()))
                    .expect("JSON values serialise");
            write_atomically(path, |tmp| std::fs::write(tmp, json).map_err(|e| e.to_string()))
                .map_err(|e| ViewError::new(e.to_string()))?;
        }
        let t = r.inspector.a.totals();
        let s = r.inspector.a.settings();
        let ir = r.image_rect;
        println!(
            "view: frames {} image_rect {},{},{},{} render {}x{} spp {} pixel_samples {} gpu_ms_per_pass {:.2} frame_ms {:.1} mean_frame_ms {:.1} max_frame_ms {:.1} samples_per_second {:.0} rays_per_second {:.0} first_full_frame_ms {}",
            self.frames,
            ir.x,
            ir.y,
            ir.width,
            ir.height,
            s.width,
            s.height,
            t.spp,
            t.pixel_samples,
            r.inspector.stats_a.gpu_ms_per_pass,
            r.inspector.frame_time.as_secs_f64() * 1e3,
            self.frame_total.as_secs_f64() * 1e3 / self.frames.max(1) as f64,
            self.frame_max.as_secs_f64() * 1e3,
            t.pixel_samples as f64 / t.render_time.as_secs_f64().max(1e-9),
            t.rays_traced as f64 / t.render_time.as_secs_f64().max(1e-9),
            r.inspector.first_full_frame.map_or("none".into(), |d| format!("{:.0}", d.as_secs_f64() * 1e3)),
        );
        if !r.inspector.race.racers.is_empty() {
            let insp = &mut r.inspector;
            insp.update_stats().map_err(ViewError::from_render)?;
            for racer in &insp.race.racers {
                let (spp, seconds) =
                    racer.renderer.as_ref().map_or((0, 0.0), |r| (r.totals().spp, super::race::device_seconds(r)));
                let last = racer.curve.points.last().map_or("none".into(), |p| format!("{:.4e}", p.1));
                println!("racer: {} | spp {spp} device_seconds {seconds:.3} rel_mse {last}", racer.label);
            }
            println!("race: {}", insp.race.summary());
        }
        Ok(())
    }

    fn fail(&mut self, event_loop: &ActiveEventLoop, e: ViewError) {
        if self.result.is_ok() {
            self.result = Err(e);
        }
        event_loop.exit();
    }
}

fn save_screenshot(path: &Path, shot: &Screenshot) -> Result<(), ViewError> {
    write_atomically(path, |tmp| {
        image::save_buffer_with_format(
            tmp,
            &shot.rgba,
            shot.width,
            shot.height,
            image::ColorType::Rgba8,
            image::ImageFormat::Png,
        )
        .map_err(|e| e.to_string())
    })
    .map_err(|e| ViewError::new(e.to_string()))
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if let Err(e) = self.start(event_loop) {
            self.fail(event_loop, e);
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(r) = self.running.as_mut() else { return };
        let response = r.egui_state.on_window_event(&r.window, &event);
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => {
                r.presenter.resize(size.width, size.height);
                r.minimised = size.width == 0 || size.height == 0;
                r.window.request_redraw();
            }
            WindowEvent::RedrawRequested => match self.frame() {
                Ok(true) => {}
                Ok(false) => {
                    if let Err(e) = self.finish() {
                        self.fail(event_loop, e);
                    }
                    event_loop.exit();
                }
                Err(e) => self.fail(event_loop, e),
            },
            _ => {
                if response.repaint {
                    r.window.request_redraw();
                }
            }
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        let Some(r) = self.running.as_ref() else { return };
        if self.frame_limit.is_some() || r.inspector.busy() || r.egui_ctx.has_requested_repaint() {
            event_loop.set_control_flow(ControlFlow::Poll);
            r.window.request_redraw();
        } else {
            // Idle: look again a few times a second (shader folder, statistics).
            let next = Instant::now() + Duration::from_millis(250);
            event_loop.set_control_flow(ControlFlow::WaitUntil(next));
        }
    }

    fn new_events(&mut self, _event_loop: &ActiveEventLoop, cause: winit::event::StartCause) {
        if let (winit::event::StartCause::ResumeTimeReached { .. }, Some(r)) = (cause, self.running.as_ref()) {
            r.window.request_redraw();
        }
    }

    fn exiting(&mut self, _event_loop: &ActiveEventLoop) {
        // Release the GPU before the event loop goes (the window outlives the surface), then
        // count validation messages, teardown's included.
        let log = self.running.as_ref().and_then(|r| r.device.validation_log());
        self.running = None;
        let n = log.map_or(0, |l| l.error_count());
        if n > 0 && self.result.is_ok() {
            self.result = Err(ViewError::new(format!("{n} Vulkan validation messages (see above)")));
        }
    }
}
