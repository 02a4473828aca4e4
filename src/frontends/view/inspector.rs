//! The inspector's state and its per-frame step, independent of the window: the renderers
//! (A, and B in compare mode), the settings the overlay asks for and the variants being
//! compiled for them in the background, the camera, the frame budget, the live statistics,
//! the relMSE curves, the race of configurations, the first full-frame preview and the path
//! probe.
use super::budget::FrameBudget;
use super::camera_control::CameraControl;
use super::race::{self, ErrorSource, Race, Racer};
use crate::gpu_types::{
    GpuDisplayParams, DISPLAY_COMPARE_DIFFERENCE, DISPLAY_COMPARE_OFF, DISPLAY_COMPARE_SPLIT, DISPLAY_LAYER_AOV,
    DISPLAY_LAYER_BEAUTY, DISPLAY_LAYER_NAN_INF, DISPLAY_LAYER_SPP, DISPLAY_LAYER_VARIANCE, DISPLAY_MAP_COLOUR,
    DISPLAY_MAP_FALSE_COLOUR, DISPLAY_MAP_NORMAL, DISPLAY_MAP_TONEMAP, DISPLAY_NORM_CLASS_FRACTIONS,
    DISPLAY_NORM_FIRST_SAMPLE, DISPLAY_NORM_PER_EVENT, DISPLAY_NORM_PER_SAMPLE,
};
use crate::lights::{LightList, LightSelection, ShadingContext};
use crate::output::{is_colour_layer, Image};
use crate::render::aov::Normalization;
use crate::render::{
    Aov, BuiltPipeline, PipelineBuild, Probe, ProbeRequest, RenderError, RenderSettings, Renderer, VariantKey,
};
use crate::scene::{Camera, Scene};
use crate::shaders::ShaderSources;
use std::collections::HashSet;
use std::path::PathBuf;
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime};

/// How the displayed layer becomes colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mapping {
    /// Tone-mapped radiance for radiance layers, false colour for scalars, colour layers as
    /// they are.
    Auto,
    Tonemap,
    FalseColour,
}

/// Compare mode: two settings accumulating side by side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CompareMode {
    Off,
    /// A left of the split, B right of it.
    Split,
    /// Signed relative difference (A − B) / √(B² + 0.01) of the displayed layer's scalar.
    Difference,
}

/// What is shown and how. Changing any of it never resets accumulation.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewSettings {
    pub layer: Aov,
    pub mapping: Mapping,
    /// Exposure in stops (radiance × 2^EV).
    pub exposure_ev: f32,
    pub nan_highlight: bool,
    pub compare: CompareMode,
    /// Split position, a fraction of the image width.
    pub split: f32,
    /// ± range of the difference view (`None`: the 99.5th percentile of |difference|).
    pub difference_range: Option<f32>,
    /// Render resolution relative to the image area (1, ½, ¼ for slow devices).
    pub render_scale: f32,
    /// Draw the overlay.
    pub overlay: bool,
    /// Fill every AOV (any layer can be viewed or saved without re-rendering; about 1.35×
    /// the cost on lavapipe). Off: only the viewed one.
    pub record_all_aovs: bool,
}

impl Default for ViewSettings {
    fn default() -> Self {
        ViewSettings {
            layer: Aov::Beauty,
            mapping: Mapping::Auto,
            exposure_ev: 0.0,
            nan_highlight: true,
            compare: CompareMode::Off,
            split: 0.5,
            difference_range: None,
            render_scale: 1.0,
            overlay: true,
            record_all_aovs: true,
        }
    }
}

/// Which renderer a background build is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BuildTarget {
    A,
    B,
    /// A racer, by its id.
    Racer(u64),
    Preview,
}

struct Job {
    target: BuildTarget,
    key: VariantKey,
    started: Instant,
    handle: JoinHandle<Result<BuiltPipeline, RenderError>>,
}

/// A relMSE-against-time curve: one configuration since it last reset.
#[derive(Debug, Clone)]
pub struct Curve {
    pub label: String,
    /// (render seconds, relMSE)
    pub points: Vec<(f64, f64)>,
}

/// Live numbers of one renderer.
#[derive(Debug, Clone, Copy, Default)]
pub struct LiveStats {
    /// Moving averages of the last passes: GPU milliseconds (timestamps), wall milliseconds.
    pub gpu_ms_per_pass: f64,
    pub wall_ms_per_pass: f64,
    pub passes: u64,
}

impl LiveStats {
    fn record(&mut self, gpu: Option<Duration>, wall: Duration) {
        let a = if self.passes == 0 { 1.0 } else { 0.2 };
        if let Some(g) = gpu {
            self.gpu_ms_per_pass += a * (g.as_secs_f64() * 1e3 - self.gpu_ms_per_pass);
        }
        self.wall_ms_per_pass += a * (wall.as_secs_f64() * 1e3 - self.wall_ms_per_pass);
        self.passes += 1;
    }
}

/// A shader folder watched for edits (modification times and sizes of its `.glsl` files).
struct ShaderWatch {
    dir: PathBuf,
    fingerprint: Vec<(PathBuf, SystemTime, u64)>,
    last_check: Instant,
}

fn fingerprint(dir: &std::path::Path) -> Vec<(PathBuf, SystemTime, u64)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "glsl") {
                if let Ok(m) = e.metadata() {
                    out.push((p, m.modified().unwrap_or(SystemTime::UNIX_EPOCH), m.len()));
                }
            }
        }
    }
    out.sort();
    out
}

