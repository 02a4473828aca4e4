//! Host ↔ shader shared layouts: the one definition of every struct and binding index that
//! both Rust and GLSL see.
//!
//! Each struct is declared once with [`gpu_struct!`]; the macro emits the `#[repr(C)]`
//! `bytemuck::Pod` Rust type *and* its GLSL declaration, which [`glsl_header`] collects
//! into the virtual include `shared_layout.glsl`. GLSL blocks use `scalar` layout, so a
//! member's GLSL offset is the running sum of scalar-aligned member sizes; `Pod` forbids
//! implicit Rust padding, so the two agree by construction — and `tests/layout.rs` checks the
//! offsets and array strides glslang actually emits into SPIR-V against `offset_of!`.
#![forbid(unsafe_code)]

use bytemuck::{Pod, Zeroable};

/// A Rust field type with a GLSL spelling under `scalar` layout.
pub trait GlslType {
    const GLSL: &'static str;
}

macro_rules! glsl_type {
    ($($t:ty => $s:literal),* $(,)?) => { $(impl GlslType for $t { const GLSL: &'static str = $s; })* };
}
glsl_type! {
    f32 => "float", u32 => "uint", i32 => "int", u64 => "uint64_t",
    [f32; 2] => "vec2", [f32; 3] => "vec3", [f32; 4] => "vec4",
    [u32; 2] => "uvec2", [u32; 3] => "uvec3", [u32; 4] => "uvec4",
}

/// One member of a shared struct as Rust lays it out.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GlslField {
    pub name: &'static str,
    pub glsl_type: &'static str,
    pub offset: usize,
}

/// A struct shared with the shaders.
pub trait GlslStruct: Pod {
    const NAME: &'static str;
    fn fields() -> Vec<GlslField>;

    /// The GLSL `struct` declaration of this type.
    fn glsl_definition() -> String {
        let mut s = format!("struct {} {{\n", Self::NAME);
        for f in Self::fields() {
            s.push_str(&format!("    {} {};\n", f.glsl_type, f.name));
        }
        s.push_str("};\n");
        s
    }

    /// `NAME load_NAME(uint64_t table, uint index)`: element `index` of a table of this struct
    /// at device address `table`, read as 64-bit words (`SharedWords`, declared beside it) and
    /// taken apart into the members by their offsets. The same value as
    /// `Table(table).v[index]`, in half the loads where lanes read different elements: lavapipe
    /// (Mesa 25.0) gathers a per-lane load one 32-bit component at a time, and a 64-bit word
    /// is one gather as well (docs/benchmarks.md, "Tables read as 64-bit words"). Only for
    /// structs of whole 64-bit words whose members are 32-bit scalars, vectors of them or
    /// `uint64_t`; the shader compiles away the words of members it does not use.
    fn glsl_word_loader() -> String {
        let size = std::mem::size_of::<Self>();
        assert!(size.is_multiple_of(8), "{}: {size} bytes is not a whole number of 64-bit words", Self::NAME);
        let name = Self::NAME;
        let mut s = format!("{name} load_{name}(uint64_t table, uint index) {{\n");
        s.push_str(&format!("    SharedWords t = SharedWords(table + uint64_t(index) * {size}ul);\n"));
        for w in 0..size / 8 {
            s.push_str(&format!("    uvec2 w{w} = unpackUint2x32(t.v[{w}]);\n"));
        }
        s.push_str(&format!("    {name} s;\n"));
        for f in Self::fields() {
            let (components, rebuild) = match f.glsl_type {
                "float" => (1, "uintBitsToFloat"),
                "vec2" => (2, "uintBitsToFloat"),
                "vec3" => (3, "uintBitsToFloat"),
                "vec4" => (4, "uintBitsToFloat"),
                "uint" => (1, ""),
                "uvec2" => (2, ""),
                "uvec3" => (3, ""),
                "uvec4" => (4, ""),
                "int" => (1, "int"),
                "uint64_t" => (2, "packUint2x32"),
                other => panic!("{name}.{}: no word loader for a {other}", f.name),
            };
            let words: Vec<String> = (0..components)
                .map(|c| {
                    let word = f.offset / 4 + c;
                    format!("w{}.{}", word / 2, if word % 2 == 0 { "x" } else { "y" })
                })
                .collect();
            let value =
                if components == 1 { words[0].clone() } else { format!("uvec{components}({})", words.join(", ")) };
            let value = if rebuild.is_empty() { value } else { format!("{rebuild}({value})") };
            s.push_str(&format!("    s.{} = {value};\n", f.name));
        }
        s.push_str("    return s;\n}\n");
        s
    }
}

/// Writes settings into the fields of `target` they name (`SettingsTable::shader_values`: the
/// rows marked `shader FIELD`). Fails, naming it, on a field `T` lacks or of another type: a
/// row that names a field wrongly (tests/settings_table.rs packs every row).
pub fn write_shader_values<T: GlslStruct>(
    target: &mut T,
    values: &[(&'static str, crate::setting::ShaderValue)],
) -> Result<(), String> {
    use crate::setting::ShaderValue;
    let fields = T::fields();
    let bytes = bytemuck::bytes_of_mut(target);
    for (name, value) in values {
        let field = fields
            .iter()
            .find(|f| f.name == *name)
            .ok_or_else(|| format!("{} has no field {name} (a settings row marked `shader {name}`)", T::NAME))?;
        let (glsl, raw) = match value {
            ShaderValue::Uint(v) => ("uint", v.to_ne_bytes()),
            ShaderValue::Float(v) => ("float", v.to_ne_bytes()),
        };
        if field.glsl_type != glsl {
            return Err(format!("{}.{name} is a {}, its setting a {glsl}", T::NAME, field.glsl_type));
        }
        bytes[field.offset..field.offset + 4].copy_from_slice(&raw);
    }
    Ok(())
}

/// Declares a struct shared with GLSL (see the module docs).
macro_rules! gpu_struct {
    ($(#[$meta:meta])* pub struct $name:ident { $($(#[$fmeta:meta])* pub $field:ident : $ty:ty,)* }) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
        pub struct $name { $($(#[$fmeta])* pub $field: $ty,)* }

        impl GlslStruct for $name {
            const NAME: &'static str = stringify!($name);
            fn fields() -> Vec<GlslField> {
                vec![$(GlslField {
                    name: stringify!($field),
                    glsl_type: <$ty as GlslType>::GLSL,
                    offset: std::mem::offset_of!($name, $field),
                },)*]
            }
        }
    };
}

gpu_struct! {
    /// Per-frame constants: camera and run-time integrator settings. Changing any of these
    /// resets accumulation (see `render::Renderer::set_settings`).
    pub struct GpuFrameParams {
        /// Device addresses of the accumulation buffers (reached by address, not descriptor:
        /// all AOVs of a large image exceed the 128 MiB `maxStorageBufferRange` of lavapipe
        /// and many GPUs). Two vec4 per pixel, and `AOV_COUNT` vec4 per pixel.
        pub accumulation: u64,
        pub aov_accumulation: u64,
        /// Device addresses of the scene's read-only tables (`GpuScene`), which the shaders
        /// index per lane.
        pub instances: u64,
        pub materials: u64,
        pub environment_texels: u64,
        pub lights: u64,
        pub light_alias: u64,
        pub light_tree_nodes: u64,
        pub light_tree_trails: u64,
        pub environment_cdf: u64,
        pub bvh_nodes: u64,
        pub bvh_triangles: u64,
        pub instance_transforms: u64,
        pub camera_origin: [f32; 3],
        /// tan(vfov / 2)
        pub tan_half_vfov: f32,
        /// Unit vectors of the camera frame: right (+x of the image), up (−y of the image: row 0 is the top).
        pub camera_right: [f32; 3],
        /// width / height
        pub aspect: f32,
        pub camera_up: [f32; 3],
        /// At most this many scattering events per path (0 = emitters seen directly only).
        pub max_bounces: u32,
        pub camera_forward: [f32; 3],
        pub seed: u32,
        pub width: u32,
        pub height: u32,
        /// Russian roulette starts after this many scattering events.
        pub rr_start_bounce: u32,
        /// Ray offset along the geometric normal (`OffsetMode::Fixed`), in world units: absolute,
        /// not scaled by the scene (`RenderSettings::ray_offset`).
        pub ray_offset: f32,
        /// Constant environment radiance × scale (used when there is no environment map).
        pub env_color: [f32; 3],
        /// Environment map scale.
        pub env_scale: f32,
        pub env_width: u32,
        pub env_height: u32,
        /// Shadow rays stop at distance × (1 − tmax_epsilon).
        pub tmax_epsilon: f32,
        /// Lights in the light list (0: NEE has nothing to sample).
        pub light_count: u32,
        /// `LIGHT_SAMPLER_*`.
        pub light_sampler: u32,
        /// `TRIANGLE_SAMPLING_*`.
        pub triangle_sampling: u32,
        /// `MIS_HEURISTIC_*`.
        pub mis_heuristic: u32,
        /// `OFFSET_MODE_*`.
        pub offset_mode: u32,
        /// Index of the environment in the light list, or `NO_LIGHT`.
        pub environment_light: u32,
        /// Light points seen at |cos θ_light| below this are rejected (their solid-angle pdf
        /// would overflow).
        pub min_light_cos: f32,
        /// Debug switch: scales the light pdf the BSDF-hit side of MIS uses (1 = correct). A
        /// planted inconsistency that the MIS audit and the statistical tests must catch.
        pub debug_light_pdf_scale: f32,
        /// `SHADOW_END_*`: where shadow rays towards a light point end.
        pub shadow_end: u32,
        /// `SAMPLER_*`: the path's random numbers (`--sampler`).
        pub sampler_kind: u32,
        /// Light-list index of the first infinite light (directional, environment): the
        /// light tree holds the lights before it and chooses these beside itself.
        pub light_first_infinite: u32,
        /// ReSTIR (`RestirSettings`): `RESTIR_MODE_*`, initial candidates, spatial
        /// neighbours and radius (pixels), history clamp (× M; 0 = no temporal reuse) and
        /// samples per independent chain.
        pub restir_mode: u32,
        pub restir_candidates: u32,
        /// `LIGHT_SAMPLER_*` of ReSTIR's initial candidates (uniform, power or tree).
        pub restir_source: u32,
        pub restir_neighbours: u32,
        pub restir_radius: f32,
        pub restir_history: u32,
        pub restir_chain: u32,
        /// `RESTIR_WEIGHTS_*`: the unbiased mode's MIS weights (1/Z or balance heuristic).
        pub restir_weights: u32,
        /// Device address of the reservoirs: three `GpuReservoir` per pixel, in three
        /// planes (initial/temporal, spatial = the one shaded, history).
        pub reservoirs: u64,
        /// Device address of the camera-ray hits ReSTIR's initial phase stores (one
        /// `GpuPathPayload` per pixel) for the integrator's first vertex.
        pub primary_hits: u64,
        /// ReSTIR's temporal reuse after a camera move: the camera the history plane was
        /// written from (origin, tan(vfov / 2), right, up, forward). Sample 0 after the move
        /// finds a pixel's history by projecting its hit into this camera.
        pub history_camera_origin: [f32; 3],
        pub history_tan_half_vfov: f32,
        pub history_camera_right: [f32; 3],
        /// 1: the camera moved since the history plane was written (sample 0 reprojects).
        pub restir_history_moved: u32,
        pub history_camera_up: [f32; 3],
        /// Where sample 0 sits in its chain: a chain carries on across a camera move, so the
        /// move does not drop the history (`restir_chain` counts from here).
        pub restir_chain_offset: u32,
        pub history_camera_forward: [f32; 3],
        /// `RESTIR_VISIBILITY_*`: visibility reuse, or visibility at shading only.
        pub restir_visibility: u32,
        /// 1: the samples form two independent halves (`RenderSettings::error_estimate`):
        /// half 0's mean is accumulated at `half_accumulation` (one vec4 per pixel: mean, n).
        pub error_estimate: u32,
        /// NEE samples per vertex (`RenderSettings::light_samples`), at the first
        /// `light_samples_depth` vertices (0: at all); one after them.
        pub light_samples: u32,
        pub half_accumulation: u64,
        pub light_samples_depth: u32,
        pub _reserved: u32,
    }
}

gpu_struct! {
    /// Push constants of one progressive pass.
    pub struct GpuPassConstants {
        /// Global index of the first sample this pass takes in every pixel.
        pub first_sample: u32,
        /// Samples per pixel this pass takes.
        pub sample_count: u32,
        /// Pixel of launch (0, 0): a pass may cover a band of rows, a probe one pixel.
        pub pixel_offset: [u32; 2],
        /// PROBE variant: the first this many samples are recorded vertex by vertex.
        pub probe_detail_samples: u32,
        /// Pixels (width, rows) the launch covers: a compute dispatch rounds up to whole
        /// 8×8 groups and skips the invocations past them (`--backend query`).
        pub launch_size: [u32; 2],
        /// RESTIR variants: `RESTIR_PHASE_*` (0 = the integrator itself).
        pub restir_phase: u32,
        /// The measurement kernels' argument block (`GpuReorderArgs` of
        /// shaders/reorder_bench.comp.glsl) by device address; 0 for renders.
        pub kernel_args: u64,
    }
}

gpu_struct! {
    /// The ray-reordering measurement's buffers and parameters (shaders/reorder_bench.comp.glsl,
    /// `Renderer::reorder_benchmark`): one wave of bounce rays, traced in the integrator's
    /// order and after a counting sort by a coherence key.
    pub struct GpuReorderArgs {
        /// `GpuQueuedRay` per ray in the integrator's order: ray s·P + p is sample s of pixel p.
        pub rays: u64,
        /// The coherence key of each ray (its top `key_bits` bits).
        pub keys: u64,
        /// 2^`key_bits` counters: the keys' histogram, then each key's next slot.
        pub bins: u64,
        /// The rays sorted by key (`GpuQueuedRay`).
        pub sorted: u64,
        /// One word per ray, written by the trace kernels so the traversal cannot be elided.
        pub results: u64,
        /// Rays in the wave (samples × pixels).
        pub ray_count: u32,
        /// `REORDER_KEY_*`: what the key orders by first.
        pub key_kind: u32,
        /// The scene's bounds: origins are quantised in them for the key's Morton code.
        pub bounds_min: [f32; 3],
        /// Samples per pixel in the wave (rays per invocation of the trace kernels).
        pub samples: u32,
        pub bounds_extent: [f32; 3],
        /// Bits of the key in use (6..=`REORDER_KEY_BITS`): the key's top bits, 2^bits bins.
        pub key_bits: u32,
    }
}

gpu_struct! {
    /// A node of the software BVH (`--backend software`, `scene::bvh`): both children's
    /// bounds, so that one visit tests two boxes (Aila and Laine's layout for lock-step lanes).
    /// A child whose `count` is 0 is the node at `index`; otherwise it is a leaf of `count`
    /// triangles from `index` in the triangle list. An empty child is a box no ray meets.
    pub struct GpuBvhNode {
        pub left_min: [f32; 3],
        pub left_index: u32,
        pub left_max: [f32; 3],
        pub left_count: u32,
        pub right_min: [f32; 3],
        pub right_index: u32,
        pub right_max: [f32; 3],
        pub right_count: u32,
    }
}

gpu_struct! {
    /// A triangle of the software BVH in world space (the instance transform applied), with
    /// where it came from: the hit is rebuilt from the instance's own vertices (`surface_hit`)
    /// as on the hardware paths. What the triangle test reads comes first: read as 64-bit
    /// words (`glsl_word_loader`), the last word — instance and primitive — is loaded only for
    /// the hit (and for alpha-masked candidates), not for every test.
    pub struct GpuBvhTriangle {
        pub v0: [f32; 3],
        pub v1: [f32; 3],
        pub v2: [f32; 3],
        /// `BVH_TRIANGLE_*`.
        pub flags: u32,
        /// Index of the instance (`GpuInstance`, the TLAS's custom index).
        pub instance: u32,
        /// The triangle's index in its mesh.
        pub primitive: u32,
    }
}

gpu_struct! {
    /// An instance's transform both ways, as the ray query's
    /// `rayQueryGetIntersectionObjectToWorldEXT` / `WorldToObject` give it (mat4x3 columns).
    pub struct GpuInstanceTransform {
        pub object_to_world_0: [f32; 3],
        pub object_to_world_1: [f32; 3],
        pub object_to_world_2: [f32; 3],
        pub object_to_world_3: [f32; 3],
        pub world_to_object_0: [f32; 3],
        pub world_to_object_1: [f32; 3],
        pub world_to_object_2: [f32; 3],
        pub world_to_object_3: [f32; 3],
    }
}

gpu_struct! {
    /// A ray waiting to be traced (the reordering measurement's queue). `tmax` 0: no ray (its
    /// camera ray escaped); such rays sort last and are not traced.
    pub struct GpuQueuedRay {
        pub origin: [f32; 3],
        pub tmax: f32,
        pub direction: [f32; 3],
        /// The ray's place in the integrator's order.
        pub index: u32,
    }
}

/// The most spatial neighbours ReSTIR combines (the shader's fixed-size input array).
pub const RESTIR_MAX_NEIGHBOURS: u32 = 8;

/// `GpuPassConstants::restir_phase`: the integrator alone (a probe, or shading after the
/// phases below), ReSTIR's first launch of a sample (camera ray, initial candidates, temporal
/// reuse), its second (spatial reuse, then the integrator shades the result).
pub const RESTIR_PHASE_SHADE: u32 = 0;
pub const RESTIR_PHASE_INITIAL: u32 = 1;
pub const RESTIR_PHASE_SPATIAL: u32 = 2;

/// The smallest GGX α used: below it the NDF's peak no longer fits comfortably in f32
/// (D(h = n) = 1/(π α²)); a rougher-than-asked highlight by < 1e-3 is invisible.
pub const MIN_GGX_ALPHA: f32 = 1e-3;

/// Bits of the reordering measurement's full coherence key (65 536 bins); a wave may use its
/// top `GpuReorderArgs::key_bits`.
pub const REORDER_KEY_BITS: u32 = 16;
/// Key: direction octant (3 bits), direction within it (6 bits), origin Morton code (7 bits).
pub const REORDER_KEY_DIRECTION_FIRST: u32 = 0;
/// Key: origin Morton code (12 bits: 4 per axis), then direction octant (3 bits) and one bit
/// of direction.
pub const REORDER_KEY_ORIGIN_FIRST: u32 = 1;

gpu_struct! {
    /// One TLAS instance's mesh data (indexed by `gl_InstanceCustomIndexEXT`). Addresses are
    /// buffer device addresses of tightly packed `vec3` positions/normals, `uvec3` indices and
    /// `uint` per-triangle material ids.
    pub struct GpuInstance {
        pub positions: u64,
        pub indices: u64,
        /// 0 when the mesh has no vertex normals (flat shading).
        pub normals: u64,
        pub material_ids: u64,
        /// Per-triangle index into the light list (`NO_LIGHT` = not emissive); 0 when the
        /// instance has no emissive triangle.
        pub light_ids: u64,
        /// Per-vertex texture coordinates (`vec2`, glTF TEXCOORD_0 / OBJ `vt`); 0 = none.
        pub uvs: u64,
        /// Per-vertex tangents (`vec4`: xyz and the bitangent's sign, MikkTSpace); 0 = none.
        pub tangents: u64,
        pub triangle_count: u32,
        pub _reserved: u32,
    }
}

gpu_struct! {
    /// A material (see `materials::Material`, the CPU twin, for meanings).
    pub struct GpuMaterial {
        /// Lambert albedo, metal/rough base colour.
        pub base_color: [f32; 3],
        /// One of the `MATERIAL_*` constants.
        pub kind: u32,
        /// Emitted radiance (front side only).
        pub emission: [f32; 3],
        /// GGX α = roughness², already clamped.
        pub alpha: f32,
        /// Reflectance of the delta lobes (mirror; dielectric reflection tint).
        pub specular: [f32; 3],
        pub metallic: f32,
        /// Dielectric transmission tint.
        pub transmittance: [f32; 3],
        /// Index of refraction behind the front face.
        pub ior: f32,
        /// Metal/rough: KHR_materials_transmission's factor.
        pub transmission: f32,
        /// Absorption coefficient of the medium behind the front face (per world unit).
        pub absorption: [f32; 3],
        /// Indices into the texture array (`NO_TEXTURE`: none), and per texture the UV
        /// transform as two rows (u' = row_u · (u, v, 1), v' = row_v · (u, v, 1)).
        pub base_color_texture: u32,
        pub metal_rough_texture: u32,
        pub normal_texture: u32,
        pub emissive_texture: u32,
        pub base_color_uv_u: [f32; 3],
        pub normal_scale: f32,
        pub base_color_uv_v: [f32; 3],
        /// The roughness factor (`alpha` is its clamped square; a metallic-roughness texture
        /// multiplies this before squaring).
        pub roughness: f32,
        pub metal_rough_uv_u: [f32; 3],
        /// glTF alphaMode MASK: the cutoff (< 0: opaque).
        pub alpha_cutoff: f32,
        pub metal_rough_uv_v: [f32; 3],
        /// baseColorFactor's alpha.
        pub base_alpha: f32,
        pub normal_uv_u: [f32; 3],
        pub _reserved3: u32,
        pub normal_uv_v: [f32; 3],
        pub _reserved4: u32,
        pub emissive_uv_u: [f32; 3],
        pub _reserved5: u32,
        pub emissive_uv_v: [f32; 3],
        pub _reserved6: u32,
    }
}

gpu_struct! {
    /// Counters every pass adds to (read back for statistics and tests).
    pub struct GpuCounters {
        /// Samples whose radiance was NaN or ±Inf: dropped from the average and counted.
        pub nonfinite_samples: u32,
        /// Rays traced this pass: low 32 bits, and the carries out of them (a 64-bit count
        /// from 32-bit atomics, which every device has).
        pub rays_traced_low: u32,
        pub rays_traced_high: u32,
        pub _reserved: u32,
    }
}

gpu_struct! {
    /// One entry of the light list (see `lights::Light` for meanings per kind).
    pub struct GpuLight {
        /// Triangle: vertex 0 (world). Point, spot: position.
        pub p0: [f32; 3],
        /// One of the `LIGHT_*` constants.
        pub kind: u32,
        pub p1: [f32; 3],
        /// Triangle: world-space area.
        pub area: f32,
        pub p2: [f32; 3],
        /// Spot: cosine of the inner cone angle.
        pub cos_inner: f32,
        /// Triangle: emitted radiance. Point, spot: intensity (W/sr). Directional: irradiance.
        pub emission: [f32; 3],
        /// Spot: cosine of the outer cone angle.
        pub cos_outer: f32,
        /// Triangle: unit front normal. Spot: axis. Directional: direction of travel.
        pub normal: [f32; 3],
        /// Triangle: the TLAS instance and primitive it is (for shadow-ray classification).
        pub instance: u32,
        pub primitive: u32,
        /// Triangle: bound on the difference between these vertices and the ones the ray
        /// tracer intersects (see `lights::Light::Triangle`).
        pub vertex_error: f32,
    }
}

gpu_struct! {
    /// One bucket of the light alias table (`lights::LightSelection`): of the 32-bit words of
    /// bucket i, the first `keep` pick light i and the rest pick `alias`; `pmf` is light i's
    /// exact selection probability under the power sampler.
    pub struct GpuAliasEntry {
        pub keep: u32,
        pub alias: u32,
        pub pmf: f32,
        pub _reserved: u32,
    }
}

gpu_struct! {
    /// One node of the light tree (`lights::LightTree`), depth-first: an interior node's first
    /// child follows it, `child_or_light` is its second; a leaf's `child_or_light` is its light.
    pub struct GpuLightTreeNode {
        pub bounds_min: [f32; 3],
        /// Total power of the node's lights.
        pub phi: f32,
        pub bounds_max: [f32; 3],
        /// Cosine of the half-angle of the cone of emission normals around `w`.
        pub cos_theta_o: f32,
        pub w: [f32; 3],
        /// Cosine of the spread of emission around each normal.
        pub cos_theta_e: f32,
        pub child_or_light: u32,
        /// `LIGHT_TREE_LEAF` | `LIGHT_TREE_TWO_SIDED`.
        pub flags: u32,
        /// sin θ_o = √(1 − cos² θ_o), precomputed: the importance needs it at every visit.
        pub sin_theta_o: f32,
        /// The squared radius of the bounds' sphere, (|diagonal|/2)²: the angle under which
        /// the node is seen and the floor of its distance term (`tree::distance_squared`)
        /// both need it, precomputed for the same reason.
        pub radius2: f32,
    }
}

gpu_struct! {
    /// A ReSTIR reservoir (`shaders/lib/restir.glsl`): the light sample it holds, its weights,
    /// and the primary-hit surface it belongs to (what a neighbour needs to evaluate and test
    /// it). `light` = `NO_LIGHT`: empty; `material` = `NO_MATERIAL`: no usable surface.
    pub struct GpuReservoir {
        /// Triangle, point, spot light: the light point; directional, environment: the
        /// direction towards the light.
        pub y: [f32; 3],
        pub light: u32,
        /// Σ of the resampling weights seen.
        pub w_sum: f32,
        /// Candidates represented (a float: histories are clamped to a multiple).
        pub m: f32,
        /// Unbiased contribution weight: estimates 1 / p(y) in the light's measure.
        pub w: f32,
        /// p̂(y) at this reservoir's surface (luminance of the unshadowed integrand).
        pub target: f32,
        pub position: [f32; 3],
        pub material: u32,
        /// Geometric normal on the camera's side.
        pub normal: [f32; 3],
        /// Distance from the camera.
        pub depth: f32,
        pub shading_normal: [f32; 3],
        pub _reserved0: u32,
        /// Unit direction towards the camera.
        pub wo: [f32; 3],
        pub _reserved1: u32,
        /// Rounding bound of `position` (for ray origins).
        pub position_error: [f32; 3],
        pub _reserved2: u32,
        /// The surface's BSDF parameters with its textures applied (the material's own
        /// factors where it has none): what `material_at(material)` would give untextured.
        pub base_color: [f32; 3],
        pub alpha: f32,
        pub metallic: f32,
        pub _reserved3: [u32; 3],
    }
}

gpu_struct! {
    /// What a path ray found (the ray payload, `shaders/lib/hit.glsl` fills it); under ReSTIR
    /// also stored per pixel: the initial phase's camera-ray hit, which the integrator reads
    /// instead of tracing the same ray again.
    pub struct GpuPathPayload {
        /// World-space hit point (interpolated from the vertices).
        pub position: [f32; 3],
        /// 0: the ray escaped.
        pub hit: u32,
        /// Unit geometric normal on the front (counter-clockwise) side.
        pub geo_normal: [f32; 3],
        pub material: u32,
        /// Unit interpolated vertex normal (= geo_normal without normals).
        pub shading_normal: [f32; 3],
        pub primitive: u32,
        /// For escaped rays: environment radiance along the ray.
        pub env_radiance: [f32; 3],
        pub instance: u32,
        /// Bound on |position − the true point on the triangle|, per axis.
        pub position_error: [f32; 3],
        /// Index in the light list of the hit triangle, or `NO_LIGHT`.
        pub light: u32,
        /// Interpolated TEXCOORD_0 (0 without).
        pub uv: [f32; 2],
        /// The triangle's uv area over its world area (0 without uvs).
        pub uv_area_ratio: f32,
        /// World tangent (along +u) and bitangent of the normal map's frame (0 without tangents).
        pub tangent: [f32; 3],
        pub bitangent: [f32; 3],
    }
}

gpu_struct! {
    /// Per-light NEE statistics (`RenderSettings::light_stats`), added to atomically.
    pub struct GpuLightStats {
        /// Times NEE selected this light.
        pub selections: u32,
        /// Of those, shadow rays that reached it.
        pub unoccluded: u32,
        /// Σ luminance of its NEE contributions as added to beauty (throughput × MIS weight included).
        pub contribution: f32,
        /// The same before MIS weights.
        pub contribution_unweighted: f32,
    }
}

gpu_struct! {
    /// One probed sample (`Renderer::probe`): its radiance and how many vertices it recorded.
    pub struct GpuProbeSample {
        pub radiance: [f32; 3],
        pub vertex_count: u32,
    }
}

gpu_struct! {
    /// One vertex of a probed sample, with the estimator events there (see `render::probe`).
    /// Vertex k is where the ray after k scattering events ended: a surface, or the
    /// environment (`PROBE_SURFACE` unset; `position` is then the ray direction).
    pub struct GpuProbeVertex {
        pub position: [f32; 3],
        pub material: u32,
        /// Path throughput on arrival (camera: 1).
        pub throughput: [f32; 3],
        /// `PROBE_*` flags.
        pub flags: u32,
        /// NEE at this vertex: light index, selection pmf, light pdf (solid angle, selection
        /// excluded), BSDF pdf of the same direction (solid angle), its MIS weight and the
        /// weight the BSDF-hit side would give that direction.
        pub nee_light: u32,
        pub nee_pmf: f32,
        pub nee_pdf_light: f32,
        pub nee_pdf_bsdf: f32,
        pub nee_weight: f32,
        pub nee_weight_bsdf_side: f32,
        /// `PROBE_NEE_*` status: traced, or why no shadow ray was traced.
        pub nee_status: u32,
        /// `SHADOW_HIT_*` of an occluded shadow ray.
        pub nee_blocker: u32,
        /// Added to the pixel (throughput × weight included), and before the MIS weight.
        pub nee_contribution: [f32; 3],
        /// Emitter found by the ray arriving here: light index (`NO_LIGHT`: not in the list).
        pub hit_light: u32,
        pub nee_contribution_unweighted: [f32; 3],
        pub hit_pmf: f32,
        pub hit_contribution: [f32; 3],
        pub hit_pdf_light: f32,
        pub hit_contribution_unweighted: [f32; 3],
        pub hit_pdf_bsdf: f32,
        pub hit_weight: f32,
        /// `PROBE_RESTIR`: the reservoir ReSTIR shaded here (its light is `nee_light`, its
        /// contribution `nee_contribution`): W and M.
        pub restir_w: f32,
        pub restir_m: f32,
        pub _reserved: u32,
    }
}

gpu_struct! {
    /// Per-light totals over all probed samples of the pixel.
    pub struct GpuProbeLightStats {
        pub nee_selections: u32,
        pub nee_unoccluded: u32,
        /// Σ luminance added to the pixel by NEE with this light / by rays (camera or BSDF) hitting it.
        pub nee_contribution: f32,
        pub emitter_hit_contribution: f32,
    }
}

gpu_struct! {
    /// Push constants of the inspector's display pass (`shaders/display.frag.glsl`) and of its
    /// scalar read-out (`display_scalar.comp.glsl`): which layer of which accumulation, mapped how.
    pub struct GpuDisplayParams {
        /// Device addresses of A's and B's accumulation and AOV buffers (B = A outside
        /// compare mode), as in `GpuFrameParams`.
        pub accumulation_a: u64,
        pub aov_a: u64,
        pub accumulation_b: u64,
        pub aov_b: u64,
        /// The image's rectangle in framebuffer pixels.
        pub viewport_origin: [f32; 2],
        pub viewport_size: [f32; 2],
        /// Resolution of the accumulation buffers.
        pub image_size: [u32; 2],
        /// `DISPLAY_LAYER_*`.
        pub layer: u32,
        /// Shader AOV: its slot and the slot count per pixel.
        pub aov_slot: u32,
        pub aov_count: u32,
        /// `DISPLAY_NORM_*` (how the AOV's vec4 sum becomes a value; see `render::aov`).
        pub normalization: u32,
        /// `DISPLAY_MAP_*`.
        pub mapping: u32,
        /// Radiance multiplier (2^EV) for `DISPLAY_MAP_TONEMAP`.
        pub exposure: f32,
        /// False-colour range (`DISPLAY_MAP_FALSE_COLOUR`) or ± range of the difference view.
        pub range_min: f32,
        pub range_max: f32,
        /// `DISPLAY_COMPARE_*`.
        pub compare: u32,
        /// Split position as a fraction of the viewport width (`DISPLAY_COMPARE_SPLIT`).
        pub split: f32,
        /// Paint pixels with dropped non-finite samples magenta.
        pub nan_highlight: u32,
        /// Encode sRGB in the shader (UNORM swapchain formats).
        pub encode_srgb: u32,
        pub _reserved: [u32; 2],
    }
}

/// Display layers, mappings and compare modes (`GpuDisplayParams`).
pub const DISPLAY_LAYER_BEAUTY: u32 = 0;
pub const DISPLAY_LAYER_VARIANCE: u32 = 1;
pub const DISPLAY_LAYER_SPP: u32 = 2;
pub const DISPLAY_LAYER_NAN_INF: u32 = 3;
pub const DISPLAY_LAYER_AOV: u32 = 4;
pub const DISPLAY_NORM_PER_SAMPLE: u32 = 0;
pub const DISPLAY_NORM_PER_EVENT: u32 = 1;
pub const DISPLAY_NORM_FIRST_SAMPLE: u32 = 2;
pub const DISPLAY_NORM_CLASS_FRACTIONS: u32 = 3;
pub const DISPLAY_MAP_TONEMAP: u32 = 0;
pub const DISPLAY_MAP_FALSE_COLOUR: u32 = 1;
pub const DISPLAY_MAP_COLOUR: u32 = 2;
pub const DISPLAY_MAP_NORMAL: u32 = 3;
pub const DISPLAY_COMPARE_OFF: u32 = 0;
pub const DISPLAY_COMPARE_SPLIT: u32 = 1;
pub const DISPLAY_COMPARE_DIFFERENCE: u32 = 2;

/// Bindings of the display set (set 0 of the scalar read-out; the accumulations are reached
/// by address).
pub mod display_binding {
    pub const SCALARS: u32 = 0;
}

/// Every binding of the display set.
pub const DISPLAY_BINDINGS: &[(&str, u32, BindingKind)] =
    &[("DISPLAY_BINDING_SCALARS", display_binding::SCALARS, BindingKind::StorageBuffer)];

/// Probe buffer sizes: samples recorded in detail, vertices recorded per sample.
pub const PROBE_MAX_SAMPLES: u32 = 64;
pub const PROBE_MAX_VERTICES: u32 = 32;
/// `GpuProbeVertex::flags`.
pub const PROBE_SURFACE: u32 = 1;
pub const PROBE_HAS_NEE: u32 = 2;
pub const PROBE_NEE_VISIBLE: u32 = 4;
pub const PROBE_NEE_DELTA: u32 = 8;
pub const PROBE_HAS_HIT: u32 = 16;
pub const PROBE_RESTIR: u32 = 32;
/// `GpuProbeVertex::nee_status`.
pub const PROBE_NEE_TRACED: u32 = 0;
pub const PROBE_NEE_NO_LIGHT: u32 = 1;
pub const PROBE_NEE_SAMPLE_FAILED: u32 = 2;
pub const PROBE_NEE_BELOW_SURFACE: u32 = 3;
pub const PROBE_NEE_BSDF_ZERO: u32 = 4;
/// What blocked a shadow ray (`shadow_class` AOV, probe).
pub const SHADOW_HIT_OWN_TRIANGLE: u32 = 0;
pub const SHADOW_HIT_LIGHT_TRIANGLE: u32 = 1;
pub const SHADOW_HIT_NEAR_LIGHT: u32 = 2;
pub const SHADOW_HIT_OCCLUDER: u32 = 3;

/// Material kinds (`GpuMaterial::kind`).
pub const MATERIAL_LAMBERT: u32 = 0;
pub const MATERIAL_MIRROR: u32 = 1;
pub const MATERIAL_METAL_ROUGH: u32 = 2;
pub const MATERIAL_DIELECTRIC: u32 = 3;

/// Light kinds (`GpuLight::kind`).
pub const LIGHT_TRIANGLE: u32 = 0;
pub const LIGHT_POINT: u32 = 1;
pub const LIGHT_SPOT: u32 = 2;
pub const LIGHT_DIRECTIONAL: u32 = 3;
pub const LIGHT_ENVIRONMENT: u32 = 4;
/// `GpuLightTreeNode::flags`: the node is a leaf (one light).
pub const LIGHT_TREE_LEAF: u32 = 1;
/// `GpuLightTreeNode::flags`: the node's lights emit on both sides.
pub const LIGHT_TREE_TWO_SIDED: u32 = 2;
/// `GpuBvhTriangle::flags`: single-sided (culled from behind by every ray, as the TLAS's
/// instances without `TRIANGLE_FACING_CULL_DISABLE`).
pub const BVH_TRIANGLE_CULL_BACK: u32 = 1;
/// `GpuBvhTriangle::flags`: the instance transform mirrors (negative determinant), so the
/// world-space winding is the object-space winding reversed.
pub const BVH_TRIANGLE_MIRRORED: u32 = 2;
/// `GpuBvhTriangle::flags`: alpha-masked material (a candidate hit counts where it is solid).
pub const BVH_TRIANGLE_ALPHA: u32 = 4;
/// The software traversal's stack (entries per lane); `scene::bvh` builds no deeper tree.
pub const BVH_STACK_SIZE: u32 = 64;
/// "No light" in light-id buffers and `GpuFrameParams::environment_light`.
pub const NO_LIGHT: u32 = u32::MAX;
/// "No texture" in `GpuMaterial`'s texture indices.
pub const NO_TEXTURE: u32 = u32::MAX;
/// "No material" (a probed vertex where the ray escaped).
pub const NO_MATERIAL: u32 = u32::MAX;

/// Solid-angle sampling of triangle lights (see `sampling::spherical_triangle`): area
/// sampling below `MIN_SPHERICAL_SOLID_ANGLE`, Arvo's construction up to
/// `REJECTION_SOLID_ANGLE`, rejection from the hemisphere (at most `REJECTION_TRIES` tries)
/// above it, up to the whole hemisphere.
pub const MIN_SPHERICAL_SOLID_ANGLE: f32 = 0.05;
pub const REJECTION_SOLID_ANGLE: f32 = 2.0;
pub const REJECTION_TRIES: u32 = 32;

/// The floor of the light tree's distance term, as a fraction of a node's squared radius
/// (`lights::tree::distance_squared`).
pub const LIGHT_TREE_DISTANCE_FLOOR: f32 = 0.01;

/// Every float constant the shaders share, by GLSL name.
pub const FLOAT_CONSTANTS: &[(&str, f32)] = &[
    ("MIN_SPHERICAL_SOLID_ANGLE", MIN_SPHERICAL_SOLID_ANGLE),
    ("REJECTION_SOLID_ANGLE", REJECTION_SOLID_ANGLE),
    ("MIN_GGX_ALPHA", MIN_GGX_ALPHA),
    ("LIGHT_TREE_DISTANCE_FLOOR", LIGHT_TREE_DISTANCE_FLOOR),
];

/// Every integer constant the shaders share, by GLSL name.
pub const CONSTANTS: &[(&str, u32)] = &[
    ("MATERIAL_LAMBERT", MATERIAL_LAMBERT),
    ("MATERIAL_MIRROR", MATERIAL_MIRROR),
    ("MATERIAL_METAL_ROUGH", MATERIAL_METAL_ROUGH),
    ("MATERIAL_DIELECTRIC", MATERIAL_DIELECTRIC),
    ("LIGHT_TRIANGLE", LIGHT_TRIANGLE),
    ("LIGHT_POINT", LIGHT_POINT),
    ("LIGHT_SPOT", LIGHT_SPOT),
    ("LIGHT_DIRECTIONAL", LIGHT_DIRECTIONAL),
    ("LIGHT_ENVIRONMENT", LIGHT_ENVIRONMENT),
    ("NO_LIGHT", NO_LIGHT),
    ("NO_MATERIAL", NO_MATERIAL),
    ("NO_TEXTURE", NO_TEXTURE),
    ("RESTIR_PHASE_SHADE", RESTIR_PHASE_SHADE),
    ("RESTIR_PHASE_INITIAL", RESTIR_PHASE_INITIAL),
    ("RESTIR_PHASE_SPATIAL", RESTIR_PHASE_SPATIAL),
    ("RESTIR_MAX_NEIGHBOURS", RESTIR_MAX_NEIGHBOURS),
    ("LIGHT_TREE_LEAF", LIGHT_TREE_LEAF),
    ("BVH_TRIANGLE_CULL_BACK", BVH_TRIANGLE_CULL_BACK),
    ("BVH_TRIANGLE_MIRRORED", BVH_TRIANGLE_MIRRORED),
    ("BVH_TRIANGLE_ALPHA", BVH_TRIANGLE_ALPHA),
    ("BVH_STACK_SIZE", BVH_STACK_SIZE),
    ("LIGHT_TREE_TWO_SIDED", LIGHT_TREE_TWO_SIDED),
    ("SAMPLER_DIMENSIONS_PER_BOUNCE", crate::sampling::sobol::DIMENSIONS_PER_BOUNCE),
    ("SAMPLER_CAMERA_DIMENSION", crate::sampling::sobol::CAMERA_DIMENSION),
    ("SAMPLER_SLOT_LIGHT_SELECT", crate::sampling::sobol::Slot::LightSelect as u32),
    ("SAMPLER_SLOT_LIGHT_POINT", crate::sampling::sobol::Slot::LightPoint as u32),
    ("SAMPLER_SLOT_LOBE", crate::sampling::sobol::Slot::Lobe as u32),
    ("SAMPLER_SLOT_DIRECTION", crate::sampling::sobol::Slot::Direction as u32),
    ("SAMPLER_SLOT_ROULETTE", crate::sampling::sobol::Slot::Roulette as u32),
    ("PROBE_MAX_SAMPLES", PROBE_MAX_SAMPLES),
    ("PROBE_MAX_VERTICES", PROBE_MAX_VERTICES),
    ("PROBE_SURFACE", PROBE_SURFACE),
    ("PROBE_HAS_NEE", PROBE_HAS_NEE),
    ("PROBE_NEE_VISIBLE", PROBE_NEE_VISIBLE),
    ("PROBE_NEE_DELTA", PROBE_NEE_DELTA),
    ("PROBE_HAS_HIT", PROBE_HAS_HIT),
    ("PROBE_RESTIR", PROBE_RESTIR),
    ("PROBE_NEE_TRACED", PROBE_NEE_TRACED),
    ("PROBE_NEE_NO_LIGHT", PROBE_NEE_NO_LIGHT),
    ("PROBE_NEE_SAMPLE_FAILED", PROBE_NEE_SAMPLE_FAILED),
    ("PROBE_NEE_BELOW_SURFACE", PROBE_NEE_BELOW_SURFACE),
    ("PROBE_NEE_BSDF_ZERO", PROBE_NEE_BSDF_ZERO),
    ("REORDER_KEY_BITS", REORDER_KEY_BITS),
    ("REORDER_KEY_DIRECTION_FIRST", REORDER_KEY_DIRECTION_FIRST),
    ("REORDER_KEY_ORIGIN_FIRST", REORDER_KEY_ORIGIN_FIRST),
    ("SHADOW_HIT_OWN_TRIANGLE", SHADOW_HIT_OWN_TRIANGLE),
    ("SHADOW_HIT_LIGHT_TRIANGLE", SHADOW_HIT_LIGHT_TRIANGLE),
    ("SHADOW_HIT_NEAR_LIGHT", SHADOW_HIT_NEAR_LIGHT),
    ("SHADOW_HIT_OCCLUDER", SHADOW_HIT_OCCLUDER),
    ("REJECTION_TRIES", REJECTION_TRIES),
    ("DISPLAY_LAYER_BEAUTY", DISPLAY_LAYER_BEAUTY),
    ("DISPLAY_LAYER_VARIANCE", DISPLAY_LAYER_VARIANCE),
    ("DISPLAY_LAYER_SPP", DISPLAY_LAYER_SPP),
    ("DISPLAY_LAYER_NAN_INF", DISPLAY_LAYER_NAN_INF),
    ("DISPLAY_LAYER_AOV", DISPLAY_LAYER_AOV),
    ("DISPLAY_NORM_PER_SAMPLE", DISPLAY_NORM_PER_SAMPLE),
    ("DISPLAY_NORM_PER_EVENT", DISPLAY_NORM_PER_EVENT),
    ("DISPLAY_NORM_FIRST_SAMPLE", DISPLAY_NORM_FIRST_SAMPLE),
    ("DISPLAY_NORM_CLASS_FRACTIONS", DISPLAY_NORM_CLASS_FRACTIONS),
    ("DISPLAY_MAP_TONEMAP", DISPLAY_MAP_TONEMAP),
    ("DISPLAY_MAP_FALSE_COLOUR", DISPLAY_MAP_FALSE_COLOUR),
    ("DISPLAY_MAP_COLOUR", DISPLAY_MAP_COLOUR),
    ("DISPLAY_MAP_NORMAL", DISPLAY_MAP_NORMAL),
    ("DISPLAY_COMPARE_OFF", DISPLAY_COMPARE_OFF),
    ("DISPLAY_COMPARE_SPLIT", DISPLAY_COMPARE_SPLIT),
    ("DISPLAY_COMPARE_DIFFERENCE", DISPLAY_COMPARE_DIFFERENCE),
];

/// Descriptor binding indices of the one descriptor set (set 0): what a shader writes, the
/// acceleration structure and the textures. The scene's read-only tables are reached by
/// device address instead (`GpuFrameParams::instances` …).
pub mod binding {
    pub const TLAS: u32 = 0;
    pub const FRAME_PARAMS: u32 = 1;
    pub const COUNTERS: u32 = 2;
    pub const LIGHT_STATS: u32 = 3;
    pub const PROBE_SAMPLES: u32 = 4;
    pub const PROBE_VERTICES: u32 = 5;
    pub const PROBE_LIGHT_STATS: u32 = 6;
    pub const TEXTURES: u32 = 7;
}

/// What kind of descriptor a binding is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BindingKind {
    AccelerationStructure,
    StorageBuffer,
    /// An array of combined image samplers, as long as the scene has textures (at least 1).
    Textures,
}

/// Every binding of set 0, with its kind: the Vulkan descriptor set layout and the GLSL
/// `#define`s are both made from this list.
pub const BINDINGS: &[(&str, u32, BindingKind)] = &[
    ("BINDING_TLAS", binding::TLAS, BindingKind::AccelerationStructure),
    ("BINDING_FRAME_PARAMS", binding::FRAME_PARAMS, BindingKind::StorageBuffer),
    ("BINDING_COUNTERS", binding::COUNTERS, BindingKind::StorageBuffer),
    ("BINDING_LIGHT_STATS", binding::LIGHT_STATS, BindingKind::StorageBuffer),
    ("BINDING_PROBE_SAMPLES", binding::PROBE_SAMPLES, BindingKind::StorageBuffer),
    ("BINDING_PROBE_VERTICES", binding::PROBE_VERTICES, BindingKind::StorageBuffer),
    ("BINDING_PROBE_LIGHT_STATS", binding::PROBE_LIGHT_STATS, BindingKind::StorageBuffer),
    ("BINDING_TEXTURES", binding::TEXTURES, BindingKind::Textures),
];

/// The GLSL of every shared struct, constant and binding index (`shared_layout.glsl`).
pub fn glsl_header() -> String {
    let mut s = String::from("// Generated from src/base/gpu_types.rs — do not edit.\n");
    s.push_str("#ifndef NEELAB_SHARED_LAYOUT\n#define NEELAB_SHARED_LAYOUT\n");
    for (name, index, _) in BINDINGS {
        s.push_str(&format!("#define {name} {index}\n"));
    }
    for (name, index, _) in DISPLAY_BINDINGS {
        s.push_str(&format!("#define {name} {index}\n"));
    }
    for (name, value) in CONSTANTS.iter().chain(crate::setting::switches::glsl_constants().iter()) {
        s.push_str(&format!("#define {name} {value}u\n"));
    }
    for (name, value) in FLOAT_CONSTANTS {
        s.push_str(&format!("#define {name} {value:?}\n"));
    }
    for def in [
        GpuFrameParams::glsl_definition(),
        GpuPassConstants::glsl_definition(),
        GpuInstance::glsl_definition(),
        GpuMaterial::glsl_definition(),
        GpuCounters::glsl_definition(),
        GpuLight::glsl_definition(),
        GpuLightStats::glsl_definition(),
        GpuAliasEntry::glsl_definition(),
        GpuLightTreeNode::glsl_definition(),
        GpuReservoir::glsl_definition(),
        GpuPathPayload::glsl_definition(),
        GpuProbeSample::glsl_definition(),
        GpuProbeVertex::glsl_definition(),
        GpuProbeLightStats::glsl_definition(),
        GpuDisplayParams::glsl_definition(),
        GpuReorderArgs::glsl_definition(),
        GpuQueuedRay::glsl_definition(),
        GpuBvhNode::glsl_definition(),
        GpuBvhTriangle::glsl_definition(),
        GpuInstanceTransform::glsl_definition(),
    ] {
        s.push_str(&def);
    }
    // The word loaders need buffer references and 64-bit integers: only shaders that enable
    // both (common.glsl) define SHARED_WORD_LOADERS before including this header.
    s.push_str("#ifdef SHARED_WORD_LOADERS\n");
    s.push_str(
        "layout(buffer_reference, scalar, buffer_reference_align = 8) readonly buffer SharedWords { uint64_t v[]; };\n",
    );
    for loader in [
        GpuBvhNode::glsl_word_loader(),
        GpuBvhTriangle::glsl_word_loader(),
        GpuInstance::glsl_word_loader(),
        GpuMaterial::glsl_word_loader(),
        GpuLight::glsl_word_loader(),
        GpuAliasEntry::glsl_word_loader(),
        GpuLightTreeNode::glsl_word_loader(),
        GpuInstanceTransform::glsl_word_loader(),
    ] {
        s.push_str(&loader);
    }
    s.push_str("#endif\n");
    s.push_str("#endif\n");
    s
}

/// The shared structs by name with their Rust layout and size, for the layout test.
pub fn all_structs() -> Vec<(&'static str, Vec<GlslField>, usize)> {
    fn entry<T: GlslStruct>() -> (&'static str, Vec<GlslField>, usize) {
        (T::NAME, T::fields(), std::mem::size_of::<T>())
    }
    vec![
        entry::<GpuFrameParams>(),
        entry::<GpuPassConstants>(),
        entry::<GpuInstance>(),
        entry::<GpuMaterial>(),
        entry::<GpuCounters>(),
        entry::<GpuLight>(),
        entry::<GpuLightStats>(),
        entry::<GpuAliasEntry>(),
        entry::<GpuLightTreeNode>(),
        entry::<GpuReservoir>(),
        entry::<GpuPathPayload>(),
        entry::<GpuProbeSample>(),
        entry::<GpuProbeVertex>(),
        entry::<GpuProbeLightStats>(),
        entry::<GpuDisplayParams>(),
        entry::<GpuReorderArgs>(),
        entry::<GpuQueuedRay>(),
        entry::<GpuBvhNode>(),
        entry::<GpuBvhTriangle>(),
        entry::<GpuInstanceTransform>(),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_declares_every_struct_and_binding() {
        let h = glsl_header();
        for (name, _, _) in all_structs() {
            assert!(h.contains(&format!("struct {name} {{")), "{name} missing");
        }
        for (name, index, _) in BINDINGS {
            assert!(h.contains(&format!("#define {name} {index}\n")));
        }
    }

    /// The loader takes each member from the words its offset names: 32-bit members from one
    /// half of a word, 64-bit members from a whole one.
    #[test]
    fn word_loaders_take_members_from_their_words() {
        let node = GpuBvhNode::glsl_word_loader();
        assert!(node.starts_with("GpuBvhNode load_GpuBvhNode(uint64_t table, uint index) {\n"));
        assert!(node.contains("SharedWords(table + uint64_t(index) * 64ul)"), "{node}");
        for line in [
            "uvec2 w7 = unpackUint2x32(t.v[7]);",
            "s.left_min = uintBitsToFloat(uvec3(w0.x, w0.y, w1.x));",
            "s.left_index = w1.y;",
            "s.right_max = uintBitsToFloat(uvec3(w6.x, w6.y, w7.x));",
            "s.right_count = w7.y;",
        ] {
            assert!(node.contains(line), "{line} not in\n{node}");
        }
        assert!(!node.contains("w8"), "{node}");
        let instance = GpuInstance::glsl_word_loader();
        assert!(instance.contains("s.positions = packUint2x32(uvec2(w0.x, w0.y));"), "{instance}");
        assert!(instance.contains("s.triangle_count = w7.x;"), "{instance}");
        let header = glsl_header();
        assert!(header.contains(&node) && header.contains(&instance));
    }

    #[test]
    fn binding_indices_are_unique() {
        for list in [BINDINGS, DISPLAY_BINDINGS] {
            let mut seen: Vec<u32> = list.iter().map(|b| b.1).collect();
            seen.sort_unstable();
            seen.dedup();
            assert_eq!(seen.len(), list.len());
        }
    }

    /// Push constants must fit the 128 bytes every Vulkan device guarantees.
    #[test]
    fn push_constants_fit_the_guaranteed_minimum() {
        assert!(std::mem::size_of::<GpuPassConstants>() <= 128);
        assert!(std::mem::size_of::<GpuDisplayParams>() <= 128);
    }
}
