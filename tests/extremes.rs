//! A generator of extreme-but-valid scenes with closed-form answers (issue 24), so that the
//! next class of numerical failure is found by these tests rather than by a user. Every scene
//! is drawn from a seed: a scale of 1e-9…1e9, a random rotation, a translation up to 1e12
//! (kept within what the files' f64 coordinates and f32 near the lights resolve), radiance
//! over 1e-15…1e18 (light powers over about 1e-33…1e36, and a hidden light beyond f32's power
//! range), and one of these families:
//!
//! - **lamp over a huge ground**: a ground of ±1e1…1e9 heights built as a fan around the
//!   vertex under the lamp (point or area light); the hit points' per-term error bound;
//! - **light in or near a surface**: a point light on a floor (within rounding), just above
//!   it, just below it, just behind a wall; an area light touching the wall just above the
//!   floor (the shadow ray's end, the light moved off the surface it lies in);
//! - **powers beyond f32**: two lights above a floor and one up to 3e38 below it (whose power
//!   4π·I is infinite in f32), or three of similar power (the tree's power scaling);
//! - **coincident and degenerate lights**: many point lights at one point, zero-area and
//!   sliver emitters;
//! - **glass of η = 1**, which must vanish for BSDF sampling (`nee` leaves light behind glass
//!   out by design: docs/benchmarks/notebook-2026-12.md, "Glass").
//!
//! Each scene is rendered under `bsdf`, `nee`, `mis` × uniform/power/tree/ReSTIR × area/solid
//! angle (where the choice exists) and compared with its exact value at the pixel the tiny
//! camera looks at, computed in f64 from the light list the renderer uses (so a light moved off
//! a surface is judged where it is). Tolerance: a Šidák z threshold on the render's own
//! standard error, plus the f32 rounding of the coordinates near the light (16 u × their size
//! over the distance). Zero where nothing can arrive is checked exactly. Samplers whose pmf
//! gives a visible light almost nothing (power, beside a light 1e3 brighter that cannot light
//! the pixel) are skipped there: they are unbiased, but a finite run cannot show it.
//!
//! A planted error in each class of issue 24 fails the same checks: the hit points' bound
//! taken from the largest vertex (`hit.glsl` edited), a light left in the surface it lies in,
//! the tree's powers in f32 unscaled.
mod common;

use common::*;
use glam::{DQuat, DVec3};
use neelab::lights::{Light, LightList, LightSamplerKind, PowerScale};
use neelab::render::{Integrator, RenderSettings, Renderer, TriangleSampling};
use neelab::scene::{ObjWriter, Scene};
use neelab::shaders::ShaderSources;
use std::f64::consts::PI;
use std::path::Path;

/// splitmix64: the generator's own random numbers (fixed seeds).
struct Random(u64);

impl Random {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    /// 10^U(lo, hi).
    fn decades(&mut self, lo: f64, hi: f64) -> f64 {
        10f64.powf(self.range(lo, hi))
    }
    fn pick(&mut self, n: usize) -> usize {
        ((self.next() * n as f64) as usize).min(n - 1)
    }
}

/// Where the canonical scene (unit scale, at the origin) is put: p ↦ s·R·p + t.
#[derive(Debug, Clone, Copy)]
struct Placement {
    scale: f64,
    rotation: DQuat,
    offset: DVec3,
}

impl Placement {
    fn random(r: &mut Random) -> Placement {
        let scale = r.decades(-9.0, 9.0);
        let axis = DVec3::new(r.range(-1.0, 1.0), r.range(-1.0, 1.0), r.range(-1.0, 1.0)).normalize_or(DVec3::Y);
        let rotation = DQuat::from_axis_angle(axis, r.range(0.0, 2.0 * PI));
        // Up to 1e12 from the origin, but within 1e9 scene sizes: beyond that the files' f64
        // coordinates no longer hold the scene to 1e-6 of its size (docs/next-event-estimation.md, "Precision").
        let distance = if r.next() < 0.25 { 0.0 } else { r.decades(0.0, 12.0).min(scale * 1e9) };
        let dir = DVec3::new(r.range(-1.0, 1.0), r.range(-1.0, 1.0), r.range(-1.0, 1.0)).normalize_or(DVec3::X);
        Placement { scale, rotation, offset: dir * distance }
    }
    fn point(&self, p: [f64; 3]) -> [f64; 3] {
        (self.rotation * DVec3::from_array(p) * self.scale + self.offset).to_array()
    }
    fn direction(&self, d: [f64; 3]) -> [f64; 3] {
        (self.rotation * DVec3::from_array(d)).to_array()
    }
}

