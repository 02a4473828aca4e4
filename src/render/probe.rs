//! The path probe: one pixel's next samples, vertex by vertex, with every estimator event —
//! the NEE sample (light, selection pmf, light and BSDF pdfs, both MIS weights of that
//! direction, visibility and what blocked it, contributions) and the emitter the arriving
//! ray found. Written by the PROBE shader variant (`shaders/lib/probe.glsl`) for one pixel;
//! nothing else is compiled in otherwise.
//!
//! Conventions: vertex k is where the ray after k scattering events ended (vertex 0: the
//! camera ray's hit). `pdf_light_solid_angle` excludes the selection pmf (the full light
//! density is `pmf × pdf_light_solid_angle`), as the `light_pdf_sa` AOV does. Contributions
//! are what the event adds to the pixel: path throughput and MIS weight included;
//! `contribution_unweighted` is before the MIS weight.
use crate::gpu_types::{
    GpuProbeLightStats, GpuProbeSample, GpuProbeVertex, NO_LIGHT, NO_MATERIAL, PROBE_HAS_HIT, PROBE_HAS_NEE,
    PROBE_MAX_SAMPLES, PROBE_MAX_VERTICES, PROBE_NEE_BELOW_SURFACE, PROBE_NEE_BSDF_ZERO, PROBE_NEE_DELTA,
    PROBE_NEE_NO_LIGHT, PROBE_NEE_SAMPLE_FAILED, PROBE_NEE_TRACED, PROBE_NEE_VISIBLE, PROBE_RESTIR, PROBE_SURFACE,
    SHADOW_HIT_LIGHT_TRIANGLE, SHADOW_HIT_NEAR_LIGHT, SHADOW_HIT_OWN_TRIANGLE,
};
use serde_json::{json, Value};

/// What to probe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProbeRequest {
    pub x: u32,
    pub y: u32,
    /// Samples recorded vertex by vertex (at most `PROBE_MAX_SAMPLES`).
    pub detail_samples: u32,
    /// Samples behind the per-light totals (the detailed ones are the first of them).
    pub stat_samples: u32,
}

impl ProbeRequest {
    pub const DEFAULT_DETAIL_SAMPLES: u32 = 8;
    pub const DEFAULT_STAT_SAMPLES: u32 = 256;

    pub fn at(x: u32, y: u32) -> ProbeRequest {
        ProbeRequest { x, y, detail_samples: Self::DEFAULT_DETAIL_SAMPLES, stat_samples: Self::DEFAULT_STAT_SAMPLES }
    }
}

/// What stopped an occluded shadow ray.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Blocker {
    /// The shading point's own triangle (self-intersection: the offset is too small).
    OwnTriangle,
    /// The light's own triangle (t_max overshoot).
    LightTriangle,
    /// Something within 2ε·distance of the light point.
    NearLight,
    /// A real occluder.
    Occluder,
}

impl Blocker {
    fn from_gpu(v: u32) -> Blocker {
        match v {
            SHADOW_HIT_OWN_TRIANGLE => Blocker::OwnTriangle,
            SHADOW_HIT_LIGHT_TRIANGLE => Blocker::LightTriangle,
            SHADOW_HIT_NEAR_LIGHT => Blocker::NearLight,
            _ => Blocker::Occluder,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Blocker::OwnTriangle => "own_triangle",
            Blocker::LightTriangle => "light_triangle",
            Blocker::NearLight => "near_light",
            Blocker::Occluder => "occluder",
        }
    }
}

/// Why a NEE sample traced no shadow ray.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NeeRejection {
    /// No light to choose, or the chosen one has pmf 0.
    NoLight,
    /// The light gave no sample (seen from behind, degenerate, grazing below `MIN_LIGHT_COS`).
    SampleFailed,
    /// The light point lies below the surface the path arrived on.
    BelowSurface,
    /// The BSDF is zero for that direction.
    BsdfZero,
}

impl NeeRejection {
    pub fn name(self) -> &'static str {
        match self {
            NeeRejection::NoLight => "no_light",
            NeeRejection::SampleFailed => "sample_failed",
            NeeRejection::BelowSurface => "below_surface",
            NeeRejection::BsdfZero => "bsdf_zero",
        }
    }
}

/// The reservoir ReSTIR shaded at the first hit (`--light-sampler restir`): under the probe
/// it is the reservoir the last full pass left at the pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestirEvent {
    pub light: Option<u32>,
    /// Unbiased contribution weight (estimates 1 / p(y)) and candidate count.
    pub w: f32,
    pub m: f32,
    pub visible: bool,
    pub contribution: [f32; 3],
}

