//! OBJ + MTL: one mesh (one BLAS) per file with per-triangle materials, positions read in
//! f64 and rebased on the scene's render origin.
//!
//! Nothing of the file reaches a parser that could panic on it: every line is checked here
//! first (numbers finite, counts right, face indices in range, with the line number in the
//! message) and rewritten into a canonical OBJ (`v x y z`, `vn x y z`, `f v//n …` with
//! absolute indices, `usemtl`, `mtllib`), which tobj then triangulates (fans, as before) and
//! welds into one index list. MTL files are parsed here (the format is small), so their
//! errors name the line too.
//!
//! Material conventions: `Kd` = Lambert albedo (0.8 grey when absent), `Ke` = emitted radiance
//! (front side), `illum` 3 or 5 = perfect mirror with reflectance `Ks`, `illum` 7 = smooth
//! dielectric (glass) of index `Ni` (1.5 when absent) behind the front face and 1 in front,
//! `Ks` tinting its reflection and `Tf` its transmission (each 1 when absent). `Ks`/`Ns` of
//! other illumination models are read but not rendered (a warning says so).
//!
//! Textures: `map_Kd` multiplies `Kd` (sRGB), `map_Ke` multiplies `Ke` (sRGB), and `norm`,
//! `map_bump` and `bump` are tangent-space normal maps (linear; Blender's exporter writes normal
//! maps as `map_Bump`), `-bm` scaling their x and y. Options `-o u v` and `-s u v` become the
//! UV transform, `-clamp on` clamps instead of repeating; other options are skipped. `vt`
//! coordinates have v up the image (OBJ), so v is flipped at load to glTF's v-down convention.
//! Other texture statements (`map_Ks`, `map_d`, `disp`, …) are ignored with a warning.
use super::input::{read_bounded, read_text_bounded, MAX_MESH_ELEMENTS, MAX_MODEL_BYTES, MAX_MTL_BYTES};
use super::texture::{
    Encoding, ImageSource, SamplerDesc, Texture, TextureRef, UvTransform, Wrap, MAX_TEXTURE_FILE_BYTES,
};
use super::{Instance, Scene, SceneError};
use crate::materials::{Material, DEFAULT_IOR};
use glam::{DVec3, Mat4, Vec2, Vec3};
use std::cell::RefCell;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Albedo of OBJ faces without a material, or of materials without `Kd`.
pub const DEFAULT_OBJ_ALBEDO: f32 = 0.8;

