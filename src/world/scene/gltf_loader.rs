//! glTF 2.0 (.gltf and .glb): node hierarchy and transforms, metallic-roughness factors,
//! emissive factor × KHR_materials_emissive_strength, the first camera, KHR_lights_punctual.
//!
//! Light units: KHR_lights_punctual gives candela (point, spot) and lux (directional); neelab
//! is radiometric, so the numbers are read as W/sr and W/m² (no 683 lm/W factor).
//! Textures (base colour, metallic-roughness, normal, emissive; PNG/JPEG from files, data URIs
//! or GLB buffer views; samplers; KHR_texture_transform) are read through `GltfTextures`.
use super::gltf_validate;
use super::input::{read_bounded, MAX_MESH_ELEMENTS, MAX_MODEL_BYTES};
use super::texture::{
    check_magnitude, Encoding, ImageSource, SamplerDesc, Texture, TextureRef, UvTransform, Wrap, MAX_NORMAL_SCALE,
    MAX_TEXTURE_FILE_BYTES,
};
use super::{Camera, DirectionalLight, Instance, Mesh, PointLight, Scene, SceneError, SpotLight};
use crate::materials::MAX_ABSORPTION;
use crate::materials::{AlphaMode, Material, MaterialKind, DEFAULT_IOR};
use glam::{DMat4, DVec3, Vec2, Vec3, Vec4, Vec4Swizzles};
use std::collections::HashMap;
use std::path::Path;

pub fn load_into(scene: &mut Scene, path: &Path) -> Result<(), SceneError> {
    let err = |m: String| SceneError::new(path, m);
    let bytes = read_bounded(path, "glTF", MAX_MODEL_BYTES)?;
    let (json_bytes, blob) =
        if bytes.starts_with(b"glTF") { gltf_validate::split_glb(&bytes).map_err(err)? } else { (&bytes[..], None) };
    gltf_validate::check_integers_fit_u32(json_bytes).map_err(err)?;
    let root: gltf::json::Root = super::input::guarded("the glTF JSON reader", || {
        gltf::json::deserialize::from_slice(json_bytes).map_err(|e| format!("glTF JSON: {e}"))
    })
    .and_then(|r| r)
    .map_err(err)?;
    gltf_validate::check_before_validation(&root).map_err(err)?;
    let document = super::input::guarded("the glTF validator", || gltf::Document::from_json(root))
        .map_err(err)?
        .map_err(|e| err(format!("invalid glTF: {e}")))?;
    gltf_validate::check_accessors(document.as_json()).map_err(err)?;
    gltf_validate::check_values(document.as_json()).map_err(err)?;
    gltf_validate::check_images(document.as_json()).map_err(err)?;
    let buffers = gltf_validate::load_buffers(document.as_json(), path, blob)?;
    drop(bytes);

    let root_scene = document.default_scene().or_else(|| document.scenes().next());
    let Some(root_scene) = root_scene else {
        scene.stats.warnings.push(format!("{}: no glTF scene: nothing to draw", path.display()));
        return Ok(());
    };
    gltf_validate::check_node_graph(document.as_json(), root_scene.index()).map_err(err)?;

    // Everything above guarantees the gltf crate's readers stay in range; should one still
    // panic on bytes nobody foresaw, the file is named instead of the process dying, and
    // nothing is printed.
    super::input::guarded("the glTF reader", || convert(scene, path, &document, root_scene, &buffers))
        .unwrap_or_else(|m| Err(err(m)))
}