/// A canonical scene being written: OBJ objects, MTL, TOML lights and camera.
struct Builder {
    place: Placement,
    obj: ObjWriter,
    mtl: String,
    lights: String,
    /// The radiance unit: every emission and intensity is multiplied by it.
    unit: f64,
}

fn v3(p: [f64; 3]) -> String {
    format!("[{:e}, {:e}, {:e}]", p[0], p[1], p[2])
}

impl Builder {
    fn new(place: Placement, unit: f64) -> Builder {
        Builder { place, obj: ObjWriter::precise(), mtl: String::new(), lights: String::new(), unit }
    }
    fn material(&mut self, name: &str, text: &str) {
        self.mtl.push_str(&format!("newmtl {name}\n{text}\n"));
    }
    fn emitter_material(&mut self, name: &str, radiance: f64) {
        let le = radiance * self.unit;
        self.material(name, &format!("Kd 0 0 0\nKe {le:e} {le:e} {le:e}"));
    }
    fn quad(&mut self, name: &str, material: &str, p: [[f64; 3]; 4], normal: [f64; 3]) {
        self.obj.object(name, material);
        let p = p.map(|q| self.place.point(q));
        self.obj.quad(p, self.place.direction(normal));
    }
    fn triangle(&mut self, name: &str, material: &str, p: [[f64; 3]; 3]) {
        self.obj.object(name, material);
        self.obj.triangle(p.map(|q| self.place.point(q)));
    }
    /// A point light of canonical intensity `i` (world intensity i·unit·s², so the irradiance
    /// it gives is the canonical one times the unit at every scale).
    fn point_light(&mut self, at: [f64; 3], i: f64) {
        let i = i * self.unit * self.place.scale * self.place.scale;
        self.lights.push_str(&format!(
            "[[light]]\ntype = \"point\"\nposition = {}\nintensity = [{i:e}, {i:e}, {i:e}]\n",
            v3(self.place.point(at))
        ));
    }
    /// Writes the files; the camera looks at `target` from `eye` (canonical), `up` canonical.
    /// `None` where the scene does not load (a camera whose `from` and `to` round to one point:
    /// the placement was too far out for the scene's scale).
    fn finish(mut self, dir: &Path, eye: [f64; 3], target: [f64; 3], up: [f64; 3]) -> Option<Scene> {
        // The camera's view is tiny: its pixels all see the target's neighbourhood, where the
        // exact value is the target's to second order.
        let toml = format!(
            "[camera]\nfrom = {}\nto = {}\nup = {}\nvfov = 0.02\n[[mesh]]\npath = \"x.obj\"\n{}",
            v3(self.place.point(eye)),
            v3(self.place.point(target)),
            v3(self.place.direction(up)),
            self.lights
        );
        write(dir, "x.obj", &std::mem::take(&mut self.obj).finish("", "x.mtl"));
        write(dir, "x.mtl", &self.mtl);
        Scene::load(&write(dir, "x.toml", &toml)).ok()
    }
}

/// What arrives at the shading point.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Expect {
    /// Direct light from the light list's lights (those not hidden by construction).
    Direct,
    /// Nothing can arrive (exactly 0).
    Zero,
}

/// One generated scene and how to judge it.
struct Case {
    name: String,
    scene: Scene,
    /// The canonical shading point's albedo.
    albedo: f64,
    /// Lights of the light list that cannot light the shading point (by construction); all
    /// the others do (`bsdf` sees only the area lights among them).
    hidden: Vec<usize>,
    /// What each integrator should get.
    expect_bsdf: Expect,
    expect_nee: Expect,
    expect_mis: Expect,
    /// Light samplers that a finite run can judge here.
    samplers: Vec<LightSamplerKind>,
    max_bounces: u32,
    /// The family's size parameter (the ground's or floor's half-width).
    size: f64,
}