pub fn load_into(scene: &mut Scene, path: &Path) -> Result<(), SceneError> {
    let text = read_text_bounded(path, "OBJ mesh", MAX_MODEL_BYTES)?;
    let canonical = canonical_obj(&text).map_err(|m| SceneError::new(path, m))?;
    if canonical.skipped_points_and_lines > 0 {
        scene.stats.skipped_primitives += canonical.skipped_points_and_lines;
    }

    // tobj asks for each `mtllib` through this loader; the materials are parsed here and
    // tobj only learns their names (for `usemtl`). A failure is kept and reported after.
    let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let parsed: RefCell<Vec<MtlMaterial>> = RefCell::new(Vec::new());
    let failure: RefCell<Option<SceneError>> = RefCell::new(None);
    let warnings: RefCell<Vec<String>> = RefCell::new(Vec::new());
    let loader = |lib: &Path| -> tobj::MTLLoadResult {
        let lib_path = dir.join(lib);
        let result = read_text_bounded(&lib_path, "MTL material library", MAX_MTL_BYTES)
            .and_then(|t| parse_mtl(&t).map_err(|m| SceneError::new(&lib_path, m)));
        match result {
            Ok(mats) => {
                let mut map = HashMap::new();
                let mut names = Vec::new();
                for (i, m) in mats.iter().enumerate() {
                    if map.insert(m.name.clone(), i).is_some() {
                        warnings.borrow_mut().push(format!(
                            "{}: material '{}' is defined twice: the last definition is used",
                            lib_path.display(),
                            m.name
                        ));
                    }
                    names.push(tobj::Material { name: m.name.clone(), ..Default::default() });
                }
                parsed.borrow_mut().extend(mats.into_iter().map(|m| MtlMaterial { source: lib_path.clone(), ..m }));
                Ok((names, map))
            }
            Err(e) => {
                failure.borrow_mut().get_or_insert(SceneError::new(
                    &e.path,
                    format!("{} (material library of {})", e.message, path.display()),
                ));
                Err(tobj::LoadError::OpenFileFailed)
            }
        }
    };
    let options = tobj::LoadOptions { triangulate: true, single_index: true, ..Default::default() };
    // tobj reads the canonical text neelab has already checked line by line; the guard is
    // for whatever that check did not foresee.
    let (models, _) = super::input::guarded("the OBJ reader", || {
        tobj::load_obj_buf(&mut canonical.text.as_bytes(), &options, loader)
    })
    .map_err(|m| SceneError::new(path, m))?
    .map_err(|e| SceneError::new(path, format!("OBJ: {e}")))?;
    if let Some(e) = failure.into_inner() {
        return Err(e);
    }
    scene.stats.warnings.extend(warnings.into_inner());
    for name in &canonical.unknown_materials {
        if !parsed.borrow().iter().any(|m| &m.name == name) {
            scene.stats.warnings.push(format!(
                "{}: usemtl '{name}' names no material of its libraries: those faces use the default material",
                path.display()
            ));
        }
    }

    let first_material = scene.materials.len() as u32;
    let parsed = parsed.into_inner();
    let mut cache = HashMap::new();
    for m in &parsed {
        let material = m.to_material(scene, &mut cache)?;
        scene.materials.push(material);
    }
    let mut default_material = None;

    // Positions are read as f64: the render origin is chosen from them, and each is rebased
    // on it before it is rounded to f32 (Scene::origin).
    let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    for model in &models {
        for p in model.mesh.positions.chunks_exact(3) {
            let p = DVec3::new(p[0], p[1], p[2]);
            lo = lo.min(p);
            hi = hi.max(p);
        }
    }
    scene.establish_origin(lo, hi);

    // One mesh (one BLAS) for the whole file, with per-triangle materials: a file of a
    // thousand `o` objects is one acceleration structure, not a thousand instances.
    let any_normals =
        models.iter().any(|m| !m.mesh.normals.is_empty() && m.mesh.normals.len() == m.mesh.positions.len());
    let any_uvs =
        models.iter().any(|m| !m.mesh.texcoords.is_empty() && m.mesh.texcoords.len() / 2 == m.mesh.positions.len() / 3);
    let name = path.file_stem().map_or_else(|| "obj".to_string(), |s| s.to_string_lossy().into_owned());
    let mut out = super::Mesh {
        name,
        positions: Vec::new(),
        normals: any_normals.then(Vec::new),
        uvs: any_uvs.then(Vec::new),
        tangents: None,
        indices: Vec::new(),
        material_ids: Vec::new(),
    };
    for model in models {
        let mesh = &model.mesh;
        if mesh.indices.is_empty() {
            continue;
        }
        let base = out.positions.len() as u64;
        if base + (mesh.positions.len() / 3) as u64 > MAX_MESH_ELEMENTS {
            return Err(SceneError::new(path, format!("more than {MAX_MESH_ELEMENTS} vertices in one mesh")));
        }
        let base = base as u32;
        out.positions.extend(mesh.positions.chunks_exact(3).map(|p| scene.to_render(DVec3::new(p[0], p[1], p[2]))));
        if let Some(all) = out.normals.as_mut() {
            if mesh.normals.len() == mesh.positions.len() {
                all.extend(
                    mesh.normals.chunks_exact(3).map(|n| DVec3::new(n[0], n[1], n[2]).as_vec3().normalize_or_zero()),
                );
            } else {
                // No normals in this object: zero normals, which the closest-hit shader
                // replaces by the geometric normal (flat shading).
                all.extend(std::iter::repeat_n(Vec3::ZERO, mesh.positions.len() / 3));
            }
        }
        if let Some(all) = out.uvs.as_mut() {
            if mesh.texcoords.len() / 2 == mesh.positions.len() / 3 {
                // OBJ's v runs up the image, glTF's (and the shaders') down.
                all.extend(mesh.texcoords.chunks_exact(2).map(|t| Vec2::new(t[0] as f32, (1.0 - t[1]) as f32)));
            } else {
                all.extend(std::iter::repeat_n(Vec2::ZERO, mesh.positions.len() / 3));
            }
        }
        let material = match mesh.material_id {
            Some(id) if id < parsed.len() => first_material + id as u32,
            _ => *default_material.get_or_insert_with(|| {
                scene.materials.push(Material::lambert("obj-default", Vec3::splat(DEFAULT_OBJ_ALBEDO)));
                (scene.materials.len() - 1) as u32
            }),
        };
        let triangles = mesh.indices.len() / 3;
        out.indices.extend(mesh.indices.chunks_exact(3).map(|t| [t[0] + base, t[1] + base, t[2] + base]));
        out.material_ids.extend(std::iter::repeat_n(material, triangles));
    }
    if !out.indices.is_empty() {
        scene.instances.push(Instance { mesh: scene.meshes.len(), transform: Mat4::IDENTITY });
        scene.meshes.push(out);
    }
    Ok(())
}