/// What a frame's step did (for headless runs and the stats panel).
#[derive(Debug, Clone, Copy, Default)]
pub struct StepReport {
    pub rendered: bool,
    pub render_time: Duration,
}

pub struct Inspector {
    pub scene: Scene,
    pub material_names: Vec<String>,
    /// The light selection NEE uses (its pmfs are shown next to the probe's light totals).
    selection: LightSelection,
    pub a: Renderer,
    pub b: Option<Renderer>,
    /// The settings the overlay asks for; applied as soon as their variant is compiled.
    pub wanted_a: RenderSettings,
    pub wanted_b: RenderSettings,
    pub camera: CameraControl,
    /// The camera a reference (if any) was rendered from: relMSE is recorded only from it.
    pub initial_camera: Camera,
    pub view: ViewSettings,
    /// A fixed render resolution (`--size`, or the reference's); otherwise the image area × scale.
    pub fixed_size: Option<(u32, u32)>,
    /// Image area in physical pixels (set by the window each frame).
    pub image_area: (u32, u32),
    jobs: Vec<Job>,
    failed: HashSet<VariantKey>,
    /// Why the last wanted change did not apply (compile errors, invalid values); shown in red.
    pub error: Option<String>,
    /// Something done (a file saved, a line copied); shown in the overlay.
    pub message: Option<String>,
    budget_a: FrameBudget,
    budget_b: FrameBudget,
    pub stats_a: LiveStats,
    pub stats_b: LiveStats,
    /// Non-render time of a frame (UI, display, present), a moving average.
    pub frame_overhead: Duration,
    pub frame_time: Duration,
    pub reference: Option<(PathBuf, Image)>,
    pub rel_mse: Option<f64>,
    pub rel_mse_b: Option<f64>,
    pub curves: Vec<Curve>,
    curve_a: Option<usize>,
    curve_b: Option<usize>,
    /// Mean ratio A/B and its standard error (compare mode).
    pub ratio: Option<(f64, f64)>,
    /// False-colour / difference range last read from the device.
    pub range: (f32, f32),
    last_stats: Option<Instant>,
    /// How long the last statistics update took.
    stats_cost: Duration,
    /// Bumped whenever A or B reset (probe and curves follow it).
    epoch: u64,
    pub probe_pixel: Option<(u32, u32)>,
    /// Samples the probe records in detail.
    pub probe_detail_samples: u32,
    pub probe: Option<Probe>,
    probe_epoch: u64,
    probe_job: Option<(VariantKey, JoinHandle<Result<BuiltPipeline, RenderError>>)>,
    pub pixel_aovs: Vec<(Aov, [f32; 4])>,
    watch: Option<ShaderWatch>,
    pub out_dir: PathBuf,
    saves: u32,
    /// The race of configurations (`race.rs`).
    pub race: Race,
    /// A's image at 1/`PREVIEW_DIVISOR` of its size while A's first sample of a new view is
    /// still under way (band by band on a slow device): the whole image at once.
    preview: Option<Renderer>,
    preview_budget: FrameBudget,
    /// When the current view started (its last reset), and how long until the whole image
    /// was first shown (preview or A's first complete sample).
    view_started: Instant,
    pub first_full_frame: Option<Duration>,
}

/// The preview renders at 1/8 of A's width and height (1/64 of its pixels).
pub const PREVIEW_DIVISOR: u32 = 8;

/// The frame takes at most this long (render plus overlay), whatever the device.
pub const FRAME_TARGET: Duration = Duration::from_millis(100);
/// Statistics (relMSE, A/B ratio, false-colour range, pixel AOVs) are read back this often.
pub const STATS_INTERVAL: Duration = Duration::from_millis(500);

fn spawn(build: PipelineBuild) -> JoinHandle<Result<BuiltPipeline, RenderError>> {
    std::thread::spawn(move || build.run())
}

impl Inspector {
    pub fn new(
        a: Renderer,
        scene: Scene,
        view: ViewSettings,
        wanted_b: Option<RenderSettings>,
        shader_dir: Option<PathBuf>,
        out_dir: PathBuf,
    ) -> Inspector {
        let selection = LightList::build(&scene).selection();
        let camera = CameraControl::new(a.camera().clone(), scene.bounds());
        let wanted_a = a.settings().clone();
        let wanted_b =
            wanted_b.unwrap_or_else(|| RenderSettings { seed: wanted_a.seed.wrapping_add(1), ..wanted_a.clone() });
        Inspector {
            material_names: scene.materials.iter().map(|m| m.name.clone()).collect(),
            selection,
            initial_camera: a.camera().clone(),
            camera,
            scene,
            wanted_a,
            wanted_b,
            a,
            b: None,
            view,
            fixed_size: None,
            image_area: (1, 1),
            jobs: Vec::new(),
            failed: HashSet::new(),
            error: None,
            message: None,
            budget_a: FrameBudget::new(),
            budget_b: FrameBudget::new(),
            stats_a: LiveStats::default(),
            stats_b: LiveStats::default(),
            frame_overhead: Duration::from_millis(15),
            frame_time: Duration::ZERO,
            reference: None,
            rel_mse: None,
            rel_mse_b: None,
            curves: Vec::new(),
            curve_a: None,
            curve_b: None,
            ratio: None,
            range: (0.0, 1.0),
            last_stats: None,
            stats_cost: Duration::ZERO,
            epoch: 0,
            probe_pixel: None,
            probe_detail_samples: ProbeRequest::DEFAULT_DETAIL_SAMPLES,
            probe: None,
            probe_epoch: u64::MAX,
            probe_job: None,
            pixel_aovs: Vec::new(),
            watch: shader_dir.map(|dir| ShaderWatch {
                fingerprint: fingerprint(&dir),
                dir,
                last_check: Instant::now(),
            }),
            out_dir,
            saves: 0,
            race: Race::default(),
            preview: None,
            preview_budget: FrameBudget::new(),
            view_started: Instant::now(),
            first_full_frame: None,
        }
    }