/// A NEE sample whose shadow ray was traced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeeEvent {
    pub light: u32,
    pub pmf: f32,
    pub pdf_light_solid_angle: f32,
    pub pdf_bsdf_solid_angle: f32,
    /// The MIS weight NEE used.
    pub weight: f32,
    /// The weight the BSDF-hit side gives the same direction (from the pdfs it would use).
    pub weight_bsdf_side: f32,
    /// A delta light (point, spot, directional): BSDF sampling cannot find it.
    pub delta_light: bool,
    pub visible: bool,
    pub blocked_by: Option<Blocker>,
    pub contribution: [f32; 3],
    pub contribution_unweighted: [f32; 3],
}

impl NeeEvent {
    /// |weight + weight_bsdf_side − 1|: zero for a correct MIS (and for `nee` alone); 1 under
    /// `nee+bsdf`, which counts the direction twice.
    pub fn weight_sum_error(&self) -> f32 {
        (self.weight + self.weight_bsdf_side - 1.0).abs()
    }
}

/// Emission found by the ray that arrived at a vertex.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmitterHit {
    /// Index in the light list (`None`: the emitter is not a light NEE can sample).
    pub light: Option<u32>,
    pub pmf: f32,
    pub pdf_light_solid_angle: f32,
    /// Density of the BSDF sample that found it (0 for the camera ray).
    pub pdf_bsdf_solid_angle: f32,
    pub weight: f32,
    pub contribution: [f32; 3],
    pub contribution_unweighted: [f32; 3],
}

#[derive(Debug, Clone, PartialEq)]
pub struct ProbeVertex {
    /// World position of the surface; `None` where the ray escaped.
    pub position: Option<[f32; 3]>,
    /// Direction of the escaping ray (escaped vertices only).
    pub escape_direction: Option<[f32; 3]>,
    pub material: Option<u32>,
    pub throughput: [f32; 3],
    pub nee: Option<NeeEvent>,
    /// A NEE sample that traced no shadow ray: its light (if one was chosen), pmf and why.
    pub nee_rejected: Option<(Option<u32>, f32, NeeRejection)>,
    pub emitter_hit: Option<EmitterHit>,
    pub restir: Option<RestirEvent>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ProbeSample {
    /// Global sample index in the pixel (what the next accumulation pass will take).
    pub index: u32,
    pub radiance: [f32; 3],
    pub vertices: Vec<ProbeVertex>,
    /// The path had more vertices than the probe records (`PROBE_MAX_VERTICES`).
    pub truncated: bool,
}

/// Per-light totals over the probe's `stat_samples` samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeLight {
    pub index: u32,
    pub nee_selections: u32,
    pub nee_unoccluded: u32,
    pub nee_contribution: f32,
    pub emitter_hit_contribution: f32,
}

