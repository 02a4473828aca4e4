//! The estimator's switches whose values the shaders read: each enum declared once
//! (`setting_enum!`: names and GLSL values), here at the bottom of the layers so that the
//! shared shader header (`gpu_types::glsl_header`) can take their `#define`s from the
//! declarations. Each is re-exported where it belongs (`lights::LightSamplerKind`,
//! `sampling::mis::MisHeuristic`, `sampling::sobol::SamplerKind`, `render::TriangleSampling`, …),
//! which keeps its methods.
use crate::setting_enum;

setting_enum! {
    /// `--light-sampler`.
    pub enum LightSamplerKind {
        /// One light of N uniformly: pmf 1/N (exactly: the share of the 32-bit words its bucket holds).
        Uniform = "uniform" => "LIGHT_SAMPLER_UNIFORM" 0,
        /// Proportional to the lights' power estimates (alias table).
        Power = "power" => "LIGHT_SAMPLER_POWER" 1,
        /// A light BVH walked by importance at the shading point (PBRT-v4's BVHLightSampler):
        /// exact pmf, the same on the NEE and MIS sides.
        Tree = "tree" => "LIGHT_SAMPLER_TREE" 2,
        /// ReSTIR DI at the first hit (candidates from `power`, reservoirs reused over time and
        /// space; `--restir-*`); the other vertices use `--restir-secondary`. The shaders never
        /// read this value: the frame parameters carry `RenderSettings::nee_light_sampler`, and
        /// ReSTIR is a shader variant of its own.
        Restir = "restir" => "LIGHT_SAMPLER_RESTIR" 3,
    }
}

setting_enum! {
    /// Which heuristic combines NEE and BSDF sampling (`--mis-heuristic`).
    pub enum MisHeuristic {
        /// w = p_a² / (p_a² + p_b²) (Veach's power heuristic, β = 2).
        Power = "power" => "MIS_HEURISTIC_POWER" 0,
        /// w = p_a / (p_a + p_b).
        Balance = "balance" => "MIS_HEURISTIC_BALANCE" 1,
    }
}

setting_enum! {
    /// Which generator draws a path's random numbers (`--sampler`).
    pub enum SamplerKind {
        /// Independent uniform numbers (PCG32 per pixel and sample).
        Independent = "independent" => "SAMPLER_INDEPENDENT" 0,
        /// Owen-scrambled, index-shuffled Sobol, padded per dimension.
        Sobol = "sobol" => "SAMPLER_SOBOL" 1,
    }
}

setting_enum! {
    /// How NEE picks a point on a triangle light (`--triangle-sampling`).
    pub enum TriangleSampling {
        /// Uniform by area (pdf 1/area, converted to solid angle r²/|cos θ_light|).
        Area = "area" => "TRIANGLE_SAMPLING_AREA" 0,
        /// Uniform over the subtended solid angle (Arvo 1995, pdf 1/Ω) where that is numerically
        /// safe (3e-4 ≤ Ω ≤ 6.22 sr), area sampling elsewhere.
        SolidAngle = "solid-angle" => "TRIANGLE_SAMPLING_SOLID_ANGLE" 1,
    }
}

setting_enum! {
    /// How ray origins leave a surface (`--offset-mode`).
    pub enum OffsetMode {
        /// pbrt-v4's: the hit point is rebuilt from the triangle's object-space vertices with a
        /// bound on its rounding error, carried through the instance transform, and the origin
        /// moves along the geometric normal by exactly that bound (then one float further).
        /// Right at every scale; the default.
        ErrorBound = "error-bound" => "OFFSET_MODE_ERROR_BOUND" 2,
        /// p + n × ray offset (world units): the textbook fixed epsilon.
        Fixed = "fixed" => "OFFSET_MODE_FIXED" 0,
        /// Wächter & Binder (Ray Tracing Gems, ch. 6): 256 ulps along n, or 1/65536 absolute
        /// within 1/32 of the origin. Kept to compare with; not scale-free
        /// (docs/next-event-estimation.md, "Shadow rays").
        Robust = "robust" => "OFFSET_MODE_ROBUST" 1,
    }
}