/// The exact radiance (green) leaving a Lambert point x (normal n, albedo ρ) lit by `lights`.
fn exact_direct(list: &LightList, lit: &[usize], x: DVec3, n: DVec3, albedo: f64, area_only: bool) -> f64 {
    let mut e = 0.0;
    for &i in lit {
        match &list.lights[i] {
            Light::Point { position, intensity } if !area_only => {
                let d = position.as_dvec3() - x;
                let r2 = d.length_squared();
                e += intensity.y as f64 * (n.dot(d) / r2.sqrt()).max(0.0) / r2;
            }
            Light::Triangle { v0, v1, v2, normal, emission, .. } => {
                let v = [v0, v1, v2].map(|p| p.as_dvec3());
                if normal.as_dvec3().dot(x - v[0]) <= 0.0 {
                    continue; // seen from behind: one-sided
                }
                // Lambert's polygon formula: E = Le · ½ Σ θ_i (n · unit(a_i × a_{i+1})).
                let mut psa = 0.0;
                for k in 0..3 {
                    let (a, b) = ((v[k] - x).normalize(), (v[(k + 1) % 3] - x).normalize());
                    let c = a.cross(b);
                    psa += c.length().atan2(a.dot(b)) * n.dot(c.normalize());
                }
                e += emission.y as f64 * (psa / 2.0).abs();
            }
            _ => {}
        }
    }
    albedo / PI * e
}

fn unit(r: &mut Random, scale: f64) -> f64 {
    // Radiance 1e-15…1e18: the per-pixel variance (M2, a sum of squares) holds radiance within
    // about 2^±64 (docs/next-event-estimation.md, "Precision"), and the tolerance is built from it. Point intensities
    // (× s²) stay within f32's normal range. Light powers (radiance × area ∝ s²) span about
    // 1e-33…1e36.
    let lo = (-15f64).max(-36.0 - 2.0 * scale.log10());
    let hi = 18f64.min(36.0 - 2.0 * scale.log10());
    r.decades(lo, hi)
}

const FLOOR: [f64; 3] = [0.0, 1.0, 0.0];

/// A lamp over a ground of ±g built as a fan around the vertex under the lamp.
fn lamp_over_huge_ground(dir: &Path, r: &mut Random, place: Placement) -> Option<Case> {
    let u = unit(r, place.scale);
    let mut b = Builder::new(place, u);
    let g = r.decades(1.0, 9.0);
    b.material("ground", "Kd 0.5 0.5 0.5");
    let ring = [[-g, 0.0, -g], [g, 0.0, -g], [g, 0.0, g], [-g, 0.0, g]];
    for i in 0..4 {
        b.triangle(&format!("g{i}"), "ground", [[0.0, 0.0, 0.0], ring[(i + 1) % 4], ring[i]]);
    }
    let area = r.next() < 0.5;
    if area {
        b.emitter_material("lamp", 2.0);
        let a = r.range(0.3, 0.8);
        b.quad("lamp", "lamp", [[-a, 1.0, -a], [a, 1.0, -a], [a, 1.0, a], [-a, 1.0, a]], [0.0, -1.0, 0.0]);
    } else {
        b.point_light([0.0, 1.0, 0.0], 1.0);
    }
    let (px, pz) = (r.range(-1.0, 1.0), r.range(-1.0, 1.0));
    let scene = b.finish(dir, [px, 0.5, pz], [px, 0.0, pz], [0.0, 0.0, -1.0])?;
    Some(Case {
        name: format!("lamp over a ground of ±{g:.1e} ({}), {place:?}", if area { "area" } else { "point" }),
        scene,
        albedo: 0.5,
        hidden: Vec::new(),
        expect_bsdf: if area { Expect::Direct } else { Expect::Zero },
        expect_nee: Expect::Direct,
        expect_mis: Expect::Direct,
        samplers: ALL_SAMPLERS.to_vec(),
        max_bounces: 1,
        size: g,
    })
}

