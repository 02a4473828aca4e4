// What the integrator reports, as events: the estimator fills one small struct per event and
// hands it to one hook, which feeds the AOVs (lib/aov.glsl), the probe (lib/probe.glsl) and the
// per-light statistics (LIGHT_STATS). Every consumer compiles out when unused, so an event
// costs nothing in a plain render; the estimator's own lines stay free of bookkeeping.

// One NEE sample: sample `sample_number` of the NEE samples at the vertex after `vertex` scattering
// events.
struct NeeEvent {
    uint vertex;
    uint sample_number;
    uint light;            // NO_LIGHT: none could be chosen
    uint status;           // PROBE_NEE_TRACED, or why no shadow ray was traced (PROBE_NEE_*)
    float pmf;             // selection
    float pdf_light;       // solid angle, selection excluded
    float pdf_bsdf;        // solid angle
    float weight;          // the NEE sample's MIS weight
    // The weight the emitter-hit side would give this direction, and the audit |w_nee + w_bsdf − 1|
    // (both from the pdfs that side uses; computed only where the AOVs or the probe read them,
    // audit < 0: not audited).
    float weight_bsdf_side;
    float audit;
    bool is_delta;
    bool visible;
    uint blocker;          // SHADOW_HIT_*: what blocked an occluded shadow ray
    vec3 contribution;     // the path throughput included
    vec3 contribution_unweighted;
};

// The status of a NEE sample in a scene without lights: nothing happened, nothing is recorded.
const uint NEE_NO_LIGHTS = 0xffffffffu;

NeeEvent nee_event(uint vertex, uint sample_number) {
    return NeeEvent(vertex, sample_number, NO_LIGHT, PROBE_NEE_NO_LIGHT, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, false, false,
                    SHADOW_HIT_OCCLUDER, vec3(0.0), vec3(0.0));
}

void record_nee(NeeEvent e) {
    if (e.status == NEE_NO_LIGHTS) return;
    bool chosen = e.status != PROBE_NEE_NO_LIGHT;
    // The probe's vertex record holds sample 0; the others count in its per-light statistics.
    uint probe_at = e.sample_number == 0u ? e.vertex : PROBE_MAX_VERTICES;
    if (chosen) {
        if (e.vertex == 0u && e.sample_number == 0u) aov_light_id(e.light);
#ifdef LIGHT_STATS
        atomicAdd(light_stats[e.light].selections, 1u);
#endif
        probe_nee_selected(e.light);
    }
    if (e.status != PROBE_NEE_TRACED) {
        probe_nee_rejected(probe_at, e.light, e.pmf, e.status);
        return;
    }
    aov_nee_event(e.weight, e.audit, e.pmf, e.pdf_light, e.visible);
    if (!e.visible) aov_shadow_class(e.blocker);
    else aov_contribution(TECH_NEE, e.vertex + 1u, e.contribution, e.contribution_unweighted);
    probe_nee_traced(probe_at, e.light, e.pmf, e.pdf_light, e.pdf_bsdf, e.weight, e.weight_bsdf_side, e.is_delta,
                     e.visible, e.blocker, e.contribution, e.contribution_unweighted);
#ifdef LIGHT_STATS
    if (e.visible) {
        const vec3 lum = vec3(0.2126, 0.7152, 0.0722);
        atomicAdd(light_stats[e.light].unoccluded, 1u);
        atomicAdd(light_stats[e.light].contribution, dot(lum, e.contribution));
        atomicAdd(light_stats[e.light].contribution_unweighted, dot(lum, e.contribution_unweighted));
    }
#endif
}

// Emission found at vertex `vertex` by the ray that arrived there (the camera ray at vertex 0):
// a surface's, or the environment's where the ray escaped.
struct EmitterHitEvent {
    uint vertex;
    uint light;            // NO_LIGHT: not one NEE samples
    bool emits;            // Le > 0 (the environment's can be black)
    // The densities NEE at the previous vertex would have produced this hit with (0: it could not).
    float pmf;
    float pdf_light;
    float pdf_bsdf;        // the BSDF ray's (0 at the camera vertex)
    float weight;
    vec3 contribution;     // the path throughput included
    vec3 contribution_unweighted;
};

void record_emitter_hit(EmitterHitEvent e) {
    aov_contribution(e.vertex == 0u ? TECH_CAMERA : TECH_BSDF_HIT, e.vertex, e.contribution, e.contribution_unweighted);
    if (e.emits)
        probe_emitter_hit(e.vertex, e.light, e.pmf, e.pdf_light, e.pdf_bsdf, e.weight, e.contribution,
                          e.contribution_unweighted);
}

// Vertex `vertex` of the path, a surface hit: the probe's vertex record (it clears the
// vertex's events) and, for the first sample's first hit, the first-hit AOVs.
void record_surface_vertex(uint vertex, bool first_sample, uint pixel_index, GpuPathPayload hit, float hit_distance,
                           GpuMaterial material, vec3 shading_normal, vec3 throughput) {
    probe_vertex(vertex, true, hit.position, hit.material, throughput);
    if (vertex == 0u && first_sample)
        aov_first_hit(pixel_index, true, material_albedo(material), shading_normal, hit_distance, hit.position,
                      hit.primitive, hit.material);
}

// Vertex `vertex` of the path, an escape: the probe stores the ray's direction.
void record_escape_vertex(uint vertex, bool first_sample, uint pixel_index, vec3 direction, vec3 throughput) {
    if (vertex == 0u && first_sample) aov_first_hit(pixel_index, false, vec3(0.0), vec3(0.0), 0.0, vec3(0.0), 0u, 0u);
    probe_vertex(vertex, false, direction, NO_MATERIAL, throughput);
}