    /// The selection pmf of every light under A's light sampler. `uniform` and `power` do not
    /// depend on the shading point; for the tree the pmfs are those at the probed pixel's
    /// first hit (its position, with no normal: the cosine at the surface left out, since
    /// the probe does not record the normal), the origin without a probe. The probe's own
    /// NEE events show the exact pmf each sample used.
    pub fn light_pmfs(&self) -> Vec<f32> {
        let kind = self.a.settings().light_sampler;
        let first_hit = self.probe.as_ref().and_then(|p| p.samples.first()?.vertices.first()?.position);
        let ctx = ShadingContext {
            position: first_hit.map_or(glam::Vec3::ZERO, glam::Vec3::from_array),
            normal: glam::Vec3::ZERO,
        };
        (0..self.selection.light_count()).map(|i| self.selection.pmf(kind, &ctx, i)).collect()
    }

    /// Whether compare mode is on.
    pub fn comparing(&self) -> bool {
        self.view.compare != CompareMode::Off
    }

    /// The render resolution the view asks for.
    pub fn wanted_resolution(&self) -> (u32, u32) {
        self.fixed_size.unwrap_or_else(|| {
            let s = self.view.render_scale;
            (
                ((self.image_area.0 as f32 * s).round() as u32).clamp(1, 16384),
                ((self.image_area.1 as f32 * s).round() as u32).clamp(1, 16384),
            )
        })
    }

    /// Variants being compiled (for the overlay's "compiling…").
    pub fn compiling(&self) -> Vec<(String, Duration)> {
        self.jobs
            .iter()
            .map(|j| (format!("{:?}: {}", j.target, j.key.describe()), j.started.elapsed()))
            .chain(self.probe_job.as_ref().map(|(k, _)| (format!("probe: {}", k.describe()), Duration::ZERO)))
            .collect()
    }

    fn with_view_needs(&self, mut s: RenderSettings) -> RenderSettings {
        let (w, h) = self.wanted_resolution();
        s.width = w;
        s.height = h;
        s.aovs = if self.view.record_all_aovs {
            Aov::ALL.to_vec()
        } else if self.view.layer.from_main_accumulation() {
            Vec::new()
        } else {
            vec![self.view.layer]
        };
        s
    }

    /// Brings one renderer towards `wanted`: at once if its variant is compiled, otherwise
    /// after a background build. Returns whether it reset.
    fn apply(
        renderer: &mut Renderer,
        wanted: &RenderSettings,
        target: BuildTarget,
        jobs: &mut Vec<Job>,
        failed: &HashSet<VariantKey>,
        error: &mut Option<String>,
    ) -> bool {
        if renderer.settings() == wanted {
            return false;
        }
        if let Err(e) = wanted.validate() {
            *error = Some(format!("not applied: {e}"));
            return false;
        }
        match renderer.pipeline_build(wanted) {
            Some(build) => {
                let key = build.key().clone();
                if !failed.contains(&key) && !jobs.iter().any(|j| j.target == target && j.key == key) {
                    jobs.push(Job { target, key, started: Instant::now(), handle: spawn(build) });
                }
                false
            }
            None => match renderer.set_settings(wanted.clone()) {
                Ok(()) => true,
                Err(e) => {
                    *error = Some(format!("not applied: {e}"));
                    false
                }
            },
        }
    }

    fn poll_jobs(&mut self) -> Result<(), RenderError> {
        let mut i = 0;
        while i < self.jobs.len() {
            if !self.jobs[i].handle.is_finished() {
                i += 1;
                continue;
            }
            let job = self.jobs.swap_remove(i);
            let result = job
                .handle
                .join()
                .unwrap_or_else(|_| Err(RenderError::Settings("the shader build thread panicked".into())));
            match result {
                Ok(built) => {
                    let renderer = match job.target {
                        BuildTarget::A => Some(&mut self.a),
                        BuildTarget::B => self.b.as_mut(),
                        BuildTarget::Racer(id) => {
                            self.race.racers.iter_mut().find(|r| r.id == id).and_then(|r| r.renderer.as_mut())
                        }
                        BuildTarget::Preview => self.preview.as_mut(),
                    };
                    if let Some(r) = renderer {
                        let reload = built.reload;
                        if r.install_pipeline(built)? && reload {
                            // A reload resets accumulation: curves and probe start again; the
                            // preview and the racers are made again from A's new sources.
                            if job.target == BuildTarget::A {
                                self.preview = None;
                                self.race.racers.iter_mut().for_each(|r| r.renderer = None);
                            }
                            self.epoch += 1;
                            match job.target {
                                BuildTarget::A => self.curve_a = None,
                                BuildTarget::B => self.curve_b = None,
                                BuildTarget::Racer(id) => {
                                    self.race.racers.iter_mut().filter(|r| r.id == id).for_each(Racer::reset_curve)
                                }
                                BuildTarget::Preview => {}
                            }
                            self.message = Some("shaders reloaded".into());
                        }
                    }
                    self.error = None;
                }
                Err(e) => {
                    self.failed.insert(job.key);
                    self.error = Some(format!("shader variant failed; the last good pipeline keeps running:\n{e}"));
                }
            }
        }
        if let Some((_, handle)) = &self.probe_job {
            if handle.is_finished() {
                let (_, handle) = self.probe_job.take().expect("checked");
                match handle.join() {
                    Ok(Ok(built)) => {
                        self.a.install_pipeline(built)?;
                    }
                    Ok(Err(e)) => self.error = Some(format!("probe variant failed: {e}")),
                    Err(_) => self.error = Some("the probe build thread panicked".into()),
                }
            }
        }
        Ok(())
    }