/// A floor of ±f and a wall at x = −w (y ≥ 0, facing +x); the camera looks at the wall.
/// Variants: a point light on the floor (within its rounding), just above it, just below it,
/// just behind the wall; an area light touching the wall just above the floor.
fn light_near_a_surface(dir: &Path, r: &mut Random, place: Placement) -> Option<Case> {
    let u = unit(r, place.scale);
    let mut b = Builder::new(place, u);
    let (f, w) = (r.decades(0.0, 2.0), r.range(0.05, 1.0));
    b.material("white", "Kd 0.5 0.5 0.5");
    b.quad("floor", "white", [[-f, 0.0, -f], [f, 0.0, -f], [f, 0.0, f], [-f, 0.0, f]], FLOOR);
    b.quad("wall", "white", [[-w, 0.0, -f], [-w, 0.0, f], [-w, 2.0, f], [-w, 2.0, -f]], [1.0, 0.0, 0.0]);
    let (lx, lz) = (r.range(0.0, 0.5), r.range(-0.3, 0.3));
    // Far enough from the surface to be beyond its rounding slab (γ4 × the coordinates there,
    // 2.4e-7 relative): the coordinates are at most the floor's size or, for a scene too near
    // the origin to be rebased (within 64 of its diagonals), the offset.
    let magnitude = f.max(1.0).max((place.offset.length() / place.scale).min(200.0 * f));
    let clear = 1e-5 * magnitude;
    let variant = r.pick(5);
    let (name, expect, area) = match variant {
        0 => {
            b.point_light([lx, 0.0, lz], 1.0);
            ("a point light on the floor", Expect::Direct, false)
        }
        1 => {
            b.point_light([lx, clear, lz], 1.0);
            ("a point light just above the floor", Expect::Direct, false)
        }
        2 => {
            b.point_light([lx, -clear, lz], 1.0);
            ("a point light just below the floor", Expect::Zero, false)
        }
        3 => {
            b.point_light([-w - clear, 0.5, lz], 1.0);
            ("a point light just behind the wall", Expect::Zero, false)
        }
        _ => {
            b.emitter_material("lamp", 3.0);
            let a = r.range(0.1, 0.4);
            let y = clear;
            b.quad("lamp", "lamp", [[-w, y, -a], [-w + a, y, -a], [-w + a, y, a], [-w, y, a]], FLOOR);
            ("an area light touching the wall, just above the floor", Expect::Direct, true)
        }
    };
    let (py, pz) = (r.range(0.2, 0.8) * w.max(0.3), r.range(-0.2, 0.2));
    let scene = b.finish(dir, [-w + 0.5 * w, py, pz], [-w, py, pz], [0.0, 1.0, 0.0])?;
    Some(Case {
        name: format!("{name} (floor ±{f:.1e}, wall at {w:.2}), {place:?}"),
        scene,
        albedo: 0.5,
        hidden: Vec::new(),
        expect_bsdf: if area { Expect::Direct } else { Expect::Zero },
        expect_nee: expect,
        expect_mis: expect,
        samplers: ALL_SAMPLERS.to_vec(),
        max_bounces: 1,
        size: f,
    })
}

/// Two point lights above a floor and one below it, `ratio` times brighter (up to an
/// intensity of 3e38: its power is infinite in f32).
fn powers_beyond_f32(dir: &Path, r: &mut Random, place: Placement) -> Option<Case> {
    // The bright light's world intensity: up to 3e38 (a valid f32 input).
    let s2 = place.scale * place.scale;
    let u = unit(r, place.scale).min(1e-2 * 3e38 / s2);
    let mut b = Builder::new(place, u);
    b.material("white", "Kd 0.5 0.5 0.5");
    b.quad("floor", "white", [[-3.0, 0.0, -3.0], [3.0, 0.0, -3.0], [3.0, 0.0, 3.0], [-3.0, 0.0, 3.0]], FLOOR);
    let max_ratio = 3e38 / (u * s2);
    let ratio = if r.next() < 0.3 { r.range(1.0, 100.0) } else { max_ratio * r.range(0.01, 1.0) };
    b.point_light([0.3, 1.0, 0.2], 1.0);
    b.point_light([-0.4, 1.5, -0.1], 2.0);
    b.point_light([0.0, -1.0, 0.0], ratio);
    let scene = b.finish(dir, [0.0, 0.5, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, -1.0])?;
    // Power (and ReSTIR's power candidates) give the visible lights pmf ~ 1/ratio: fine for a
    // ratio of 100, not testable in a finite run beyond.
    let samplers =
        if ratio <= 100.0 { ALL_SAMPLERS.to_vec() } else { vec![LightSamplerKind::Uniform, LightSamplerKind::Tree] };
    Some(Case {
        name: format!("two lights above a floor, one {ratio:.2e} times brighter below it, {place:?}"),
        scene,
        albedo: 0.5,
        hidden: vec![2],
        expect_bsdf: Expect::Zero,
        expect_nee: Expect::Direct,
        expect_mis: Expect::Direct,
        samplers,
        max_bounces: 1,
        size: 3.0,
    })
}

