// The path probe (render::probe, `neelab view` pixel probe): one pixel's samples written out
// event by event. Compiled in only with PROBE; without it every function here is empty and
// the integrator's code is unchanged.
//
// Sample s < pass.probe_detail_samples (and < PROBE_MAX_SAMPLES) records its vertices
// 0 .. PROBE_MAX_VERTICES − 1 in probe_vertices[s * PROBE_MAX_VERTICES + k]; every sample adds
// to the per-light totals in probe_light_stats.

#ifdef PROBE
uint probe_current_sample = 0u;
bool probe_recording = false;

uint probe_slot(uint vertex) { return probe_current_sample * PROBE_MAX_VERTICES + vertex; }
bool probe_records(uint vertex) { return probe_recording && vertex < PROBE_MAX_VERTICES; }
float probe_luminance(vec3 c) { return dot(c, vec3(0.2126, 0.7152, 0.0722)); }
#endif

void probe_begin_sample(uint s, uint detail_samples) {
#ifdef PROBE
    probe_current_sample = s;
    probe_recording = s < detail_samples && s < PROBE_MAX_SAMPLES;
    if (probe_recording) {
        probe_samples[s].radiance = vec3(0.0);
        probe_samples[s].vertex_count = 0u;
    }
#endif
}

void probe_end_sample(vec3 radiance) {
#ifdef PROBE
    if (probe_recording) probe_samples[probe_current_sample].radiance = radiance;
#endif
}

// Vertex `vertex` of the path: a surface (position, material) or, when `surface` is false, an
// escape (position = the ray direction). Clears its events.
void probe_vertex(uint vertex, bool surface, vec3 position, uint material, vec3 throughput) {
#ifdef PROBE
    if (!probe_records(vertex)) return;
    GpuProbeVertex v;
    v.position = position;
    v.material = material;
    v.throughput = throughput;
    v.flags = surface ? PROBE_SURFACE : 0u;
    v.nee_light = NO_LIGHT;
    v.nee_pmf = 0.0;
    v.nee_pdf_light = 0.0;
    v.nee_pdf_bsdf = 0.0;
    v.nee_weight = 0.0;
    v.nee_weight_bsdf_side = 0.0;
    v.nee_status = PROBE_NEE_NO_LIGHT;
    v.nee_blocker = SHADOW_HIT_OCCLUDER;
    v.nee_contribution = vec3(0.0);
    v.hit_light = NO_LIGHT;
    v.nee_contribution_unweighted = vec3(0.0);
    v.hit_pmf = 0.0;
    v.hit_contribution = vec3(0.0);
    v.hit_pdf_light = 0.0;
    v.hit_contribution_unweighted = vec3(0.0);
    v.hit_pdf_bsdf = 0.0;
    v.hit_weight = 0.0;
    v.restir_w = 0.0;
    v.restir_m = 0.0;
    v._reserved = 0u;
    probe_vertices[probe_slot(vertex)] = v;
    probe_samples[probe_current_sample].vertex_count = vertex + 1u;
#endif
}

// NEE chose `light` at this vertex.
void probe_nee_selected(uint light) {
#ifdef PROBE
    if (light != NO_LIGHT) probe_light_stats[light].nee_selections += 1u;
#endif
}

// A NEE sample that stopped before its shadow ray (`status` says why).
void probe_nee_rejected(uint vertex, uint light, float pmf, uint status) {
#ifdef PROBE
    if (!probe_records(vertex)) return;
    uint i = probe_slot(vertex);
    probe_vertices[i].flags |= PROBE_HAS_NEE;
    probe_vertices[i].nee_light = light;
    probe_vertices[i].nee_pmf = pmf;
    probe_vertices[i].nee_status = status;
#endif
}

// A NEE sample whose shadow ray was traced.
void probe_nee_traced(uint vertex, uint light, float pmf, float pdf_light, float pdf_bsdf, float weight,
                      float weight_bsdf_side, bool is_delta, bool visible, uint blocker, vec3 contribution,
                      vec3 contribution_unweighted) {
#ifdef PROBE
    if (visible) {
        probe_light_stats[light].nee_unoccluded += 1u;
        probe_light_stats[light].nee_contribution += probe_luminance(contribution);
    }
    if (!probe_records(vertex)) return;
    uint i = probe_slot(vertex);
    probe_vertices[i].flags |= PROBE_HAS_NEE | (visible ? PROBE_NEE_VISIBLE : 0u) | (is_delta ? PROBE_NEE_DELTA : 0u);
    probe_vertices[i].nee_light = light;
    probe_vertices[i].nee_pmf = pmf;
    probe_vertices[i].nee_pdf_light = pdf_light;
    probe_vertices[i].nee_pdf_bsdf = pdf_bsdf;
    probe_vertices[i].nee_weight = weight;
    probe_vertices[i].nee_weight_bsdf_side = weight_bsdf_side;
    probe_vertices[i].nee_status = PROBE_NEE_TRACED;
    probe_vertices[i].nee_blocker = blocker;
    probe_vertices[i].nee_contribution = contribution;
    probe_vertices[i].nee_contribution_unweighted = contribution_unweighted;
#endif
}

// The reservoir ReSTIR shaded at the first hit (`light` = NO_LIGHT: it held nothing).
void probe_restir(uint light, float w, float m, bool visible, vec3 contribution) {
#ifdef PROBE
    if (light != NO_LIGHT && visible) {
        probe_light_stats[light].nee_unoccluded += 1u;
        probe_light_stats[light].nee_contribution += probe_luminance(contribution);
    }
    if (!probe_records(0u)) return;
    uint i = probe_slot(0u);
    probe_vertices[i].flags |= PROBE_RESTIR | (visible ? PROBE_NEE_VISIBLE : 0u);
    probe_vertices[i].nee_light = light;
    probe_vertices[i].restir_w = w;
    probe_vertices[i].restir_m = m;
    probe_vertices[i].nee_contribution = contribution;
#endif
}

// Emission found at this vertex by the ray that arrived here (the camera ray at vertex 0).
void probe_emitter_hit(uint vertex, uint light, float pmf, float pdf_light, float pdf_bsdf, float weight,
                       vec3 contribution, vec3 contribution_unweighted) {
#ifdef PROBE
    if (light != NO_LIGHT) probe_light_stats[light].emitter_hit_contribution += probe_luminance(contribution);
    if (!probe_records(vertex)) return;
    uint i = probe_slot(vertex);
    probe_vertices[i].flags |= PROBE_HAS_HIT;
    probe_vertices[i].hit_light = light;
    probe_vertices[i].hit_pmf = pmf;
    probe_vertices[i].hit_pdf_light = pdf_light;
    probe_vertices[i].hit_pdf_bsdf = pdf_bsdf;
    probe_vertices[i].hit_weight = weight;
    probe_vertices[i].hit_contribution = contribution;
    probe_vertices[i].hit_contribution_unweighted = contribution_unweighted;
#endif
}