fn convert(
    scene: &mut Scene,
    path: &Path,
    document: &gltf::Document,
    root_scene: gltf::Scene,
    buffers: &[Vec<u8>],
) -> Result<(), SceneError> {
    let first_material = scene.materials.len() as u32;
    let mut textures = GltfTextures { path, buffers, cache: HashMap::new() };
    for m in document.materials() {
        let material = convert_material(&m, &mut textures, scene, path)?;
        scene.materials.push(material);
    }
    let mut default_material = None;

    // The node graph is a forest (checked): a depth-first walk in document order (the stack
    // holds siblings reversed), so "the first camera" is the first one a reader of the file
    // meets. World transforms are composed in f64.
    let node_matrix =
        |node: &gltf::Node| DMat4::from_cols_array_2d(&node.transform().matrix().map(|c| c.map(f64::from)));
    let mut walk: Vec<(gltf::Node, DMat4)> = Vec::new();
    let mut stack: Vec<(gltf::Node, DMat4)> = root_scene.nodes().map(|n| (n, DMat4::IDENTITY)).collect();
    stack.reverse();
    while let Some((node, parent)) = stack.pop() {
        let world = parent * node_matrix(&node);
        let children: Vec<_> = node.children().map(|c| (c, world)).collect();
        stack.extend(children.into_iter().rev());
        walk.push((node, world));
    }

    // Meshes first, then the render origin from the bounds of their instances (so nothing
    // is rounded to f32 before the origin is known: Scene::origin).
    let mut mesh_map: HashMap<usize, usize> = HashMap::new();
    let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    for (node, world) in &walk {
        if !world.is_finite() {
            return Err(SceneError::new(path, format!("node {}: world transform is not finite", label(node))));
        }
        let Some(mesh) = node.mesh() else { continue };
        let ours = match mesh_map.get(&mesh.index()) {
            Some(&i) => i,
            None => {
                let m = convert_mesh(&mesh, buffers, first_material, &mut default_material, scene, path)?;
                scene.meshes.push(m);
                mesh_map.insert(mesh.index(), scene.meshes.len() - 1);
                scene.meshes.len() - 1
            }
        };
        let positions = &scene.meshes[ours].positions;
        let local_lo = positions.iter().fold(Vec3::INFINITY, |a, p| a.min(*p));
        let local_hi = positions.iter().fold(Vec3::NEG_INFINITY, |a, p| a.max(*p));
        if local_lo.cmple(local_hi).all() {
            for corner in 0..8 {
                let pick = |axis: usize| if corner >> axis & 1 == 0 { local_lo[axis] } else { local_hi[axis] } as f64;
                let p = world.transform_point3(DVec3::new(pick(0), pick(1), pick(2)));
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
    }
    scene.establish_origin(lo, hi);
    let to_render = DMat4::from_translation(-scene.origin);

    for (node, world_f64) in &walk {
        let node_name = label(node);
        // Render coordinates: rebased in f64, then rounded once.
        let world = (to_render * *world_f64).as_mat4();
        if let Some(mesh) = node.mesh() {
            scene.instances.push(Instance { mesh: mesh_map[&mesh.index()], transform: world });
        }
        if let Some(cam) = node.camera() {
            match cam.projection() {
                gltf::camera::Projection::Perspective(p) => {
                    let from = world.w_axis.xyz();
                    let forward = world.transform_vector3(-Vec3::Z).normalize_or_zero();
                    let up = world.transform_vector3(Vec3::Y).normalize_or_zero();
                    let camera = Camera { from, to: from + forward, up, vfov: p.yfov().to_degrees() };
                    if !(from.is_finite() && camera.basis().is_some_and(|(f, r, u)| (f + r + u).is_finite())) {
                        return Err(SceneError::new(
                            path,
                            format!("camera on node {node_name}: its transform cannot form a view (zero scale, or up parallel to the view)"),
                        ));
                    }
                    let name = cam.name().map_or_else(|| format!("{} camera {}", node_name, cam.index()), String::from);
                    if scene.camera.is_none() {
                        scene.camera = Some(camera.clone());
                    }
                    scene.cameras.push((name, camera));
                }
                gltf::camera::Projection::Orthographic(_) => scene
                    .stats
                    .warnings
                    .push(format!("{}: node {node_name}: orthographic cameras are not supported", path.display())),
            }
        }
        if let Some(light) = node.light() {
            let color = Vec3::from_array(light.color()) * light.intensity();
            let position = world.w_axis.xyz();
            let direction = world.transform_vector3(-Vec3::Z).normalize_or_zero();
            if !(color.is_finite() && position.is_finite() && direction.is_finite()) {
                return Err(SceneError::new(
                    path,
                    format!("light on node {node_name}: position, direction or power is not finite"),
                ));
            }
            let needs_direction = !matches!(light.kind(), gltf::khr_lights_punctual::Kind::Point);
            if needs_direction && direction == Vec3::ZERO {
                return Err(SceneError::new(
                    path,
                    format!("light on node {node_name}: a zero-scale transform gives no direction"),
                ));
            }
            match light.kind() {
                gltf::khr_lights_punctual::Kind::Point => {
                    scene.point_lights.push(PointLight { position, intensity: color })
                }
                gltf::khr_lights_punctual::Kind::Spot { inner_cone_angle, outer_cone_angle } => scene
                    .spot_lights
                    .push(SpotLight { position, direction, intensity: color, inner_cone_angle, outer_cone_angle }),
                gltf::khr_lights_punctual::Kind::Directional => {
                    scene.directional_lights.push(DirectionalLight { direction, irradiance: color })
                }
            }
            if light.range().is_some() {
                scene.stats.warnings.push(format!(
                    "{}: light on node {node_name}: range is ignored (physical falloff)",
                    path.display()
                ));
            }
        }
    }
    Ok(())
}

fn label(node: &gltf::Node) -> String {
    node.name().map_or_else(|| format!("#{}", node.index()), |n| format!("#{} '{n}'", node.index()))
}

/// The textures of one glTF file, made on first use into `Scene::textures`: one texture slot
/// per (image, encoding, sampler), the image itself decoded once per encoding for all of its
/// samplers (`Scene::texture_cache`).
struct GltfTextures<'a> {
    path: &'a Path,
    buffers: &'a [Vec<u8>],
    cache: HashMap<(usize, Encoding, SamplerDesc), u32>,
}

impl GltfTextures<'_> {
    /// The texture a material slot refers to, with its KHR_texture_transform. `None` (and a
    /// warning) when it reads a TEXCOORD set other than 0, which neelab does not load.
    #[allow(clippy::too_many_arguments)]
    fn get(
        &mut self,
        scene: &mut Scene,
        texture: gltf::texture::Texture,
        tex_coord: u32,
        transform: Option<(UvTransform, Option<u32>)>,
        encoding: Encoding,
        material: &str,
        slot: &str,
    ) -> Result<Option<TextureRef>, SceneError> {
        let (transform, tex_coord) = match transform {
            Some((t, set)) => (t, set.unwrap_or(tex_coord)),
            None => (UvTransform::default(), tex_coord),
        };
        transform.check().map_err(|m| {
            SceneError::new(self.path, format!("material '{material}': {slot}'s KHR_texture_transform: {m}"))
        })?;
        if tex_coord != 0 {
            scene.stats.warnings.push(format!(
                "{}: material '{material}': {slot} reads TEXCOORD_{tex_coord}; only TEXCOORD_0 is loaded, so it is ignored",
                self.path.display()
            ));
            return Ok(None);
        }
        let sampler = sampler_desc(&texture.sampler());
        let image = texture.source();
        let key = (image.index(), encoding, sampler);
        if let Some(&index) = self.cache.get(&key) {
            return Ok(Some(TextureRef { texture: index, transform }));
        }
        let what = format!("image {} ({slot} of material '{material}')", image.index());
        let fail = |m: String| SceneError::new(self.path, format!("{what}: {m}"));
        // Decoded once per image and encoding whatever its samplers (the scene's cache);
        // files by their canonical path.
        let (source, name) = match image.source() {
            gltf::image::Source::Uri { uri, .. } if !uri.starts_with("data:") => {
                let file = self.path.parent().unwrap_or(Path::new(".")).join(gltf_validate::percent_decode(uri));
                (ImageSource::file(&file), file.display().to_string())
            }
            _ => (ImageSource::embedded(self.path, image.index()), format!("{what} of {}", self.path.display())),
        };
        let read = || -> Result<Vec<u8>, SceneError> {
            match image.source() {
                gltf::image::Source::View { view, .. } => {
                    let data = &self.buffers[view.buffer().index()];
                    // In range: check_accessors checked every view against its buffer.
                    Ok(data[view.offset()..view.offset() + view.length()].to_vec())
                }
                gltf::image::Source::Uri { uri, .. } if uri.starts_with("data:") => {
                    let Some((_, payload)) = uri.split_once(";base64,") else {
                        return Err(fail("a data URI that is not base64".into()));
                    };
                    gltf_validate::decode_base64(payload).map_err(|m| fail(format!("data URI: {m}")))
                }
                gltf::image::Source::Uri { .. } => {
                    let role = format!("texture, {what} of {}", self.path.display());
                    read_bounded(Path::new(&name), &role, MAX_TEXTURE_FILE_BYTES)
                }
            }
        };
        let embedded = matches!(source, ImageSource::Embedded(..));
        let decode_error = |m: String| {
            if embedded {
                fail(m)
            } else {
                SceneError::new(Path::new(&name), format!("texture ({what} of {}): {m}", self.path.display()))
            }
        };
        let levels = scene.texture_cache.get_or_decode(source, encoding, read, decode_error)?;
        let texture = Texture { name: name.clone(), encoding, sampler, levels };
        scene.textures.push(texture);
        let index = (scene.textures.len() - 1) as u32;
        self.cache.insert(key, index);
        Ok(Some(TextureRef { texture: index, transform }))
    }
}