/// What `canonical_obj` makes of a file.
struct CanonicalObj {
    text: String,
    skipped_points_and_lines: usize,
    /// `usemtl` names, for a warning when no library defines them.
    unknown_materials: Vec<String>,
}

/// Checks every line of an OBJ and rewrites it canonically (see the module comment). Errors
/// are "line N: problem". Statements that do not affect the image (`o`, `g`, `s`, `vp`,
/// curves) are checked where they carry numbers and left out; `p` and `l` are counted.
fn canonical_obj(text: &str) -> Result<CanonicalObj, String> {
    let mut out = String::with_capacity(text.len());
    let (mut n_v, mut n_vt, mut n_vn) = (0u64, 0u64, 0u64);
    let mut skipped = 0usize;
    let mut materials: Vec<String> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.split('#').next().unwrap_or("").trim();
        let mut words = line.split_whitespace();
        let Some(keyword) = words.next() else {
            continue;
        };
        let rest = line[keyword.len()..].trim();
        match keyword {
            "v" => {
                // x y z [w] or x y z r g b (vertex colours, ignored).
                let v = numbers(words, line_no, "vertex position", &[3, 4, 6, 7])?;
                let _ = writeln!(out, "v {} {} {}", v[0], v[1], v[2]);
                n_v += 1;
            }
            "vn" => {
                let v = numbers(words, line_no, "vertex normal", &[3])?;
                let _ = writeln!(out, "vn {} {} {}", v[0], v[1], v[2]);
                n_vn += 1;
            }
            "vt" => {
                let t = numbers(words, line_no, "texture coordinate", &[1, 2, 3])?;
                if let Some(x) = t.iter().find(|x| x.abs() > super::texture::MAX_UV_COORDINATE as f64) {
                    return Err(format!(
                        "line {line_no}: texture coordinate {x:e} is beyond ±{:e} (uv areas would overflow f32)",
                        super::texture::MAX_UV_COORDINATE
                    ));
                }
                let _ = writeln!(out, "vt {} {}", t[0], t.get(1).copied().unwrap_or(0.0));
                n_vt += 1;
            }
            "vp" => {
                numbers(words, line_no, "parameter-space vertex", &[1, 2, 3])?;
            }
            "f" | "fo" => {
                let verts: Vec<&str> = words.collect();
                if verts.len() < 3 {
                    return Err(format!("line {line_no}: face has {} vertices (at least 3 needed)", verts.len()));
                }
                out.push('f');
                let mut has_normals = None;
                let mut has_uvs = None;
                for v in verts {
                    let parts: Vec<&str> = v.split('/').collect();
                    if parts.len() > 3 || parts[0].is_empty() {
                        return Err(format!("line {line_no}: malformed face vertex '{v}'"));
                    }
                    let mut resolved = [None; 3];
                    for (k, part) in parts.iter().enumerate() {
                        if part.is_empty() {
                            continue;
                        }
                        let count = [n_v, n_vt, n_vn][k];
                        resolved[k] = Some(resolve_index(part, count).map_err(|why| {
                            format!("line {line_no}: face vertex '{v}': {why} ({count} defined so far)")
                        })?);
                    }
                    // tobj needs every vertex of a face to have a normal or none to.
                    let n = resolved[2];
                    if *has_normals.get_or_insert(n.is_some()) != n.is_some() {
                        return Err(format!("line {line_no}: some vertices of the face have normals and some do not"));
                    }
                    let t = resolved[1];
                    if *has_uvs.get_or_insert(t.is_some()) != t.is_some() {
                        return Err(format!(
                            "line {line_no}: some vertices of the face have texture coordinates and some do not"
                        ));
                    }
                    let p = resolved[0].unwrap_or(0);
                    let _ = match (t, n) {
                        (Some(t), Some(n)) => write!(out, " {p}/{t}/{n}"),
                        (Some(t), None) => write!(out, " {p}/{t}"),
                        (None, Some(n)) => write!(out, " {p}//{n}"),
                        (None, None) => write!(out, " {p}"),
                    };
                }
                out.push('\n');
            }
            "p" | "l" => skipped += 1,
            "usemtl" => {
                if rest.is_empty() {
                    return Err(format!("line {line_no}: usemtl without a material name"));
                }
                if !materials.iter().any(|m| m == rest) {
                    materials.push(rest.to_string());
                }
                let _ = writeln!(out, "usemtl {rest}");
            }
            "mtllib" => {
                if rest.is_empty() {
                    return Err(format!("line {line_no}: mtllib without a file name"));
                }
                let _ = writeln!(out, "mtllib {rest}");
            }
            _ => {}
        }
    }
    Ok(CanonicalObj { text: out, skipped_points_and_lines: skipped, unknown_materials: materials })
}