/// `k` point lights at one point, a zero-area and a sliver emitter beside them.
fn coincident_and_degenerate(dir: &Path, r: &mut Random, place: Placement) -> Option<Case> {
    let u = unit(r, place.scale);
    let mut b = Builder::new(place, u);
    b.material("white", "Kd 0.8 0.8 0.8");
    b.quad("floor", "white", [[-1.0, 0.0, -1.0], [1.0, 0.0, -1.0], [1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]], FLOOR);
    b.emitter_material("lamp", 5.0);
    b.triangle("zero", "lamp", [[0.0, 0.7, 0.0], [0.1, 0.7, 0.0], [0.2, 0.7, 0.0]]);
    b.triangle("sliver", "lamp", [[0.0, 0.8, 0.0], [0.5, 0.8, 0.0], [1.0, 0.8, 1e-9]]);
    let k = 2 + r.pick(60);
    for _ in 0..k {
        b.point_light([0.2, 0.6, -0.1], 0.25);
    }
    let (px, pz) = (r.range(-0.5, 0.5), r.range(-0.5, 0.5));
    let scene = b.finish(dir, [px, 0.3, pz], [px, 0.0, pz], [0.0, 0.0, -1.0])?;
    Some(Case {
        name: format!("{k} coincident point lights, degenerate emitters, {place:?}"),
        scene,
        albedo: 0.8,
        hidden: Vec::new(),
        expect_bsdf: Expect::Zero,
        expect_nee: Expect::Direct,
        expect_mis: Expect::Direct,
        samplers: ALL_SAMPLERS.to_vec(),
        max_bounces: 1,
        size: 1.0,
    })
}

/// An area light over a floor with a pane of glass of η = 1 between them.
fn glass_of_index_one(dir: &Path, r: &mut Random, place: Placement) -> Option<Case> {
    let u = unit(r, place.scale);
    let mut b = Builder::new(place, u);
    b.material("white", "Kd 0.5 0.5 0.5");
    b.material("glass", "Kd 0 0 0\nKs 1 1 1\nTf 1 1 1\nNi 1\nillum 7");
    b.emitter_material("lamp", 1.5);
    b.quad("floor", "white", [[-2.0, 0.0, -2.0], [2.0, 0.0, -2.0], [2.0, 0.0, 2.0], [-2.0, 0.0, 2.0]], FLOOR);
    let a = r.range(0.4, 0.9);
    b.quad("lamp", "lamp", [[-a, 1.0, -a], [a, 1.0, -a], [a, 1.0, a], [-a, 1.0, a]], [0.0, -1.0, 0.0]);
    let normal = if r.next() < 0.5 { [0.0, 1.0, 0.0] } else { [0.0, -1.0, 0.0] };
    b.quad("pane", "glass", [[-3.0, 0.5, -3.0], [3.0, 0.5, -3.0], [3.0, 0.5, 3.0], [-3.0, 0.5, 3.0]], normal);
    let (px, pz) = (r.range(-0.3, 0.3), r.range(-0.3, 0.3));
    let scene = b.finish(dir, [px, 0.25, pz], [px, 0.0, pz], [0.0, 0.0, -1.0])?;
    Some(Case {
        name: format!("an area light seen through glass of η = 1, {place:?}"),
        scene,
        albedo: 0.5,
        hidden: Vec::new(),
        expect_bsdf: Expect::Direct,
        // NEE's shadow rays stop at glass; the light behind it is BSDF sampling's alone.
        expect_nee: Expect::Zero,
        expect_mis: Expect::Direct,
        samplers: ALL_SAMPLERS.to_vec(),
        // The floor's scattering and the pane's: the light is reached after two events.
        max_bounces: 2,
        size: 2.0,
    })
}

/// Independent ReSTIR renders (seeds) per configuration.
const RESTIR_REPLICAS: u32 = 8;

const ALL_SAMPLERS: [LightSamplerKind; 4] =
    [LightSamplerKind::Uniform, LightSamplerKind::Power, LightSamplerKind::Tree, LightSamplerKind::Restir];

type Family = fn(&Path, &mut Random, Placement) -> Option<Case>;
const FAMILIES: [(&str, Family); 5] = [
    ("huge ground", lamp_over_huge_ground),
    ("near a surface", light_near_a_surface),
    ("powers", powers_beyond_f32),
    ("coincident", coincident_and_degenerate),
    ("glass", glass_of_index_one),
];