/// A glTF sampler as neelab samples it: magFilter NEAREST → nearest texels; a minFilter
/// without mipmaps (NEAREST, LINEAR) → level 0 only; *_MIPMAP_NEAREST → no blend between
/// levels. Absent filters are linear with trilinear mipmapping.
fn sampler_desc(s: &gltf::texture::Sampler) -> SamplerDesc {
    use gltf::texture::{MagFilter, MinFilter, WrappingMode};
    let wrap = |w: WrappingMode| match w {
        WrappingMode::ClampToEdge => Wrap::ClampToEdge,
        WrappingMode::MirroredRepeat => Wrap::MirroredRepeat,
        WrappingMode::Repeat => Wrap::Repeat,
    };
    let min = s.min_filter();
    SamplerDesc {
        nearest: s.mag_filter() == Some(MagFilter::Nearest),
        mipmapped: !matches!(min, Some(MinFilter::Nearest | MinFilter::Linear)),
        mip_nearest: matches!(min, Some(MinFilter::NearestMipmapNearest | MinFilter::LinearMipmapNearest)),
        wrap_u: wrap(s.wrap_s()),
        wrap_v: wrap(s.wrap_t()),
    }
}

/// KHR_texture_transform of a texture slot as (transform, texCoord override).
fn transform_of(t: Option<gltf::texture::TextureTransform>) -> Option<(UvTransform, Option<u32>)> {
    t.map(|t| {
        let transform =
            UvTransform { offset: Vec2::from(t.offset()), rotation: t.rotation(), scale: Vec2::from(t.scale()) };
        (transform, t.tex_coord())
    })
}