    fn check_shader_folder(&mut self) {
        let Some(w) = &mut self.watch else { return };
        if w.last_check.elapsed() < Duration::from_millis(500) {
            return;
        }
        w.last_check = Instant::now();
        let now = fingerprint(&w.dir);
        if now == w.fingerprint {
            return;
        }
        w.fingerprint = now;
        match ShaderSources::from_dir(&w.dir) {
            Ok(sources) => {
                self.failed.clear();
                self.jobs.push(Job {
                    target: BuildTarget::A,
                    key: self.a.reload_build(sources.clone()).key().clone(),
                    started: Instant::now(),
                    handle: spawn(self.a.reload_build(sources.clone())),
                });
                if let Some(b) = &self.b {
                    self.jobs.push(Job {
                        target: BuildTarget::B,
                        key: b.reload_build(sources.clone()).key().clone(),
                        started: Instant::now(),
                        handle: spawn(b.reload_build(sources)),
                    });
                }
                self.message = Some(format!("{} changed: recompiling", w.dir.display()));
            }
            Err(e) => self.error = Some(e.to_string()),
        }
    }

    /// Applies what the overlay asks for, renders one frame's work, refreshes the probe.
    /// `render_budget`: how long the passes of this frame may take together.
    pub fn step(&mut self, render_budget: Duration) -> Result<StepReport, RenderError> {
        self.poll_jobs()?;
        self.check_shader_folder();
        // Compare mode on or off.
        if self.comparing() && self.b.is_none() {
            let wanted = self.with_view_needs(self.wanted_b.clone());
            self.b = Some(self.a.sharing(self.a.settings().clone())?);
            let b = self.b.as_mut().expect("made above");
            Self::apply(b, &wanted, BuildTarget::B, &mut self.jobs, &self.failed, &mut self.error);
            self.curve_b = None;
        } else if !self.comparing() && self.b.is_some() {
            self.b = None;
            self.ratio = None;
            self.jobs.retain(|j| j.target != BuildTarget::B);
        }
        let wanted_a = self.with_view_needs(self.wanted_a.clone());
        let wanted_b = self.with_view_needs(self.wanted_b.clone());
        let mut reset =
            Self::apply(&mut self.a, &wanted_a, BuildTarget::A, &mut self.jobs, &self.failed, &mut self.error);
        let mut reset_b = false;
        if let Some(b) = self.b.as_mut() {
            reset_b = Self::apply(b, &wanted_b, BuildTarget::B, &mut self.jobs, &self.failed, &mut self.error);
        }
        let camera = self.camera.camera.clone();
        if self.a.camera() != &camera {
            match self.a.set_camera(camera.clone()) {
                Ok(()) => reset = true,
                Err(e) => {
                    self.error = Some(e.to_string());
                    self.camera.camera = self.a.camera().clone();
                }
            }
        }
        if let Some(b) = self.b.as_mut() {
            if b.camera() != self.a.camera() {
                b.set_camera(self.a.camera().clone())?;
                reset_b = true;
            }
        }
        if reset {
            self.curve_a = None;
        }
        if reset_b {
            self.curve_b = None;
        }
        if reset || reset_b {
            self.epoch += 1;
            self.ratio = None;
        }
        if reset {
            self.view_started = Instant::now();
            self.first_full_frame = None;
        }
        // A race renders once every racer runs its own variant (all start together); until
        // then A goes on.
        if self.race.running && self.prepare_race()? {
            let start = Instant::now();
            let rendered = self.step_race(render_budget)?;
            return Ok(StepReport { rendered, render_time: start.elapsed() });
        }

        // Render: the budget is shared by A and B (and the preview, while it shows).
        let start = Instant::now();
        let mut rendered = self.step_preview(render_budget)?;
        let share = if self.b.is_some() { render_budget / 2 } else { render_budget };
        let work = self.budget_a.plan(self.a.settings().width, self.a.settings().height, share);
        if let Some(r) = self.a.render_rows(work.rows, work.samples)? {
            self.budget_a.record(r.pixel_samples, r.wall.as_secs_f64());
            self.stats_a.record(r.gpu, r.wall);
            rendered = true;
        }
        if let Some(b) = self.b.as_mut() {
            let work = self.budget_b.plan(b.settings().width, b.settings().height, share);
            if let Some(r) = b.render_rows(work.rows, work.samples)? {
                self.budget_b.record(r.pixel_samples, r.wall.as_secs_f64());
                self.stats_b.record(r.gpu, r.wall);
                rendered = true;
            }
        }
        if self.first_full_frame.is_none() && self.a.totals().spp > 0 {
            self.first_full_frame = Some(self.view_started.elapsed());
        }
        let render_time = start.elapsed();
        self.refresh_probe()?;
        Ok(StepReport { rendered, render_time })
    }