/// An OBJ index (1-based, or negative = relative to the end) as a 1-based absolute index.
fn resolve_index(word: &str, count: u64) -> Result<u64, &'static str> {
    let idx: i64 = word.parse().map_err(|_| "malformed index")?;
    // i128: −2^63 has no i64 negation.
    let absolute = if idx < 0 { count as i128 + idx as i128 + 1 } else { idx as i128 };
    if idx == 0 || absolute < 1 || absolute > count as i128 {
        return Err("index out of range");
    }
    if absolute as u64 > MAX_MESH_ELEMENTS {
        return Err("index beyond the mesh size limit");
    }
    Ok(absolute as u64)
}

/// The finite numbers of a statement; `counts` lists the accepted numbers of them.
fn numbers(words: std::str::SplitWhitespace, line_no: usize, what: &str, counts: &[usize]) -> Result<Vec<f64>, String> {
    let values: Vec<&str> = words.collect();
    if !counts.contains(&values.len()) {
        let expected: Vec<String> = counts.iter().map(|c| c.to_string()).collect();
        return Err(format!("line {line_no}: {what} needs {} numbers, found {}", expected.join(" or "), values.len()));
    }
    values
        .iter()
        .map(|w| match w.parse::<f64>() {
            // Positions are rounded to f32 after rebasing: a value beyond f32 is an error now.
            Ok(x) if x.is_finite() && x.abs() <= f32::MAX as f64 => Ok(x),
            Ok(_) => Err(format!("line {line_no}: {what} has a non-finite value '{w}'")),
            Err(_) => Err(format!("line {line_no}: {what} has a malformed number '{w}'")),
        })
        .collect()
}

/// One `newmtl` of an MTL file, as read (values checked, not yet converted).
#[derive(Debug, Clone, PartialEq)]
struct MtlMaterial {
    name: String,
    source: PathBuf,
    kd: Option<Vec3>,
    ks: Option<Vec3>,
    ke: Option<Vec3>,
    tf: Option<Vec3>,
    ni: Option<f32>,
    illum: Option<u32>,
    map_kd: Option<MtlTexture>,
    map_ke: Option<MtlTexture>,
    norm: Option<MtlTexture>,
    /// Texture statements met that are not rendered (`map_Ks`, `disp`, …), for the warning.
    textures: Vec<String>,
}

/// A texture statement of an MTL file: the file (relative to the MTL's folder) and options.
#[derive(Debug, Clone, PartialEq)]
struct MtlTexture {
    file: String,
    /// `-o` and `-s`, in OBJ's v-up space.
    offset: Vec2,
    scale: Vec2,
    clamp: bool,
    /// `-bm` (normal maps).
    bump_multiplier: f32,
    line: usize,
}