/// KHR_texture_transform of the normal texture, which the gltf crate exposes only as JSON.
fn normal_transform_of(n: &gltf::material::NormalTexture) -> Result<Option<(UvTransform, Option<u32>)>, String> {
    let Some(value) = n.extension_value("KHR_texture_transform") else { return Ok(None) };
    let t: gltf::json::extensions::texture::TextureTransform =
        serde_json::from_value(value.clone()).map_err(|e| format!("normalTexture's KHR_texture_transform: {e}"))?;
    let transform =
        UvTransform { offset: Vec2::from(t.offset.0), rotation: t.rotation.0, scale: Vec2::from(t.scale.0) };
    Ok(Some((transform, t.tex_coord)))
}

fn convert_material(
    m: &gltf::Material,
    textures: &mut GltfTextures,
    scene: &mut Scene,
    path: &Path,
) -> Result<Material, SceneError> {
    let pbr = m.pbr_metallic_roughness();
    let name = m.name().map_or_else(|| format!("material#{}", m.index().unwrap_or(0)), str::to_string);
    // A textureInfo slot (base colour, metallic-roughness, emissive) as a TextureRef.
    let mut slot = |info: Option<gltf::texture::Info>, encoding: Encoding, what: &str, scene: &mut Scene| match info {
        Some(i) => {
            textures.get(scene, i.texture(), i.tex_coord(), transform_of(i.texture_transform()), encoding, &name, what)
        }
        None => Ok(None),
    };
    let base_color_texture = slot(pbr.base_color_texture(), Encoding::Srgb, "baseColorTexture", scene)?;
    let metal_rough_texture =
        slot(pbr.metallic_roughness_texture(), Encoding::Linear, "metallicRoughnessTexture", scene)?;
    let emissive_texture = slot(m.emissive_texture(), Encoding::Srgb, "emissiveTexture", scene)?;
    let (normal_texture, normal_scale) = match m.normal_texture() {
        Some(n) => {
            let transform =
                normal_transform_of(&n).map_err(|e| SceneError::new(path, format!("material '{name}': {e}")))?;
            let t =
                textures.get(scene, n.texture(), n.tex_coord(), transform, Encoding::Linear, &name, "normalTexture")?;
            let scale = check_magnitude("normalTexture.scale", n.scale(), MAX_NORMAL_SCALE)
                .map_err(|m| SceneError::new(path, format!("material '{name}': {m}")))?;
            (t, scale)
        }
        None => (None, 1.0),
    };
    let warnings = &mut scene.stats.warnings;
    let alpha_mode = match m.alpha_mode() {
        gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
        gltf::material::AlphaMode::Mask => AlphaMode::Mask { cutoff: m.alpha_cutoff().unwrap_or(0.5) },
        gltf::material::AlphaMode::Blend => {
            warnings.push(format!(
                "{}: material '{name}': alphaMode BLEND is rendered as MASK with cutoff 0.5 (no partial transparency)",
                path.display()
            ));
            AlphaMode::Mask { cutoff: 0.5 }
        }
    };
    if m.occlusion_texture().is_some() {
        warnings.push(format!(
            "{}: material '{name}': occlusionTexture is ignored (a path tracer computes occlusion)",
            path.display()
        ));
    }
    let base = Vec3::from_slice(&pbr.base_color_factor()[..3]);
    let emission = Vec3::from_array(m.emissive_factor()) * m.emissive_strength().unwrap_or(1.0);
    let transmission = m.transmission().map_or(0.0, |t| t.transmission_factor());
    let ior = m.ior().unwrap_or(DEFAULT_IOR);
    let metallic = pbr.metallic_factor();
    let mut material = Material {
        name,
        kind: MaterialKind::MetalRough,
        base_color: base,
        emission,
        roughness: pbr.roughness_factor(),
        metallic,
        transmission,
        ior,
        base_color_texture,
        metal_rough_texture,
        normal_texture,
        normal_scale,
        emissive_texture,
        alpha_mode,
        base_alpha: pbr.base_color_factor()[3],
        double_sided: m.double_sided() || transmission > 0.0,
        ..Material::lambert("", Vec3::ZERO)
    };
    if transmission >= 1.0 && metallic <= 0.0 {
        // All of it is the smooth dielectric: glTF tints transmission by the base colour and
        // leaves reflection untinted.
        material = Material {
            emission,
            base_color_texture,
            normal_texture,
            normal_scale,
            emissive_texture,
            alpha_mode,
            base_alpha: pbr.base_color_factor()[3],
            ..Material::dielectric(material.name, ior, Vec3::ONE, base)
        };
    } else if transmission > 0.0 && pbr.roughness_factor() > 0.0 {
        warnings.push(format!(
            "{}: material '{}': KHR_materials_transmission is rendered as smooth glass (roughness {} blurs only its reflection)",
            path.display(),
            material.name,
            pbr.roughness_factor()
        ));
    }
    if let Some(v) = m.volume() {
        // Beer–Lambert: attenuationColor is what white light becomes after attenuationDistance.
        let d = v.attenuation_distance() as f64;
        // σ = −ln(c)/d per channel, in f64 (c floored at 1e-30: black is "absorbs within
        // 69 d"), and it must fit f32: attenuationDistance 1e-45, or 1e-38 with a zero colour,
        // made it infinite.
        let sigma = glam::DVec3::from_array(v.attenuation_color().map(|c| c as f64)).map(|c| -c.max(1e-30).ln() / d);
        if !(sigma.max_element() <= MAX_ABSORPTION) {
            return Err(SceneError::new(
                path,
                format!(
                    "material '{}': KHR_materials_volume absorption −ln(attenuationColor)/attenuationDistance = {:.3e} \
                     per unit exceeds {MAX_ABSORPTION:e} (attenuationDistance {d:e})",
                    material.name,
                    sigma.max_element()
                ),
            ));
        }
        material.absorption = sigma.as_vec3();
    }
    Ok(material)
}