/// The renders a case is judged by: (integrator, light sampler, triangle sampling, spp).
fn configurations(case: &Case, has_area_light: bool) -> Vec<RenderSettings> {
    let base = |integrator, light_sampler, triangle_sampling, spp| RenderSettings {
        width: 4,
        height: 4,
        spp,
        max_bounces: case.max_bounces,
        integrator,
        light_sampler,
        triangle_sampling,
        ..RenderSettings::default()
    };
    let mut out = vec![base(Integrator::Bsdf, LightSamplerKind::Power, TriangleSampling::Area, 256)];
    for integrator in [Integrator::Nee, Integrator::Mis] {
        for &sampler in &case.samplers {
            let triangle = if has_area_light && sampler != LightSamplerKind::Restir {
                vec![TriangleSampling::Area, TriangleSampling::SolidAngle]
            } else {
                vec![TriangleSampling::Area]
            };
            for t in triangle {
                out.push(base(integrator, sampler, t, if has_area_light { 64 } else { 16 }));
            }
        }
    }
    out
}

/// One check's outcome: Err(description) on failure.
struct Outcome {
    checks: usize,
    failures: Vec<String>,
}

/// Renders every configuration of `case` with `list` and `shaders` (one renderer: the shader
/// variants compile once per case), judging each against the exact value; `z` is the Šidák
/// threshold.
fn judge(case: &Case, list: &LightList, shaders: &ShaderSources, z: f64) -> Outcome {
    let device = device();
    let cam = case.scene.camera_or_default();
    let (x, eye) = (cam.to.as_dvec3(), cam.from.as_dvec3());
    let n = (eye - x).normalize();
    let lit = lit(case, list);
    let has_area = lit.iter().any(|&i| matches!(list.lights[i], Light::Triangle { .. }));
    let mut outcome = Outcome { checks: 0, failures: Vec::new() };
    let configs = configurations(case, has_area);
    let mut renderer =
        Renderer::with_light_list(&device, &case.scene, list, configs[0].clone(), shaders.clone()).unwrap();
    for s in configs {
        let expect = match s.integrator {
            Integrator::Bsdf => case.expect_bsdf,
            Integrator::Nee => case.expect_nee,
            _ => case.expect_mis,
        };
        let exact = match expect {
            Expect::Zero => 0.0,
            Expect::Direct => exact_direct(list, &lit, x, n, case.albedo, s.integrator == Integrator::Bsdf),
        };
        let label =
            format!("{} · {} · {:?} · {:?}", case.name, s.integrator.name(), s.light_sampler, s.triangle_sampling);
        // ReSTIR's samples are correlated over time (its chains) and between pixels (spatial
        // reuse), so its per-pixel variance understates the error: it is judged by
        // independent replicas (seeds 1…R), Student's t on their means.
        let replicas = if s.light_sampler == LightSamplerKind::Restir { RESTIR_REPLICAS } else { 1 };
        let mut means = Vec::new();
        let mut last = None;
        let mut nonfinite = 0;
        for seed in 1..=replicas {
            renderer.set_settings(RenderSettings { seed, ..s.clone() }).unwrap();
            renderer.reset().unwrap();
            while !renderer.is_complete() {
                renderer.render_pass().unwrap();
            }
            let (mean, variance) = renderer.image_with_variance().unwrap();
            let totals = renderer.totals();
            nonfinite += totals.nonfinite_samples;
            let r = Rendered { mean, variance, totals };
            means.push(image_mean_and_error(&r, 1));
            last = Some(r);
        }
        let r = last.unwrap();
        assert_eq!(device.validation_error_count(), 0, "{label}: validation messages");
        outcome.checks += 1;
        if nonfinite > 0 {
            outcome.failures.push(format!("{label}: {nonfinite} non-finite samples"));
            continue;
        }
        let (m, se, z) = if replicas > 1 {
            let values: Vec<f64> = means.iter().map(|(m, _)| *m).collect();
            let (m, se) = neelab::stats::mean_and_standard_error(&values);
            // The same family-wise level as the z threshold, in Student's t with R − 1 dof.
            let p = neelab::stats::two_sided_p(z);
            (m, se, neelab::stats::student_t_two_sided_quantile(p, (replicas - 1) as f64))
        } else {
            (means[0].0, means[0].1, z)
        };
        if expect == Expect::Zero {
            let largest = r.mean.pixels.iter().flatten().fold(0.0f32, |a, &c| a.max(c.abs()));
            if largest != 0.0 || m != 0.0 {
                outcome.failures.push(format!("{label}: {m:e} where nothing can arrive (largest pixel {largest:e})"));
            }
            continue;
        }
        // f32 rounding near the light: 16 u × the coordinates' size there over the distance.
        let rounding = 1e-6 + 16.0 * f32::EPSILON as f64 * 0.5 * coordinate_ratio(case, list);
        let tolerance = z * se + rounding * exact;
        let within = (m - exact).abs() <= tolerance; // false for a NaN
        if !within {
            outcome.failures.push(format!(
                "{label}: {m:e} ± {se:.2e} against exact {exact:e} ({:+.3e} relative, z = {:.1}, rounding allowance {rounding:.1e})",
                m / exact - 1.0,
                (m - exact) / se.max(f64::MIN_POSITIVE)
            ));
        }
    }
    outcome
}