    /// Whether the preview stands in for A: A's first sample of this view is not complete,
    /// beauty is shown, nothing is compared, and A is larger than the preview would be.
    fn wants_preview(&self) -> bool {
        let s = self.a.settings();
        self.a.totals().spp == 0
            && self.view.layer == Aov::Beauty
            && !self.comparing()
            && s.width.min(s.height) >= 2 * PREVIEW_DIVISOR
    }

    /// The preview renderer showing, if it does (see [`Inspector::wants_preview`]).
    pub fn preview(&self) -> Option<&Renderer> {
        self.preview.as_ref().filter(|p| self.wants_preview() && p.totals().spp > 0)
    }

    /// Renders the preview while A's first sample is under way: a whole sample of the small
    /// image in this frame, whatever it costs (it is 1/64 of A's pixels), then more samples
    /// within a quarter of the budget.
    fn step_preview(&mut self, render_budget: Duration) -> Result<bool, RenderError> {
        if !self.wants_preview() {
            return Ok(false);
        }
        let s = self.a.settings();
        let wanted = RenderSettings {
            width: s.width / PREVIEW_DIVISOR,
            height: s.height / PREVIEW_DIVISOR,
            aovs: Vec::new(),
            light_stats: false,
            error_estimate: false,
            ..s.clone()
        };
        // A has the variant (the usual case: the preview follows A): share it rather than
        // compile it again.
        let a_has_it = self.a.pipeline_build(&wanted).is_none();
        if a_has_it && self.preview.as_ref().is_some_and(|p| p.pipeline_build(&wanted).is_some()) {
            self.preview = Some(self.a.sharing(wanted.clone())?);
            self.jobs.retain(|j| j.target != BuildTarget::Preview);
        }
        match self.preview.as_mut() {
            None if a_has_it => self.preview = Some(self.a.sharing(wanted.clone())?),
            None => {
                // A's variant without AOVs may not be compiled: make it at A's settings and
                // 1×1 (A's variant, tiny buffers), then move it in the background.
                let tiny = RenderSettings { width: 1, height: 1, ..s.clone() };
                self.preview = Some(self.a.sharing(tiny)?);
                self.preview_budget = FrameBudget::new();
            }
            Some(p) if p.camera() != self.a.camera() => p.set_camera(self.a.camera().clone())?,
            Some(_) => {}
        }
        let p = self.preview.as_mut().expect("made above");
        Self::apply(p, &wanted, BuildTarget::Preview, &mut self.jobs, &self.failed, &mut self.error);
        if p.settings() != &wanted {
            return Ok(false); // its variant is compiling
        }
        let work = if p.totals().spp == 0 {
            super::budget::Work { rows: wanted.height, samples: 1 }
        } else {
            self.preview_budget.plan(wanted.width, wanted.height, render_budget / 4)
        };
        let Some(r) = p.render_rows(work.rows, work.samples)? else { return Ok(false) };
        self.preview_budget.record(r.pixel_samples, r.wall.as_secs_f64());
        if self.first_full_frame.is_none() && p.totals().spp > 0 {
            self.first_full_frame = Some(self.view_started.elapsed());
        }
        Ok(true)
    }

    /// What the race's racers render: their settings at the view's size, with the error
    /// estimate (the relMSE when no reference fits) and no AOVs.
    fn race_settings(&self, racer: &Racer) -> RenderSettings {
        let mut s = self.with_view_needs(racer.settings.clone());
        s.aovs = Vec::new();
        s.light_stats = false;
        s.error_estimate = true;
        s
    }

    /// Adds a configuration to the race (rendered once the race starts, or at once while it
    /// runs).
    pub fn add_racer(&mut self, label: String, settings: RenderSettings) {
        let id = self.race.next_id;
        self.race.next_id += 1;
        self.race.racers.push(Racer::new(id, label, settings));
        self.race.leader = None;
    }

    /// Adds A's wanted settings, labelled as the relMSE curves label them.
    pub fn add_current_to_race(&mut self) {
        let label = Self::config_label(&self.wanted_a);
        let n =
            self.race.racers.iter().filter(|r| r.label == label || r.label.starts_with(&format!("{label} ("))).count();
        let label = if n == 0 { label } else { format!("{label} ({})", n + 1) };
        self.add_racer(label, self.wanted_a.clone());
    }

    pub fn remove_racer(&mut self, id: u64) {
        self.race.racers.retain(|r| r.id != id);
        self.jobs.retain(|j| j.target != BuildTarget::Racer(id));
        self.race.leader = None;
    }

    /// Starts (or restarts) the race: every racer from its first sample.
    pub fn start_race(&mut self) -> Result<(), RenderError> {
        for r in &mut self.race.racers {
            r.renderer = None;
            r.budget = FrameBudget::new();
            r.reset_curve();
        }
        self.race.leader = None;
        self.race.running = true;
        Ok(())
    }