impl MtlTexture {
    /// Parses `[-option args…]… file`. Options with the argument counts of the MTL spec.
    fn parse(args: &[&str], line_no: usize, keyword: &str) -> Result<MtlTexture, String> {
        let mut t = MtlTexture {
            file: String::new(),
            offset: Vec2::ZERO,
            scale: Vec2::ONE,
            clamp: false,
            bump_multiplier: 1.0,
            line: line_no,
        };
        let mut i = 0;
        let number = |w: Option<&&str>, what: &str| -> Result<f32, String> {
            let w = w.ok_or_else(|| format!("line {line_no}: {keyword} {what} needs a number"))?;
            w.parse::<f32>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("line {line_no}: {keyword} {what}: malformed number '{w}'"))
        };
        while i < args.len() && args[i].starts_with('-') {
            let option = args[i];
            // How many numbers follow: up to three for -o/-s/-t (u [v [w]]).
            let vector = |i: &mut usize| -> Result<[f32; 3], String> {
                let mut v = [0.0f32, 0.0, 0.0];
                let mut k = 0;
                while k < 3 && *i + 1 < args.len() - 1 && args[*i + 1].parse::<f32>().is_ok() {
                    v[k] = number(args.get(*i + 1), option)?;
                    *i += 1;
                    k += 1;
                }
                if k == 0 {
                    return Err(format!("line {line_no}: {keyword} {option} needs numbers"));
                }
                if k == 1 {
                    v[1] = if option == "-s" { v[0] } else { 0.0 };
                }
                Ok(v)
            };
            match option {
                "-o" => {
                    let v = vector(&mut i)?;
                    t.offset = Vec2::new(v[0], v[1]);
                }
                "-s" => {
                    let v = vector(&mut i)?;
                    t.scale = Vec2::new(v[0], v[1]);
                }
                "-t" => {
                    vector(&mut i)?;
                }
                "-bm" => {
                    t.bump_multiplier = number(args.get(i + 1), option)?;
                    i += 1;
                }
                "-clamp" => {
                    t.clamp = args.get(i + 1).is_some_and(|w| *w == "on");
                    i += 1;
                }
                "-mm" => i += 2,
                "-blendu" | "-blendv" | "-cc" | "-boost" | "-texres" | "-imfchan" | "-type" => i += 1,
                _ => return Err(format!("line {line_no}: {keyword}: unknown option '{option}'")),
            }
            i += 1;
        }
        if i >= args.len() {
            return Err(format!("line {line_no}: {keyword} without a file name"));
        }
        // What keeps every derived value finite (docs/scenes.md, "Input limits"): `-o`/`-s` as any
        // texture transform (1 − s − o, the v flip, overflowed for ±3e38), `-bm` as a normal scale.
        let limit = |what: &str, v: f32, max: f32| {
            super::texture::check_magnitude(&format!("{keyword} {what}"), v, max)
                .map_err(|m| format!("line {line_no}: {m}"))
        };
        for (what, v) in [("-o u", t.offset.x), ("-o v", t.offset.y), ("-s u", t.scale.x), ("-s v", t.scale.y)] {
            limit(what, v, super::texture::MAX_UV_TRANSFORM)?;
        }
        limit("-bm", t.bump_multiplier, super::texture::MAX_NORMAL_SCALE)?;
        // The rest is the file name (it may contain spaces).
        t.file = args[i..].join(" ");
        Ok(t)
    }

    /// The UV transform in neelab's v-down space: OBJ maps v_obj' = o + s·v_obj with
    /// v_obj = 1 − v, so v' (down) = 1 − (o_v + s_v (1 − v)) = s_v·v + (1 − s_v − o_v).
    fn transform(&self) -> UvTransform {
        UvTransform {
            offset: Vec2::new(self.offset.x, 1.0 - self.scale.y - self.offset.y),
            rotation: 0.0,
            scale: self.scale,
        }
    }
}