fn light_size(l: &Light) -> f64 {
    match l {
        Light::Point { position, .. } => position.abs().max_element() as f64,
        Light::Triangle { v0, v1, v2, .. } => v0.abs().max(v1.abs()).max(v2.abs()).max_element() as f64,
        _ => 0.0,
    }
}

fn light_distance(l: &Light, x: DVec3) -> f64 {
    match l {
        Light::Point { position, .. } => (position.as_dvec3() - x).length(),
        Light::Triangle { v0, v1, v2, .. } => {
            [v0, v1, v2].iter().map(|v| (v.as_dvec3() - x).length()).fold(f64::INFINITY, f64::min)
        }
        _ => f64::INFINITY,
    }
}

/// The light list's lights that light the shading point.
fn lit(case: &Case, list: &LightList) -> Vec<usize> {
    (0..list.lights.len()).filter(|i| !case.hidden.contains(i)).collect()
}

/// The coordinates' size near the lit point over its distance to the nearest lit light: f32
/// resolves the case's geometry to about u times this.
fn coordinate_ratio(case: &Case, list: &LightList) -> f64 {
    let x = case.scene.camera_or_default().to.as_dvec3();
    let lit: Vec<&Light> = lit(case, list).into_iter().map(|i| &list.lights[i]).collect();
    let size = lit.iter().fold(x.abs().max_element(), |a, l| a.max(light_size(l)));
    let distance = lit.iter().fold(f64::INFINITY, |a, l| a.min(light_distance(l, x)));
    size / distance
}

/// The generated cases: `per_family` scenes of each family from `seed`. A placement whose
/// coordinates near the light are more than 1e4 times its distance (a scene far from the
/// origin but too large to be rebased) is drawn again closer: f32 cannot hold that scene to
/// 1e-3, and an exact value would test nothing.
fn cases(dir: &Path, seed: u64, per_family: usize, families: &[usize]) -> Vec<Case> {
    let mut r = Random(seed);
    let mut out = Vec::new();
    for k in 0..per_family {
        for &f in families {
            let sub = dir.join(format!("{}-{k}", FAMILIES[f].0.replace(' ', "_")));
            std::fs::create_dir_all(&sub).unwrap();
            let mut place = Placement::random(&mut r);
            let case = loop {
                let state = Random(r.0);
                let case = (FAMILIES[f].1)(&sub, &mut r, place);
                if let Some(case) = case.filter(|c| coordinate_ratio(c, &LightList::build(&c.scene)) <= 1e4) {
                    break case;
                }
                assert_ne!(place.offset, DVec3::ZERO, "a scene at the origin must load and be held by f32");
                // The same scene, nearer the origin.
                r = state;
                place.offset *= 1e-3;
                if place.offset.length() < place.scale {
                    place.offset = DVec3::ZERO;
                }
            };
            out.push(case);
        }
    }
    out
}

fn run(cases: &[Case], plant: impl Fn(&Case, &mut LightList), shaders: &ShaderSources) -> (usize, Vec<String>) {
    let total: usize = cases.iter().map(|c| configurations(c, true).len()).sum();
    let z = neelab::stats::sidak_z_threshold(0.01, total);
    let mut checks = 0;
    let mut failures = Vec::new();
    for case in cases {
        let mut list = LightList::build(&case.scene);
        plant(case, &mut list);
        let o = judge(case, &list, shaders, z);
        checks += o.checks;
        failures.extend(o.failures);
    }
    (checks, failures)
}