impl ProbeLight {
    pub fn contribution(&self) -> f32 {
        self.nee_contribution + self.emitter_hit_contribution
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Probe {
    pub pixel: [u32; 2],
    pub first_sample: u32,
    pub stat_samples: u32,
    pub samples: Vec<ProbeSample>,
    /// Every light of the list, by index.
    pub lights: Vec<ProbeLight>,
}

fn light_index(v: u32) -> Option<u32> {
    (v != NO_LIGHT).then_some(v)
}

impl Probe {
    /// Decodes the probe buffers of a PROBE launch.
    pub(crate) fn decode(
        request: &ProbeRequest,
        first_sample: u32,
        samples: &[GpuProbeSample],
        vertices: &[GpuProbeVertex],
        light_stats: &[GpuProbeLightStats],
    ) -> Probe {
        let detail = request.detail_samples.min(request.stat_samples).min(PROBE_MAX_SAMPLES) as usize;
        let decoded = samples
            .iter()
            .take(detail)
            .enumerate()
            .map(|(s, gs)| {
                let count = gs.vertex_count.min(PROBE_MAX_VERTICES) as usize;
                let base = s * PROBE_MAX_VERTICES as usize;
                let vs = vertices[base..base + count].iter().map(decode_vertex).collect::<Vec<_>>();
                // A path that hit PROBE_MAX_VERTICES and went on is cut at the last slot.
                let truncated = count == PROBE_MAX_VERTICES as usize && vs.last().is_some_and(|v| v.position.is_some());
                ProbeSample { index: first_sample + s as u32, radiance: gs.radiance, vertices: vs, truncated }
            })
            .collect();
        let lights = light_stats
            .iter()
            .enumerate()
            .map(|(i, l)| ProbeLight {
                index: i as u32,
                nee_selections: l.nee_selections,
                nee_unoccluded: l.nee_unoccluded,
                nee_contribution: l.nee_contribution,
                emitter_hit_contribution: l.emitter_hit_contribution,
            })
            .collect();
        Probe {
            pixel: [request.x, request.y],
            first_sample,
            stat_samples: request.stat_samples,
            samples: decoded,
            lights,
        }
    }

    /// (sample, vertex, |w_nee + w_bsdf − 1|) of every NEE event whose two weights do not add
    /// up to 1 within `tolerance`.
    pub fn weight_pair_violations(&self, tolerance: f32) -> Vec<(usize, usize, f32)> {
        let mut out = Vec::new();
        for (s, sample) in self.samples.iter().enumerate() {
            for (k, v) in sample.vertices.iter().enumerate() {
                if let Some(nee) = &v.nee {
                    let e = nee.weight_sum_error();
                    if !(e <= tolerance) {
                        out.push((s, k, e));
                    }
                }
            }
        }
        out
    }

    /// Lights sorted by `key` (largest first), at most `n`.
    pub fn top_lights(&self, n: usize, key: impl Fn(&ProbeLight) -> f32) -> Vec<ProbeLight> {
        let mut v = self.lights.clone();
        v.sort_by(|a, b| key(b).total_cmp(&key(a)));
        v.truncate(n);
        v
    }

    /// The JSON written by `--probe-json` (fields documented in docs/inspector.md, "Path probe").
    /// `material_names[i]` names material i; `light_pmfs[i]` is light i's selection pmf.
    pub fn to_json(&self, material_names: &[String], light_pmfs: &[f32]) -> Value {
        let total: f32 = self.lights.iter().map(ProbeLight::contribution).sum();
        let top = self.top_lights(10, |l| light_pmfs.get(l.index as usize).copied().unwrap_or(0.0));
        json!({
            "pixel": self.pixel,
            "first_sample": self.first_sample,
            "samples": self.samples.iter().map(|s| json!({
                "index": s.index,
                "radiance": s.radiance,
                "truncated": s.truncated,
                "vertices": s.vertices.iter().map(|v| vertex_json(v, material_names)).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
            "light_totals": {
                "samples": self.stat_samples,
                "top_by_pmf": top.iter().map(|l| json!({
                    "light": l.index,
                    "pmf": light_pmfs.get(l.index as usize).copied().unwrap_or(0.0),
                    "nee_selections": l.nee_selections,
                    "nee_unoccluded": l.nee_unoccluded,
                    "nee_contribution": l.nee_contribution,
                    "emitter_hit_contribution": l.emitter_hit_contribution,
                    "share": if total > 0.0 { l.contribution() / total } else { 0.0 },
                })).collect::<Vec<_>>(),
            },
        })
    }
}

fn decode_vertex(g: &GpuProbeVertex) -> ProbeVertex {
    let surface = g.flags & PROBE_SURFACE != 0;
    let nee = (g.flags & PROBE_HAS_NEE != 0 && g.nee_status == PROBE_NEE_TRACED).then(|| {
        let visible = g.flags & PROBE_NEE_VISIBLE != 0;
        NeeEvent {
            light: g.nee_light,
            pmf: g.nee_pmf,
            pdf_light_solid_angle: g.nee_pdf_light,
            pdf_bsdf_solid_angle: g.nee_pdf_bsdf,
            weight: g.nee_weight,
            weight_bsdf_side: g.nee_weight_bsdf_side,
            delta_light: g.flags & PROBE_NEE_DELTA != 0,
            visible,
            blocked_by: (!visible).then(|| Blocker::from_gpu(g.nee_blocker)),
            contribution: g.nee_contribution,
            contribution_unweighted: g.nee_contribution_unweighted,
        }
    });
    let nee_rejected = (g.flags & PROBE_HAS_NEE != 0 && g.nee_status != PROBE_NEE_TRACED).then(|| {
        let why = match g.nee_status {
            PROBE_NEE_NO_LIGHT => NeeRejection::NoLight,
            PROBE_NEE_SAMPLE_FAILED => NeeRejection::SampleFailed,
            PROBE_NEE_BELOW_SURFACE => NeeRejection::BelowSurface,
            PROBE_NEE_BSDF_ZERO => NeeRejection::BsdfZero,
            _ => NeeRejection::NoLight,
        };
        (light_index(g.nee_light), g.nee_pmf, why)
    });
    let emitter_hit = (g.flags & PROBE_HAS_HIT != 0).then(|| EmitterHit {
        light: light_index(g.hit_light),
        pmf: g.hit_pmf,
        pdf_light_solid_angle: g.hit_pdf_light,
        pdf_bsdf_solid_angle: g.hit_pdf_bsdf,
        weight: g.hit_weight,
        contribution: g.hit_contribution,
        contribution_unweighted: g.hit_contribution_unweighted,
    });
    let restir = (g.flags & PROBE_RESTIR != 0).then(|| RestirEvent {
        light: light_index(g.nee_light),
        w: g.restir_w,
        m: g.restir_m,
        visible: g.flags & PROBE_NEE_VISIBLE != 0,
        contribution: g.nee_contribution,
    });
    ProbeVertex {
        position: surface.then_some(g.position),
        escape_direction: (!surface).then_some(g.position),
        material: (g.material != NO_MATERIAL).then_some(g.material),
        throughput: g.throughput,
        nee,
        nee_rejected,
        emitter_hit,
        restir,
    }
}

fn vertex_json(v: &ProbeVertex, material_names: &[String]) -> Value {
    let material = v.material.map(|m| material_names.get(m as usize).cloned().unwrap_or_else(|| format!("#{m}")));
    json!({
        "position": v.position,
        "escape_direction": v.escape_direction,
        "material": material,
        "throughput": v.throughput,
        "nee": v.nee.map(|n| json!({
            "light": n.light,
            "pmf": n.pmf,
            "pdf_light_solid_angle": n.pdf_light_solid_angle,
            "pdf_bsdf_solid_angle": n.pdf_bsdf_solid_angle,
            "weight": n.weight,
            "weight_bsdf_side": n.weight_bsdf_side,
            "delta_light": n.delta_light,
            "visible": n.visible,
            "blocked_by": n.blocked_by.map(Blocker::name),
            "contribution": n.contribution,
            "contribution_unweighted": n.contribution_unweighted,
        })),
        "nee_rejected": v.nee_rejected.map(|(light, pmf, why)| json!({
            "light": light, "pmf": pmf, "reason": why.name(),
        })),
        "restir": v.restir.map(|r| json!({
            "light": r.light, "w": r.w, "m": r.m, "visible": r.visible, "contribution": r.contribution,
        })),
        "emitter_hit": v.emitter_hit.map(|h| json!({
            "light": h.light,
            "pmf": h.pmf,
            "pdf_light_solid_angle": h.pdf_light_solid_angle,
            "pdf_bsdf_solid_angle": h.pdf_bsdf_solid_angle,
            "weight": h.weight,
            "contribution": h.contribution,
            "contribution_unweighted": h.contribution_unweighted,
        })),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vertex(flags: u32, status: u32, w: f32, w_other: f32) -> GpuProbeVertex {
        GpuProbeVertex {
            flags: PROBE_SURFACE | flags,
            nee_status: status,
            nee_weight: w,
            nee_weight_bsdf_side: w_other,
            nee_light: 3,
            nee_blocker: crate::gpu_types::SHADOW_HIT_OCCLUDER,
            hit_light: NO_LIGHT,
            material: 1,
            ..Default::default()
        }
    }

    #[test]
    fn decodes_events_and_flags_weight_pairs() {
        let req = ProbeRequest { x: 4, y: 5, detail_samples: 2, stat_samples: 16 };
        let samples = vec![
            GpuProbeSample { radiance: [1.0; 3], vertex_count: 2 },
            GpuProbeSample { radiance: [0.0; 3], vertex_count: 1 },
        ];
        let mut vertices = vec![GpuProbeVertex::default(); 2 * PROBE_MAX_VERTICES as usize];
        vertices[0] = vertex(PROBE_HAS_NEE | PROBE_NEE_VISIBLE, PROBE_NEE_TRACED, 0.75, 0.25);
        vertices[1] = vertex(PROBE_HAS_NEE, PROBE_NEE_TRACED, 1.0, 1.0); // double counting
        vertices[PROBE_MAX_VERTICES as usize] = vertex(PROBE_HAS_NEE, PROBE_NEE_BELOW_SURFACE, 0.0, 0.0);
        let lights = vec![GpuProbeLightStats::default(); 4];
        let p = Probe::decode(&req, 7, &samples, &vertices, &lights);
        assert_eq!(p.samples.len(), 2);
        assert_eq!((p.samples[0].index, p.samples[1].index), (7, 8));
        let nee = p.samples[0].vertices[0].nee.unwrap();
        assert!(nee.visible && nee.blocked_by.is_none() && nee.weight_sum_error() < 1e-6);
        assert_eq!(p.samples[0].vertices[1].nee.unwrap().blocked_by, Some(Blocker::Occluder));
        assert_eq!(p.weight_pair_violations(1e-4), vec![(0, 1, 1.0)]);
        let rejected = &p.samples[1].vertices[0];
        assert!(rejected.nee.is_none());
        assert_eq!(rejected.nee_rejected, Some((Some(3), 0.0, NeeRejection::BelowSurface)));
        let json = p.to_json(&["a".into(), "floor".into()], &[0.1, 0.2, 0.3, 0.4]);
        assert_eq!(json["samples"][0]["vertices"][0]["material"], "floor");
        assert_eq!(json["samples"][0]["vertices"][0]["nee"]["weight"], 0.75);
        assert_eq!(json["light_totals"]["top_by_pmf"][0]["light"], 3);
    }
}