impl MtlMaterial {
    /// The material, its textures loaded into `scene.textures` (`cache`: one texture per file,
    /// encoding and wrap mode).
    fn to_material(
        &self,
        scene: &mut Scene,
        cache: &mut HashMap<(PathBuf, Encoding, bool), u32>,
    ) -> Result<Material, SceneError> {
        let mut texture =
            |t: &Option<MtlTexture>, encoding: Encoding, scene: &mut Scene| -> Result<Option<TextureRef>, SceneError> {
                let Some(t) = t else { return Ok(None) };
                let dir = self.source.parent().unwrap_or(Path::new("."));
                let file = dir.join(&t.file);
                let key = (file.clone(), encoding, t.clamp);
                let index = match cache.get(&key) {
                    Some(&i) => i,
                    None => {
                        let role =
                            format!("texture (line {} of {}, material '{}')", t.line, self.source.display(), self.name);
                        let wrap = if t.clamp { Wrap::ClampToEdge } else { Wrap::Repeat };
                        let sampler = SamplerDesc { wrap_u: wrap, wrap_v: wrap, ..SamplerDesc::default() };
                        // Decoded once per file (canonical path) and encoding, scene-wide.
                        let levels = scene.texture_cache.get_or_decode(
                            ImageSource::file(&file),
                            encoding,
                            || read_bounded(&file, &role, MAX_TEXTURE_FILE_BYTES),
                            |m| SceneError::new(&file, format!("{role}: {m}")),
                        )?;
                        let name = file.display().to_string();
                        scene.textures.push(Texture { name, encoding, sampler, levels });
                        let i = (scene.textures.len() - 1) as u32;
                        cache.insert(key, i);
                        i
                    }
                };
                Ok(Some(TextureRef { texture: index, transform: t.transform() }))
            };
        let base_color_texture = texture(&self.map_kd, Encoding::Srgb, scene)?;
        let emissive_texture = texture(&self.map_ke, Encoding::Srgb, scene)?;
        let normal_texture = texture(&self.norm, Encoding::Linear, scene)?;
        let warnings = &mut scene.stats.warnings;
        let kd = self.kd.unwrap_or(Vec3::splat(DEFAULT_OBJ_ALBEDO));
        let ks = self.ks.unwrap_or(Vec3::ZERO);
        let illum = self.illum.unwrap_or(2);
        let mut material = if illum == 3 || illum == 5 {
            Material::mirror(self.name.clone(), ks)
        } else if illum == 7 {
            Material::dielectric(
                self.name.clone(),
                self.ni.unwrap_or(DEFAULT_IOR),
                self.ks.unwrap_or(Vec3::ONE),
                self.tf.unwrap_or(Vec3::ONE),
            )
        } else {
            if ks.max_element() > 0.0 {
                warnings.push(format!(
                    "{}: material '{}': Ks/Ns of illum {illum} are not rendered (Lambert with Kd)",
                    self.source.display(),
                    self.name
                ));
            }
            Material::lambert(self.name.clone(), kd)
        };
        if !self.textures.is_empty() {
            warnings.push(format!(
                "{}: material '{}': {} not rendered (ignored)",
                self.source.display(),
                self.name,
                self.textures.join(", ")
            ));
        }
        material.emission = self.ke.unwrap_or(Vec3::ZERO);
        if self.map_ke.is_some() && self.ke.is_none() {
            // A map_Ke without Ke: the map is the emission (Ke 1), as exporters mean it.
            material.emission = Vec3::ONE;
        }
        material.base_color_texture = base_color_texture;
        material.emissive_texture = emissive_texture;
        material.normal_texture = normal_texture;
        material.normal_scale = self.norm.as_ref().map_or(1.0, |n| n.bump_multiplier);
        Ok(material)
    }
}