setting_enum! {
    /// Where a shadow ray towards a light point ends (`--shadow-end`).
    pub enum ShadowEnd {
        /// By kind of light: a point or spot light at its exact distance (it has no surface to
        /// miss), a triangle light's sample point pushed off the light's surface towards the
        /// shading point by its error bound, directional and environment at infinity. The default.
        Exact = "exact" => "SHADOW_END_EXACT" 0,
        /// distance × (1 − `--tmax-epsilon`): ignores every occluder within ε·distance of the
        /// light point — kept so the leak it causes can be shown.
        Relative = "relative" => "SHADOW_END_RELATIVE" 1,
    }
}

setting_enum! {
    /// `--restir-mode`: how ReSTIR weights the reservoirs it combines
    /// (docs/next-event-estimation.md, "ReSTIR DI").
    pub enum RestirMode {
        /// 1/Z weights: only the reservoirs whose surface could have produced the sample count,
        /// visibility included (one shadow ray per reservoir combined): unbiased.
        Unbiased = "unbiased" => "RESTIR_MODE_UNBIASED" 0,
        /// 1/M weights without the extra shadow rays: cheaper, biased where surfaces disagree.
        Biased = "biased" => "RESTIR_MODE_BIASED" 1,
    }
}

setting_enum! {
    /// `--restir-weights`: the unbiased mode's resampling MIS weights, the share m(y) each
    /// combined reservoir gets of a sample y (docs/next-event-estimation.md, "ReSTIR DI"). Both
    /// count only the reservoirs that could have produced y (target > 0 and y visible from their
    /// surface: the same shadow rays), so both are unbiased; they differ in variance.
    pub enum RestirWeights {
        /// 1/Z: M_i / Σ M_j for every reservoir that could have produced y, whatever its target.
        /// The default: measured slightly better than `balance` on the many-light rooms.
        Z = "z" => "RESTIR_WEIGHTS_Z" 0,
        /// The balance heuristic over the reservoirs, their targets standing in for their
        /// densities (Bitterli et al. 2020, eq. 22): m = p̂_winner(y) / Σ M_i p̂_i(y). A dissimilar
        /// neighbour's sample weighs little where the pixel's own target is large.
        Balance = "balance" => "RESTIR_WEIGHTS_BALANCE" 1,
    }
}

setting_enum! {
    /// `--restir-visibility`: where visibility enters ReSTIR (docs/next-event-estimation.md,
    /// "ReSTIR DI").
    pub enum RestirVisibility {
        /// Visibility reuse (Bitterli et al. 2020): every reservoir keeps only samples its
        /// own surface sees (a shadow ray per reservoir), so the unbiased mode's weights need one
        /// more per combined reservoir that did not produce the sample. Reuse passes on lit
        /// samples only.
        Reuse = "reuse" => "RESTIR_VISIBILITY_REUSE" 0,
        /// The targets stay unshadowed all the way: no shadow ray while reservoirs are made and
        /// combined (the unbiased weights count the reservoirs with p̂ > 0), one for the final
        /// sample at shading. Fewer rays; the shaded sample may be occluded.
        Shading = "shading" => "RESTIR_VISIBILITY_SHADING" 1,
    }
}

/// The GLSL `#define`s of every switch the shaders read, from the enums' declarations.
pub fn glsl_constants() -> Vec<(&'static str, u32)> {
    [
        LightSamplerKind::GLSL_CONSTANTS,
        TriangleSampling::GLSL_CONSTANTS,
        MisHeuristic::GLSL_CONSTANTS,
        OffsetMode::GLSL_CONSTANTS,
        ShadowEnd::GLSL_CONSTANTS,
        SamplerKind::GLSL_CONSTANTS,
        RestirMode::GLSL_CONSTANTS,
        RestirWeights::GLSL_CONSTANTS,
        RestirVisibility::GLSL_CONSTANTS,
    ]
    .concat()
}