#[test]
fn generated_extreme_scenes_match_their_exact_values() {
    let dir = tempfile::tempdir().unwrap();
    let all: Vec<usize> = (0..FAMILIES.len()).collect();
    let cases = cases(dir.path(), 24, 4, &all);
    let (checks, failures) = run(&cases, |_, _| {}, &ShaderSources::default());
    assert!(failures.is_empty(), "{} of {checks} checks failed:\n{}", failures.len(), failures.join("\n"));
}

/// The hit points' error bound planted back to γ7 × the largest vertex coordinate: the lamp
/// over a huge ground goes dark.
#[test]
fn a_planted_largest_vertex_bound_fails_the_huge_ground() {
    let dir = tempfile::tempdir().unwrap();
    let shaders_dir = dir.path().join("shaders");
    plant_in_shader_copy(
        &shaders_dir,
        "lib/hit.glsl",
        "    vec3 s = abs(b.x) * a0 + abs(b.y) * a1 + abs(b.z) * a2;",
        "    vec3 s = max(a0, max(a1, a2));",
    );
    // Grounds of ±1e7 and more, where the old bound (γ7 × 1e7 = 4 and up, in lamp heights)
    // moved the hits by more than the lamp's height. (At ±1e5 its 0.1 lamp heights pass
    // unnoticed under a broad area lamp at these sample counts.)
    let cases: Vec<Case> = cases(dir.path(), 24, 16, &[0]).into_iter().filter(|c| c.size >= 1e7).take(3).collect();
    assert!(cases.len() >= 2);
    let (checks, failures) = run(&cases, |_, _| {}, &ShaderSources::from_dir(&shaders_dir).unwrap());
    assert_every_case_caught(&cases, checks, &failures);
}

/// Each case fails at least one of its checks with the plant in place.
fn assert_every_case_caught(cases: &[Case], checks: usize, failures: &[String]) {
    for case in cases {
        assert!(
            failures.iter().any(|f| f.starts_with(&case.name)),
            "the plant went unnoticed in {} ({} of {checks} checks failed)",
            case.name,
            failures.len()
        );
    }
}

/// Lights left in the surface they lie in (the light list's move undone): the wall lit by a
/// light on the floor loses light at random.
#[test]
fn a_planted_light_left_in_its_surface_fails() {
    let dir = tempfile::tempdir().unwrap();
    // Seeds whose "near a surface" scenes put the light on the floor, the class's case.
    let mut on_floor = Vec::new();
    for seed in 100..400 {
        let sub = dir.path().join(format!("s{seed}"));
        std::fs::create_dir_all(&sub).unwrap();
        let mut r = Random(seed);
        let place = Placement::random(&mut r);
        let Some(case) = light_near_a_surface(&sub, &mut r, place) else { continue };
        if case.name.starts_with("a point light on the floor") {
            on_floor.push(case);
        }
        if on_floor.len() == 3 {
            break;
        }
    }
    assert_eq!(on_floor.len(), 3);
    let undo = |case: &Case, list: &mut LightList| {
        for (i, _) in std::mem::take(&mut list.surface_contacts) {
            if let Light::Point { position, .. } = &mut list.lights[i] {
                *position = case.scene.point_lights[i].position;
            }
        }
    };
    let (_, clean) = run(&on_floor, |_, _| {}, &ShaderSources::default());
    assert!(clean.is_empty(), "{clean:?}");
    let (checks, failures) = run(&on_floor, undo, &ShaderSources::default());
    assert_every_case_caught(&on_floor, checks, &failures);
}

/// The tree's powers converted to f32 unscaled: the bright light's power is infinite and the
/// two visible lights lose their share.
#[test]
fn a_planted_unscaled_tree_fails_beyond_f32() {
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<Case> = cases(dir.path(), 24, 6, &[2])
        .into_iter()
        .filter(|c| c.scene.point_lights[2].intensity.y > 1e37)
        .take(2)
        .collect();
    assert!(!cases.is_empty(), "a case beyond f32");
    let plant = |_: &Case, list: &mut LightList| list.tree_power_scale = PowerScale { factor: 1.0, floor: 0.0 };
    let (_, clean) = run(&cases, |_, _| {}, &ShaderSources::default());
    assert!(clean.is_empty(), "{clean:?}");
    let (_, failures) = run(&cases, plant, &ShaderSources::default());
    assert!(failures.iter().any(|f| f.contains("Tree")), "no tree check failed with the plant: {failures:?}");
}