    /// Stops the race (A and B render again; the racers' curves stay shown).
    pub fn stop_race(&mut self) {
        self.race.running = false;
        for r in &mut self.race.racers {
            r.renderer = None;
        }
        self.jobs.retain(|j| !matches!(j.target, BuildTarget::Racer(_)));
    }

    /// Makes the leader's settings A's (they apply once compiled) and stops the race.
    pub fn use_race_winner(&mut self) -> Option<String> {
        let leader = self.race.leader.as_ref()?;
        let racer = self.race.racers.get(leader.index)?;
        let label = racer.label.clone();
        self.wanted_a = RenderSettings {
            error_estimate: self.wanted_a.error_estimate,
            aovs: self.wanted_a.aovs.clone(),
            light_stats: self.wanted_a.light_stats,
            ..racer.settings.clone()
        };
        self.stop_race();
        self.message = Some(format!("now rendering the race's winner: {label}"));
        Some(label)
    }

    /// The renderer the image area shows: the race's leader, the preview, or A.
    pub fn displayed(&self) -> &Renderer {
        if self.race.running {
            if let Some(r) = self.race.shown().and_then(|r| r.renderer.as_ref()) {
                return r;
            }
        }
        self.preview().unwrap_or(&self.a)
    }

    /// Brings each racer to its settings (compiled in the background) and the view's camera.
    /// Returns whether every racer is ready.
    fn prepare_race(&mut self) -> Result<bool, RenderError> {
        let wanted: Vec<RenderSettings> = self.race.racers.iter().map(|r| self.race_settings(r)).collect();
        for (racer, wanted) in self.race.racers.iter_mut().zip(&wanted) {
            if racer.renderer.is_none() {
                // A's variant at 1×1 (compiled, tiny buffers); its own variant builds below.
                let tiny = RenderSettings { width: 1, height: 1, ..self.a.settings().clone() };
                racer.renderer = Some(self.a.sharing(tiny)?);
            }
            let r = racer.renderer.as_mut().expect("made above");
            let mut reset =
                Self::apply(r, wanted, BuildTarget::Racer(racer.id), &mut self.jobs, &self.failed, &mut self.error);
            if r.camera() != self.a.camera() {
                r.set_camera(self.a.camera().clone())?;
                reset = true;
            }
            if reset {
                racer.reset_curve();
                self.race.leader = None;
            }
        }
        Ok(self.race.racers.iter().zip(&wanted).all(|(r, w)| r.ready(w)))
    }

    /// One frame of the race: the racer furthest behind in device time renders for the
    /// frame's whole budget.
    fn step_race(&mut self, render_budget: Duration) -> Result<bool, RenderError> {
        let wanted: Vec<RenderSettings> = self.race.racers.iter().map(|r| self.race_settings(r)).collect();
        let state: Vec<(f64, bool)> = self
            .race
            .racers
            .iter()
            .zip(&wanted)
            .map(|(r, w)| (r.device_seconds(), r.ready(w) && r.renderer.as_ref().is_some_and(|x| !x.is_complete())))
            .collect();
        let Some(i) = race::next_racer(&state) else { return Ok(false) };
        let racer = &mut self.race.racers[i];
        let r = racer.renderer.as_mut().expect("ready");
        let work = racer.budget.plan(r.settings().width, r.settings().height, render_budget);
        let Some(pass) = r.render_rows(work.rows, work.samples)? else { return Ok(false) };
        racer.budget.record(pass.pixel_samples, pass.wall.as_secs_f64());
        Ok(true)
    }

    /// The race's relMSE (against the reference where it fits the view, else each render's
    /// own estimate) added to every racer's curve, and the leader at equal device time.
    fn update_race_stats(&mut self) -> Result<(), RenderError> {
        let same_view = self.a.camera() == &self.initial_camera;
        let reference = self.reference.as_ref().map(|(_, image)| image).filter(|_| same_view);
        let mut source = ErrorSource::Estimate;
        for racer in &mut self.race.racers {
            let Some(r) = racer.renderer.as_ref() else { continue };
            if r.totals().spp < 2 {
                continue; // the estimate needs both halves in every pixel
            }
            let fits = reference.filter(|i| (i.width, i.height) == (r.settings().width, r.settings().height));
            let e = match fits {
                Some(reference) => {
                    source = ErrorSource::Reference;
                    Some(crate::stats::rel_mse(&r.image()?, reference))
                }
                None => r.error_estimate()?.map(|e| e.rel_mse),
            };
            let t = race::device_seconds(r);
            if let Some(e) = e.filter(|e| e.is_finite() && *e > 0.0) {
                if racer.curve.points.last().is_none_or(|p| p.0 < t) {
                    racer.curve.points.push((t, e));
                }
            }
        }
        self.race.source = Some(source);
        let curves: Vec<&Curve> = self.race.racers.iter().map(|r| &r.curve).collect();
        self.race.leader = race::leader(&curves);
        Ok(())
    }

    /// Whether there is anything left to do without input (render, compile, watch).
    pub fn busy(&self) -> bool {
        self.race.running
            || !self.a.is_complete()
            || self.b.as_ref().is_some_and(|b| !b.is_complete())
            || !self.jobs.is_empty()
            || self.probe_job.is_some()
            || self.a.settings() != &self.with_view_needs(self.wanted_a.clone())
    }