/// Parses an MTL file. Colours (`Kd`, `Ks`, `Ka`, `Tf`) are one number (grey, as the format
/// allows) or three, reflectances in [0, 1]; `Ke` is finite and ≥ 0; `Ns` ≥ 0, `Ni` > 0,
/// `d`/`Tr` in [0, 1], `illum` 0–10. Errors are "line N: problem".
fn parse_mtl(text: &str) -> Result<Vec<MtlMaterial>, String> {
    let mut out: Vec<MtlMaterial> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.split('#').next().unwrap_or("").trim();
        let mut words = line.split_whitespace();
        let Some(keyword) = words.next() else {
            continue;
        };
        let rest = line[keyword.len()..].trim();
        let args: Vec<&str> = words.collect();
        if keyword == "newmtl" {
            if rest.is_empty() {
                return Err(format!("line {line_no}: newmtl without a name"));
            }
            out.push(MtlMaterial {
                name: rest.to_string(),
                source: PathBuf::new(),
                kd: None,
                ks: None,
                ke: None,
                tf: None,
                ni: None,
                illum: None,
                map_kd: None,
                map_ke: None,
                norm: None,
                textures: Vec::new(),
            });
            continue;
        }
        let known =
            matches!(keyword, "Ka" | "Kd" | "Ks" | "Ke" | "Tf" | "Ns" | "Ni" | "d" | "Tr" | "illum" | "sharpness")
                || keyword.starts_with("map_")
                || matches!(keyword, "bump" | "disp" | "decal" | "refl" | "norm");
        if !known {
            continue; // Unknown statements (PBR extensions, vendor keys) do not change the image.
        }
        let Some(current) = out.last_mut() else {
            return Err(format!("line {line_no}: '{keyword}' before any newmtl"));
        };
        let scalar = |lo: f32, hi: f32| -> Result<f32, String> {
            let [w] = args[..] else {
                return Err(format!("line {line_no}: {keyword} needs one number, found {}", args.len()));
            };
            let v: f32 = w.parse().map_err(|_| format!("line {line_no}: {keyword} has a malformed number '{w}'"))?;
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(format!("line {line_no}: {keyword} must be in [{lo}, {hi}], got {w}"));
            }
            Ok(v)
        };
        match keyword {
            "Ka" | "Kd" | "Ks" | "Tf" | "Ke" => {
                let hi = if keyword == "Ke" { f32::MAX } else { 1.0 };
                let c = colour(&args, line_no, keyword, hi)?;
                match keyword {
                    "Kd" => current.kd = Some(c),
                    "Ks" => current.ks = Some(c),
                    "Ke" => current.ke = Some(c),
                    "Tf" => current.tf = Some(c),
                    _ => {}
                }
            }
            "Ns" | "sharpness" => {
                scalar(0.0, f32::MAX)?;
            }
            "Ni" => {
                let v = scalar(0.0, f32::MAX)?;
                if v == 0.0 {
                    return Err(format!("line {line_no}: Ni must be > 0, got 0"));
                }
                current.ni = Some(v);
            }
            "d" | "Tr" => {
                scalar(0.0, 1.0)?;
            }
            "illum" => {
                let [w] = args[..] else {
                    return Err(format!("line {line_no}: illum needs one number, found {}", args.len()));
                };
                match w.parse::<u32>() {
                    Ok(v) if v <= 10 => current.illum = Some(v),
                    _ => return Err(format!("line {line_no}: illum must be an integer 0–10, got '{w}'")),
                }
            }
            _ => {
                if args.is_empty() {
                    return Err(format!("line {line_no}: {keyword} without a file name"));
                }
                match keyword.to_ascii_lowercase().as_str() {
                    "map_kd" => current.map_kd = Some(MtlTexture::parse(&args, line_no, keyword)?),
                    "map_ke" => current.map_ke = Some(MtlTexture::parse(&args, line_no, keyword)?),
                    "norm" | "map_bump" | "bump" => current.norm = Some(MtlTexture::parse(&args, line_no, keyword)?),
                    _ => current.textures.push(keyword.to_string()),
                }
            }
        }
    }
    Ok(out)
}