fn convert_mesh(
    mesh: &gltf::Mesh,
    buffers: &[Vec<u8>],
    first_material: u32,
    default_material: &mut Option<u32>,
    scene: &mut Scene,
    path: &Path,
) -> Result<Mesh, SceneError> {
    use gltf::mesh::Mode;
    let mesh_name = mesh.name().map_or_else(|| format!("mesh#{}", mesh.index()), str::to_string);
    let mut out = Mesh {
        name: mesh_name.clone(),
        positions: Vec::new(),
        normals: Some(Vec::new()),
        uvs: None,
        tangents: None,
        indices: Vec::new(),
        material_ids: Vec::new(),
    };
    // Texture coordinates and tangents per vertex; primitives without them get zeros, and the
    // mesh has none if no primitive has any.
    let (mut uvs, mut any_uvs) = (Vec::new(), false);
    let (mut tangents, mut any_tangents) = (Vec::new(), false);
    for prim in mesh.primitives() {
        let mode = prim.mode();
        if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
            scene.stats.skipped_primitives += 1;
            continue;
        }
        let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d[..]));
        let where_ = || format!("mesh '{mesh_name}', primitive {}", prim.index());
        let positions: Vec<Vec3> = reader
            .read_positions()
            .ok_or_else(|| SceneError::new(path, format!("{}: POSITION cannot be read", where_())))?
            .map(Vec3::from_array)
            .collect();
        if let Some(k) = positions.iter().position(|p| !p.is_finite()) {
            return Err(SceneError::new(
                path,
                format!("{}: position {k} is not finite ({:?})", where_(), positions[k]),
            ));
        }
        if (out.positions.len() + positions.len()) as u64 > MAX_MESH_ELEMENTS {
            return Err(SceneError::new(
                path,
                format!("{}: more than {MAX_MESH_ELEMENTS} vertices in one mesh", where_()),
            ));
        }
        let base = out.positions.len() as u32;
        // An index accessor that exists but cannot be read is an error, never "no indices".
        let flat: Vec<u32> = match (prim.indices(), reader.read_indices()) {
            (_, Some(ix)) => ix.into_u32().collect(),
            (None, None) => (0..positions.len() as u32).collect(),
            (Some(a), None) => {
                return Err(SceneError::new(
                    path,
                    format!("{}: indices (accessor {}) cannot be read", where_(), a.index()),
                ))
            }
        };
        if let Some(&bad) = flat.iter().find(|&&i| i as usize >= positions.len()) {
            return Err(SceneError::new(
                path,
                format!("{}: index {bad} is out of range ({} vertices)", where_(), positions.len()),
            ));
        }
        let tris: Vec<[u32; 3]> =
            match mode {
                Mode::Triangles => flat.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
                Mode::TriangleStrip => (2..flat.len())
                    .map(|i| {
                        if i % 2 == 0 {
                            [flat[i - 2], flat[i - 1], flat[i]]
                        } else {
                            [flat[i - 1], flat[i - 2], flat[i]]
                        }
                    })
                    .collect(),
                _ => (2..flat.len()).map(|i| [flat[0], flat[i - 1], flat[i]]).collect(),
            };
        let material = match prim.material().index() {
            Some(i) => first_material + i as u32,
            None => *default_material.get_or_insert_with(|| {
                // The glTF default material: white, metallic 1, roughness 1.
                scene.materials.push(Material {
                    kind: MaterialKind::MetalRough,
                    metallic: 1.0,
                    ..Material::lambert("gltf-default", Vec3::ONE)
                });
                (scene.materials.len() - 1) as u32
            }),
        };
        let has_normal_attribute = prim.get(&gltf::Semantic::Normals).is_some();
        match (reader.read_normals(), out.normals.as_mut()) {
            (None, _) if has_normal_attribute => {
                return Err(SceneError::new(path, format!("{}: NORMAL cannot be read", where_())));
            }
            (Some(normals), Some(all)) => {
                let normals: Vec<Vec3> = normals.map(|n| Vec3::from_array(n).normalize_or_zero()).collect();
                if normals.len() != positions.len() || normals.iter().any(|n| !n.is_finite()) {
                    return Err(SceneError::new(
                        path,
                        format!("{}: NORMAL attribute is malformed or not finite", where_()),
                    ));
                }
                all.extend(normals);
            }
            (None, Some(_)) => {
                if !out.positions.is_empty() || mesh.primitives().len() > 1 {
                    scene.stats.warnings.push(format!(
                        "{}: {}: some primitives lack normals: mesh shaded flat",
                        path.display(),
                        where_()
                    ));
                }
                out.normals = None;
            }
            _ => {}
        }
        let n = positions.len();
        match reader.read_tex_coords(0) {
            Some(t) => {
                let t: Vec<Vec2> = t.into_f32().map(Vec2::from).collect();
                if t.len() != n || t.iter().any(|v| !v.is_finite()) {
                    return Err(SceneError::new(path, format!("{}: TEXCOORD_0 is malformed or not finite", where_())));
                }
                let limit = super::texture::MAX_UV_COORDINATE;
                if let Some(v) = t.iter().find(|v| v.abs().max_element() > limit) {
                    return Err(SceneError::new(
                        path,
                        format!("{}: TEXCOORD_0 {v} is beyond ±{limit:e} (uv areas would overflow f32)", where_()),
                    ));
                }
                uvs.extend(t);
                any_uvs = true;
            }
            None if prim.get(&gltf::Semantic::TexCoords(0)).is_some() => {
                return Err(SceneError::new(path, format!("{}: TEXCOORD_0 cannot be read", where_())));
            }
            None => uvs.extend(std::iter::repeat_n(Vec2::ZERO, n)),
        }
        match reader.read_tangents() {
            Some(t) => {
                let t: Vec<Vec4> = t.map(Vec4::from).collect();
                if t.len() != n || t.iter().any(|v| !v.is_finite()) {
                    return Err(SceneError::new(path, format!("{}: TANGENT is malformed or not finite", where_())));
                }
                // w is ±1 by the spec; its sign is what is used.
                tangents.extend(
                    t.into_iter().map(|v| v.xyz().normalize_or_zero().extend(if v.w < 0.0 { -1.0 } else { 1.0 })),
                );
                any_tangents = true;
            }
            None if prim.get(&gltf::Semantic::Tangents).is_some() => {
                return Err(SceneError::new(path, format!("{}: TANGENT cannot be read", where_())));
            }
            None => tangents.extend(std::iter::repeat_n(Vec4::ZERO, n)),
        }
        out.positions.extend(positions);
        out.material_ids.extend(std::iter::repeat_n(material, tris.len()));
        out.indices.extend(tris.into_iter().map(|t| t.map(|i| i + base)));
    }
    out.uvs = any_uvs.then_some(uvs);
    out.tangents = any_tangents.then_some(tangents);
    Ok(out)
}
