// AOVs (see src/render/aov.rs for every layer's meaning). An enabled AOV is
// `#define AOV_<NAME> <slot>`; everything else compiles to nothing. Per-sample values are
// gathered in aov_sample[] and committed only when the sample is finite, like beauty.

// Techniques a contribution comes from.
#define TECH_CAMERA 0u   // emitter or environment seen by the camera ray
#define TECH_NEE 1u      // next event estimation
#define TECH_BSDF_HIT 2u // emitter or environment found by a BSDF-sampled ray

#ifdef AOV_COUNT
vec4 aov_sample[AOV_COUNT];
#endif

void aov_begin_sample() {
#ifdef AOV_COUNT
    for (uint k = 0u; k < AOV_COUNT; ++k) aov_sample[k] = vec4(0.0);
#endif
}

// A contribution `weighted` (as added to beauty) of a path with `events` scattering events;
// `unweighted` is the same before its MIS weight.
void aov_contribution(uint technique, uint events, vec3 weighted, vec3 unweighted) {
#ifdef AOV_EMISSION
    if (technique == TECH_CAMERA) aov_sample[AOV_EMISSION].rgb += weighted;
#endif
#ifdef AOV_NEE
    if (technique == TECH_NEE) aov_sample[AOV_NEE].rgb += weighted;
#endif
#ifdef AOV_NEE_UNWEIGHTED
    if (technique == TECH_NEE) aov_sample[AOV_NEE_UNWEIGHTED].rgb += unweighted;
#endif
#ifdef AOV_BSDF_HIT
    if (technique == TECH_BSDF_HIT) aov_sample[AOV_BSDF_HIT].rgb += weighted;
#endif
#ifdef AOV_BSDF_HIT_UNWEIGHTED
    if (technique == TECH_BSDF_HIT) aov_sample[AOV_BSDF_HIT_UNWEIGHTED].rgb += unweighted;
#endif
#ifdef AOV_DIRECT
    if (events == 1u) aov_sample[AOV_DIRECT].rgb += weighted;
#endif
#ifdef AOV_INDIRECT
    if (events >= 2u) aov_sample[AOV_INDIRECT].rgb += weighted;
#endif
#ifdef AOV_BOUNCE1
    if (events == 1u) aov_sample[AOV_BOUNCE1].rgb += weighted;
#endif
#ifdef AOV_BOUNCE2
    if (events == 2u) aov_sample[AOV_BOUNCE2].rgb += weighted;
#endif
#ifdef AOV_BOUNCE3PLUS
    if (events >= 3u) aov_sample[AOV_BOUNCE3PLUS].rgb += weighted;
#endif
}

// One NEE sample: its MIS weight, audit error (< 0: not audited), selection pmf, solid-angle
// pdf and shadow-ray outcome.
void aov_nee_event(float mis_w, float audit_error, float pmf, float pdf_sa, bool visible) {
#ifdef AOV_MIS_WEIGHT_NEE
    aov_sample[AOV_MIS_WEIGHT_NEE] += vec4(vec3(mis_w), 1.0);
#endif
#ifdef AOV_MIS_AUDIT
    if (audit_error >= 0.0) {
        vec4 a = aov_sample[AOV_MIS_AUDIT];
        aov_sample[AOV_MIS_AUDIT] = vec4(a.x + audit_error, max(a.y, audit_error), 0.0, a.w + 1.0);
    }
#endif
#ifdef AOV_LIGHT_PMF
    aov_sample[AOV_LIGHT_PMF] += vec4(vec3(pmf), 1.0);
#endif
#ifdef AOV_LIGHT_PDF_SA
    aov_sample[AOV_LIGHT_PDF_SA] += vec4(vec3(pdf_sa), 1.0);
#endif
#ifdef AOV_SHADOW_VISIBLE
    aov_sample[AOV_SHADOW_VISIBLE] += vec4(vec3(visible ? 1.0 : 0.0), 1.0);
#endif
}

// SHADOW_HIT_* classes come from shared_layout.glsl.
void aov_shadow_class(uint cls) {
#ifdef AOV_SHADOW_CLASS
    aov_sample[AOV_SHADOW_CLASS][cls] += 1.0;
#endif
}

// A false colour per light index (hashed, so neighbours differ).
vec3 light_false_colour(uint index) {
    uint h = pcg_hash(index + 1u);
    return vec3(float(h & 255u), float((h >> 8u) & 255u), float((h >> 16u) & 255u)) / 255.0;
}

// ReSTIR: the reservoir shaded at the first hit.
void aov_restir(float w, float m) {
#ifdef AOV_RESTIR_W
    aov_sample[AOV_RESTIR_W] += vec4(vec3(w), 1.0);
#endif
#ifdef AOV_RESTIR_M
    aov_sample[AOV_RESTIR_M] += vec4(vec3(m), 1.0);
#endif
}

void aov_light_id(uint index) {
#ifdef AOV_LIGHT_ID
    aov_sample[AOV_LIGHT_ID].rgb += light_false_colour(index);
#endif
}

void aov_set(uint pixel_index, uint slot, vec3 v) {
#ifdef AOV_COUNT
    aov_accumulation[pixel_index * AOV_COUNT + slot] = vec4(v, 0.0);
#endif
}

// Geometry of the first hit, written by the pixel's first sample (hit = false: a miss).
void aov_first_hit(uint pixel_index, bool hit, vec3 albedo, vec3 normal, float depth, vec3 position, uint primitive, uint material) {
#ifdef AOV_ALBEDO
    aov_set(pixel_index, AOV_ALBEDO, hit ? albedo : vec3(0.0));
#endif
#ifdef AOV_NORMAL
    aov_set(pixel_index, AOV_NORMAL, hit ? normal : vec3(0.0));
#endif
#ifdef AOV_DEPTH
    aov_set(pixel_index, AOV_DEPTH, vec3(hit ? depth : 0.0));
#endif
#ifdef AOV_POSITION
    aov_set(pixel_index, AOV_POSITION, hit ? position : vec3(0.0));
#endif
#ifdef AOV_PRIM_ID
    aov_set(pixel_index, AOV_PRIM_ID, vec3(hit ? float(primitive) : -1.0));
#endif
#ifdef AOV_MATERIAL_ID
    aov_set(pixel_index, AOV_MATERIAL_ID, vec3(hit ? float(material) : -1.0));
#endif
}

void aov_commit_sample(uint pixel_index) {
#ifdef AOV_COUNT
    for (uint k = 0u; k < AOV_COUNT; ++k) {
        uint i = pixel_index * AOV_COUNT + k;
#ifdef AOV_MIS_AUDIT
        if (k == AOV_MIS_AUDIT) {
            vec4 a = aov_accumulation[i];
            vec4 s = aov_sample[k];
            aov_accumulation[i] = vec4(a.x + s.x, max(a.y, s.y), 0.0, a.w + s.w);
            continue;
        }
#endif
        // First-hit slots were written directly; their aov_sample stays 0.
        aov_accumulation[i] += aov_sample[k];
    }
#endif
}