/// An MTL colour: `r` (grey) or `r g b`, each finite and in [0, hi].
fn colour(args: &[&str], line_no: usize, keyword: &str, hi: f32) -> Result<Vec3, String> {
    if args.first().is_some_and(|w| *w == "spectral" || *w == "xyz") {
        return Err(format!("line {line_no}: {keyword} {}: only RGB colours are supported", args[0]));
    }
    if args.len() != 1 && args.len() != 3 {
        return Err(format!("line {line_no}: {keyword} needs 1 or 3 numbers, found {}", args.len()));
    }
    let mut c = [0.0f32; 3];
    for (k, w) in args.iter().enumerate() {
        let v: f32 = w.parse().map_err(|_| format!("line {line_no}: {keyword} has a malformed number '{w}'"))?;
        if !(v.is_finite() && (0.0..=hi).contains(&v)) {
            let range = if hi == f32::MAX { "finite and >= 0".to_string() } else { format!("in [0, {hi}]") };
            return Err(format!("line {line_no}: {keyword} must be {range}, got {w}"));
        }
        c[k] = v;
    }
    if args.len() == 1 {
        c = [c[0]; 3];
    }
    Ok(Vec3::from_array(c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obj_validation_names_the_line() {
        let ok = canonical_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
        assert_eq!(ok.text, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
        let e = canonical_obj("v 0 0 0\nv nan 0 0\n").err().unwrap();
        assert!(e.contains("line 2") && e.contains("non-finite"), "{e}");
        let e = canonical_obj("v 0 0 0\nv 1 0 0\nf 1 2 3\n").err().unwrap();
        assert!(e.contains("line 3") && e.contains("out of range"), "{e}");
        let e = canonical_obj("v 0 0 zero\n").err().unwrap();
        assert!(e.contains("malformed"), "{e}");
        let e = canonical_obj("v 0 0\n").err().unwrap();
        assert!(e.contains("line 1: vertex position needs 3 or 4 or 6 or 7 numbers, found 2"), "{e}");
        let e = canonical_obj("v 0 0 1e39\n").err().unwrap();
        assert!(e.contains("non-finite"), "{e}");
        let rel = canonical_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf -3//-1 -2//1 -1//1\n").unwrap();
        assert!(rel.text.ends_with("f 1//1 2//1 3//1\n"), "{}", rel.text);
        let e = canonical_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -9223372036854775808 1 2\n").err().unwrap();
        assert!(e.contains("out of range"), "{e}");
        let e = canonical_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2 3\n").err().unwrap();
        assert!(e.contains("line 5: some vertices"), "{e}");
        let e = canonical_obj("v 0 0 0\nf 1/2/3/4 1 1\n").err().unwrap();
        assert!(e.contains("malformed face vertex"), "{e}");
    }

    #[test]
    fn mtl_parsing_checks_every_value() {
        let m = parse_mtl(
            "newmtl a\n  Kd 0.5 # grey\nKe 10 20 30\nillum 5\nKs 0.9\nmap_Kd -o 0.5 0.25 -s 2 2 -clamp on my tex.png\n\
             map_Bump -bm 0.5 n.png\nmap_Ks s.png\n",
        )
        .unwrap();
        assert_eq!(m[0].kd, Some(Vec3::splat(0.5)));
        assert_eq!(m[0].ke, Some(Vec3::new(10.0, 20.0, 30.0)));
        assert_eq!(m[0].ks, Some(Vec3::splat(0.9)));
        assert_eq!(m[0].illum, Some(5));
        let kd = m[0].map_kd.as_ref().unwrap();
        assert_eq!(
            (kd.file.as_str(), kd.offset, kd.scale, kd.clamp),
            ("my tex.png", Vec2::new(0.5, 0.25), Vec2::splat(2.0), true)
        );
        // -o/-s act in OBJ's v-up space: v' = 1 − (o + s (1 − v)) in neelab's v-down space.
        let t = kd.transform();
        for v in [0.0f32, 0.3, 1.0] {
            let expected = 1.0 - (0.25 + 2.0 * (1.0 - v));
            assert!((t.apply(Vec2::new(0.1, v)).y - expected).abs() < 1e-6);
        }
        assert_eq!(m[0].norm.as_ref().map(|n| (n.file.as_str(), n.bump_multiplier)), Some(("n.png", 0.5)));
        assert_eq!(m[0].textures, ["map_Ks"]);
        for (text, want) in [
            // The last word is always the file: `-o 1` leaves -o without numbers.
            ("newmtl a\nmap_Kd -o 1\n", "line 2: map_Kd -o needs numbers"),
            ("newmtl a\nmap_Kd -clamp on\n", "line 2: map_Kd without a file name"),
            ("newmtl a\nmap_Kd -zz 1 t.png\n", "unknown option '-zz'"),
            ("newmtl a\nnorm -bm x n.png\n", "malformed number 'x'"),
        ] {
            let e = parse_mtl(text).unwrap_err();
            assert!(e.contains(want), "{text:?}: {e}");
        }
        for (text, want) in [
            ("newmtl a\nKd nan 0 0\n", "line 2: Kd must be in [0, 1], got nan"),
            ("newmtl a\nKe inf 0 0\n", "line 2: Ke must be finite and >= 0, got inf"),
            ("newmtl a\nKd 0.5 0.5\n", "line 2: Kd needs 1 or 3 numbers, found 2"),
            ("newmtl a\nKd -1 0 0\n", "Kd must be in [0, 1]"),
            ("newmtl a\nKd 1.5 0 0\n", "Kd must be in [0, 1]"),
            ("Kd 1 1 1\n", "line 1: 'Kd' before any newmtl"),
            ("newmtl a\nNs\n", "line 2: Ns needs one number, found 0"),
            ("newmtl a\nillum 7.5\n", "illum must be an integer"),
            ("newmtl a\nNi 0\n", "Ni must be > 0"),
            ("newmtl a\nd 2\n", "d must be in [0, 1]"),
            ("newmtl a\nKd spectral x.rfl\n", "only RGB"),
            ("newmtl\n", "newmtl without a name"),
        ] {
            let e = parse_mtl(text).unwrap_err();
            assert!(e.contains(want), "{text:?}: {e}");
        }
    }
}