    /// Statistics are due: `STATS_INTERVAL` after the last, or four times as long as the last
    /// took (reading back several large images — a race's — must not take most of the time).
    pub fn wants_stats(&self) -> bool {
        self.last_stats.is_none_or(|t| t.elapsed() >= STATS_INTERVAL.max(self.stats_cost * 4))
    }

    fn config_label(s: &RenderSettings) -> String {
        format!(
            "{} · {} · {} · {} · {} bounces{}",
            s.integrator.name(),
            crate::cli::keys::value_name(s.light_sampler),
            crate::cli::keys::value_name(s.triangle_sampling),
            crate::cli::keys::value_name(s.mis_heuristic),
            s.max_bounces,
            if s.debug_light_pdf_scale != 1.0 {
                format!(" · pdf×{}", s.debug_light_pdf_scale)
            } else {
                String::new()
            }
        )
    }

    fn record_curve(curves: &mut Vec<Curve>, slot: &mut Option<usize>, r: &Renderer, e: f64) {
        let i = *slot.get_or_insert_with(|| {
            let base = Self::config_label(r.settings());
            let n = curves.iter().filter(|c| c.label == base || c.label.starts_with(&format!("{base} ("))).count();
            let label = if n == 0 { base } else { format!("{base} ({})", n + 1) };
            curves.push(Curve { label, points: Vec::new() });
            curves.len() - 1
        });
        let t = r.totals().render_time.as_secs_f64();
        if t > 0.0 && e > 0.0 {
            curves[i].points.push((t, e));
        }
    }

    /// Reads back what the statistics need (a few times a second, see `STATS_INTERVAL`):
    /// relMSE against the reference, the A/B ratio, the probed pixel's AOVs. The display
    /// range comes from the display pass (`set_range`).
    pub fn update_stats(&mut self) -> Result<(), RenderError> {
        let started = Instant::now();
        self.update_stats_now()?;
        self.stats_cost = started.elapsed();
        self.last_stats = Some(Instant::now());
        Ok(())
    }

    fn update_stats_now(&mut self) -> Result<(), RenderError> {
        if self.race.running {
            self.update_race_stats()?;
        }
        let same_view = self.a.camera() == &self.initial_camera;
        if let Some((_, reference)) = &self.reference {
            let fits = |r: &Renderer| (r.settings().width, r.settings().height) == (reference.width, reference.height);
            if fits(&self.a) && self.a.totals().spp > 0 && same_view {
                let e = crate::stats::rel_mse(&self.a.image()?, reference);
                self.rel_mse = Some(e);
                Self::record_curve(&mut self.curves, &mut self.curve_a, &self.a, e);
            } else {
                self.rel_mse = None;
            }
            if let Some(b) = &self.b {
                if fits(b) && b.totals().spp > 0 && same_view {
                    let e = crate::stats::rel_mse(&b.image()?, reference);
                    self.rel_mse_b = Some(e);
                    Self::record_curve(&mut self.curves, &mut self.curve_b, b, e);
                }
            }
        }
        if let Some(b) = &self.b {
            let same_size =
                (b.settings().width, b.settings().height) == (self.a.settings().width, self.a.settings().height);
            self.ratio = if same_size && self.a.totals().pixel_samples > 0 && b.totals().pixel_samples > 0 {
                let (ma, ea) = self.a.mean_and_error()?;
                let (mb, eb) = b.mean_and_error()?;
                crate::stats::ratio_with_error(&ma, &ea, &mb, &eb)
            } else {
                None
            };
        }
        if let Some((x, y)) = self.probe_pixel {
            self.pixel_aovs = self.a.pixel_aovs(x, y)?;
        }
        Ok(())
    }

    pub fn set_range(&mut self, range: (f32, f32)) {
        self.range = range;
    }

    /// Probes `pixel` (render pixels) from now on: refreshed whenever the configuration changes.
    pub fn set_probe(&mut self, pixel: Option<(u32, u32)>) {
        self.probe_pixel = pixel;
        self.probe = None;
        self.probe_epoch = u64::MAX;
    }

    fn refresh_probe(&mut self) -> Result<(), RenderError> {
        let Some((x, y)) = self.probe_pixel else { return Ok(()) };
        if self.probe_epoch == self.epoch || self.probe_job.is_some() {
            return Ok(());
        }
        if let Some(build) = self.a.probe_pipeline_build() {
            let key = build.key().clone();
            if !self.failed.contains(&key) {
                self.probe_job = Some((key, spawn(build)));
            }
            return Ok(());
        }
        self.probe_now(x, y)
    }

    /// Probes now, compiling the probe variant here if needed (headless runs).
    pub fn probe_now(&mut self, x: u32, y: u32) -> Result<(), RenderError> {
        let (w, h) = (self.a.settings().width, self.a.settings().height);
        let (x, y) = (x.min(w - 1), y.min(h - 1));
        let request = ProbeRequest { detail_samples: self.probe_detail_samples, ..ProbeRequest::at(x, y) };
        self.probe = Some(self.a.probe(&request)?);
        self.pixel_aovs = self.a.pixel_aovs(x, y)?;
        self.probe_epoch = self.epoch;
        Ok(())
    }

    /// Waits for every background build and applies what it can (before a headless exit).
    pub fn finish_jobs(&mut self) -> Result<(), RenderError> {
        while !self.jobs.is_empty() || self.probe_job.is_some() {
            std::thread::sleep(Duration::from_millis(5));
            self.poll_jobs()?;
        }
        Ok(())
    }

    /// The display parameters of the current view (the viewport is filled in by the caller).
    pub fn display_params(&self, encode_srgb: bool) -> GpuDisplayParams {
        let shown = self.displayed();
        let settings = shown.settings();
        let (_, _, slots) = shown.accumulation_addresses();
        let mut layer = self.view.layer;
        let slot = slots.iter().find(|(a, _)| *a == layer).map(|s| s.1);
        if !layer.from_main_accumulation() && slot.is_none() {
            layer = Aov::Beauty; // not compiled in yet: the build for it is under way
        }
        let (display_layer, normalization) = match layer {
            Aov::Beauty => (DISPLAY_LAYER_BEAUTY, DISPLAY_NORM_PER_SAMPLE),
            Aov::Variance => (DISPLAY_LAYER_VARIANCE, DISPLAY_NORM_PER_SAMPLE),
            Aov::Spp => (DISPLAY_LAYER_SPP, DISPLAY_NORM_PER_SAMPLE),
            Aov::NanInf => (DISPLAY_LAYER_NAN_INF, DISPLAY_NORM_PER_SAMPLE),
            other => (
                DISPLAY_LAYER_AOV,
                match other.normalization() {
                    Normalization::PerSample => DISPLAY_NORM_PER_SAMPLE,
                    Normalization::PerEvent => DISPLAY_NORM_PER_EVENT,
                    Normalization::FirstSample => DISPLAY_NORM_FIRST_SAMPLE,
                    Normalization::ClassFractions => DISPLAY_NORM_CLASS_FRACTIONS,
                },
            ),
        };
        let mapping = self.mapping_of(layer);
        let compare = match (self.view.compare, self.b.is_some() && !self.race.running) {
            (CompareMode::Split, true) => DISPLAY_COMPARE_SPLIT,
            (CompareMode::Difference, true) => DISPLAY_COMPARE_DIFFERENCE,
            _ => DISPLAY_COMPARE_OFF,
        };
        let (range_min, range_max) = if compare == DISPLAY_COMPARE_DIFFERENCE {
            (0.0, self.view.difference_range.unwrap_or(self.range.1))
        } else {
            self.range
        };
        GpuDisplayParams {
            accumulation_a: 0,
            aov_a: 0,
            accumulation_b: 0,
            aov_b: 0,
            viewport_origin: [0.0; 2],
            viewport_size: [1.0; 2],
            image_size: [settings.width, settings.height],
            layer: display_layer,
            aov_slot: slot.unwrap_or(0),
            aov_count: slots.len().max(1) as u32,
            normalization,
            mapping,
            exposure: 2f32.powf(self.view.exposure_ev),
            range_min,
            range_max,
            compare,
            split: self.view.split,
            nan_highlight: self.view.nan_highlight as u32,
            encode_srgb: encode_srgb as u32,
            _reserved: [0; 2],
        }
    }

    /// The colour mapping `layer` gets under the view's mapping setting.
    pub fn mapping_of(&self, layer: Aov) -> u32 {
        let radiance = matches!(layer, Aov::Beauty)
            || layer.normalization() == Normalization::PerSample
                && !matches!(layer, Aov::Spp | Aov::NanInf | Aov::Variance | Aov::LightId);
        match self.view.mapping {
            Mapping::FalseColour => DISPLAY_MAP_FALSE_COLOUR,
            Mapping::Tonemap => DISPLAY_MAP_TONEMAP,
            Mapping::Auto if layer == Aov::Normal => DISPLAY_MAP_NORMAL,
            Mapping::Auto if is_colour_layer(layer) => DISPLAY_MAP_COLOUR,
            Mapping::Auto if radiance => DISPLAY_MAP_TONEMAP,
            Mapping::Auto => DISPLAY_MAP_FALSE_COLOUR,
        }
    }

    fn next_path(&mut self, suffix: &str) -> PathBuf {
        self.saves += 1;
        let s = self.a.settings();
        self.out_dir.join(format!(
            "{}-{}-{}spp-{}{suffix}",
            self.scene.name,
            s.integrator.name().replace('+', "_"),
            self.a.totals().spp,
            self.saves
        ))
    }

    /// Saves beauty and every recorded AOV of A as one EXR.
    pub fn save_exr(&mut self) -> Result<PathBuf, String> {
        let path = self.next_path(".exr");
        let image = self.a.image().map_err(|e| e.to_string())?;
        let layers = self.a.aov_layers().map_err(|e| e.to_string())?;
        crate::output::write_exr_with_aovs(&path, &image, &layers).map_err(|e| e.to_string())?;
        Ok(path)
    }

    /// Writes A's settings and camera as a settings file.
    pub fn save_settings(&mut self) -> Result<PathBuf, String> {
        let path = self.next_path("-settings.toml");
        let text = crate::cli::keys::settings_toml(self.a.settings(), self.a.camera());
        crate::output::write_atomically(&path, |tmp| std::fs::write(tmp, text).map_err(|e| e.to_string()))
            .map_err(|e| e.to_string())?;
        Ok(path)
    }

    /// Where the next screenshot goes.
    pub fn screenshot_path(&mut self) -> PathBuf {
        self.next_path("-screenshot.png")
    }

    /// The `neelab render` line that reproduces A's image headlessly.
    pub fn command_line(&self) -> String {
        crate::cli::keys::render_command_line(&self.scene.source, self.a.settings(), self.a.camera())
    }
}
