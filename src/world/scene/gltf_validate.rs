//! What a glTF file must satisfy before the gltf crate reads a byte of it: the GLB container,
//! every index the crate's own validation would dereference unchecked, accessor and buffer
//! view ranges against the buffers, the component type and shape of each attribute neelab
//! reads, the node graph (a forest: no cycles, no node with two parents), the instance count
//! after flattening, and every number against its range (glTF 2.0 spec). Errors name the
//! object (`accessor 3`, `node #5 'arm'`) and what is wrong.
use super::input::{read_bounded, MAX_INSTANCES, MAX_MESH_ELEMENTS, MAX_MODEL_BYTES};
use super::SceneError;
use gltf::json;
use gltf::json::accessor::{ComponentType, Type};
use gltf::json::validation::Checked;
use std::path::Path;

/// The JSON chunk and the optional BIN chunk of a GLB file (glTF 2.0 spec, "Binary glTF").
pub fn split_glb(bytes: &[u8]) -> Result<(&[u8], Option<&[u8]>), String> {
    let word =
        |at: usize| -> Option<u32> { bytes.get(at..at + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]])) };
    let (Some(version), Some(length)) = (word(4), word(8)) else {
        return Err(format!("GLB: the 12-byte header is cut short ({} bytes)", bytes.len()));
    };
    if version != 2 {
        return Err(format!("GLB: version {version} (only 2 is glTF 2.0)"));
    }
    let length = length as usize;
    if length < 20 || length > bytes.len() {
        return Err(format!("GLB: the header claims {length} bytes; the file has {}", bytes.len()));
    }
    let mut chunks = Vec::new();
    let mut at = 12usize;
    while at < length {
        let (Some(chunk_len), Some(kind)) = (word(at), word(at + 4)) else {
            return Err(format!("GLB: chunk header at byte {at} is cut short"));
        };
        let start = at + 8;
        let end = start.checked_add(chunk_len as usize).filter(|&e| e <= length).ok_or_else(|| {
            format!("GLB: chunk at byte {at} claims {chunk_len} bytes; only {} remain", length.saturating_sub(start))
        })?;
        chunks.push((kind, &bytes[start..end]));
        at = end.next_multiple_of(4);
    }
    const JSON: u32 = 0x4E4F_534A;
    const BIN: u32 = 0x004E_4942;
    match chunks.as_slice() {
        [(JSON, json), rest @ ..] => Ok((json, rest.iter().find(|(k, _)| *k == BIN).map(|(_, b)| *b))),
        _ => Err("GLB: the first chunk is not the JSON chunk".into()),
    }
}

/// Every integer of the glTF JSON outside `extras` must fit 32 bits: gltf-json reads indices
/// (and counts, offsets, lengths) as u32 and truncates larger ones silently, so a texture
/// source of 2³² would mean image 0. No field neelab accepts can exceed 2³² − 1 (buffers are
/// capped at 2 GiB each), so any larger integer is refused, by its path in the JSON
/// (`textures[0].source`). Streams through the JSON (memory grows with its depth, not its size).
pub fn check_integers_fit_u32(json: &[u8]) -> Result<(), String> {
    use serde::de::{DeserializeSeed, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
    use std::fmt;

    struct Walk<'p>(&'p str);

    impl<'de> DeserializeSeed<'de> for Walk<'_> {
        type Value = ();
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
            d.deserialize_any(self)
        }
    }

    impl<'de> Visitor<'de> for Walk<'_> {
        type Value = ();
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("JSON")
        }
        fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<(), E> {
            if v > u32::MAX as u64 {
                return Err(E::custom(format!("{}: {v} does not fit 32 bits (gltf-json would truncate it)", self.0)));
            }
            Ok(())
        }
        fn visit_i64<E: serde::de::Error>(self, _: i64) -> Result<(), E> {
            Ok(())
        }
        fn visit_f64<E: serde::de::Error>(self, _: f64) -> Result<(), E> {
            Ok(())
        }
        fn visit_bool<E: serde::de::Error>(self, _: bool) -> Result<(), E> {
            Ok(())
        }
        fn visit_str<E: serde::de::Error>(self, _: &str) -> Result<(), E> {
            Ok(())
        }
        fn visit_unit<E: serde::de::Error>(self) -> Result<(), E> {
            Ok(())
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
            let mut i = 0usize;
            loop {
                let path = format!("{}[{i}]", self.0);
                if seq.next_element_seed(Walk(&path))?.is_none() {
                    return Ok(());
                }
                i += 1;
            }
        }
        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
            while let Some(key) = map.next_key::<String>()? {
                if key == "extras" {
                    map.next_value::<IgnoredAny>()?;
                } else {
                    let path = if self.0.is_empty() { key } else { format!("{}.{key}", self.0) };
                    map.next_value_seed(Walk(&path))?;
                }
            }
            Ok(())
        }
    }

    let mut de = serde_json::Deserializer::from_slice(json);
    Walk("").deserialize(&mut de).map_err(|e| {
        let text = e.to_string();
        // serde_json appends " at line L column C": keep it, the path comes first.
        format!("glTF JSON: {text}")
    })
}

/// Checks what gltf-json's validation indexes without checking (the POSITION accessor of
/// every primitive): run before `gltf::Document::from_json`.
pub fn check_before_validation(root: &json::Root) -> Result<(), String> {
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            for (semantic, index) in &prim.attributes {
                if index.value() >= root.accessors.len() {
                    return Err(format!(
                        "mesh {m}, primitive {p}: attribute {} refers to accessor {} (the file has {})",
                        semantic_name(semantic),
                        index.value(),
                        root.accessors.len()
                    ));
                }
            }
        }
    }
    Ok(())
}

fn semantic_name(s: &Checked<json::mesh::Semantic>) -> String {
    match s {
        Checked::Valid(s) => s.to_string(),
        Checked::Invalid => "(unknown)".into(),
    }
}

/// Loads every buffer: the GLB BIN chunk, `data:` URIs (base64) and external files (read
/// bounded, relative to the glTF file), each at least as long as its `byteLength`.
pub fn load_buffers(root: &json::Root, path: &Path, blob: Option<&[u8]>) -> Result<Vec<Vec<u8>>, SceneError> {
    let base = path.parent().unwrap_or(Path::new("."));
    let mut total = 0u64;
    let mut out = Vec::with_capacity(root.buffers.len());
    for (i, buffer) in root.buffers.iter().enumerate() {
        let declared = buffer.byte_length.0;
        let data = match buffer.uri.as_deref() {
            None => match (i, blob) {
                (0, Some(b)) => b.to_vec(),
                _ => {
                    return Err(SceneError::new(
                        path,
                        format!("buffer {i} has no uri, and only buffer 0 of a GLB file may use its BIN chunk"),
                    ))
                }
            },
            Some(uri) if uri.starts_with("data:") => {
                let Some((_, payload)) = uri.split_once(";base64,") else {
                    return Err(SceneError::new(path, format!("buffer {i}: a data URI that is not base64")));
                };
                decode_base64(payload).map_err(|m| SceneError::new(path, format!("buffer {i}: data URI: {m}")))?
            }
            Some(uri) => {
                let file = base.join(percent_decode(uri));
                let role = format!("glTF buffer {i} (of {})", path.display());
                read_bounded(&file, &role, MAX_MODEL_BYTES).map_err(|e| {
                    if file.exists() {
                        e
                    } else {
                        SceneError::new(path, format!("buffer {i}: file {} not found", file.display()))
                    }
                })?
            }
        };
        if (data.len() as u64) < declared {
            return Err(SceneError::new(
                path,
                format!("buffer {i}: byteLength is {declared} but its data has {} bytes", data.len()),
            ));
        }
        total += data.len() as u64;
        if total > 2 * MAX_MODEL_BYTES {
            return Err(SceneError::new(path, format!("buffers total more than {} bytes", 2 * MAX_MODEL_BYTES)));
        }
        out.push(data);
    }
    Ok(out)
}

/// RFC 4648 base64 (padding optional, no whitespace), as data URIs carry it.
pub(super) fn decode_base64(text: &str) -> Result<Vec<u8>, String> {
    let value = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            _ => return None,
        } as u32)
    };
    let text = text.trim_end_matches('=').as_bytes();
    let mut out = Vec::with_capacity(text.len() / 4 * 3 + 3);
    for chunk in text.chunks(4) {
        if chunk.len() == 1 {
            return Err("truncated base64".into());
        }
        let mut acc = 0u32;
        for (k, &c) in chunk.iter().enumerate() {
            let v = value(c).ok_or_else(|| format!("'{}' is not a base64 character", c as char))?;
            acc |= v << (18 - 6 * k);
        }
        let bytes = acc.to_be_bytes();
        out.extend_from_slice(&bytes[1..chunk.len()]);
    }
    Ok(out)
}

/// `%XX` escapes of a relative URI, as file names carry them.
pub(super) fn percent_decode(uri: &str) -> String {
    let b = uri.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        if b[i] == b'%' && i + 2 < b.len() {
            if let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// The component type and shape of each attribute neelab reads (POSITION, NORMAL, indices),
/// then accessor and buffer-view ranges against the buffers' lengths. After `from_json`, so
/// every index is known to be in range.
pub fn check_accessors(root: &json::Root) -> Result<(), String> {
    let kind_of = |i: usize| {
        let a = &root.accessors[i];
        match (&a.component_type, &a.type_) {
            (Checked::Valid(c), Checked::Valid(t)) => Ok((c.0, *t, a.buffer_view.is_some())),
            _ => Err(format!("accessor {i}: unknown componentType or type")),
        }
    };
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let at = || format!("mesh {m}, primitive {p}");
            use json::mesh::Semantic;
            for (semantic, index) in &prim.attributes {
                let (name, allowed, requirement): (&str, &[(ComponentType, Type)], &str) = match semantic {
                    Checked::Valid(Semantic::Positions) => {
                        ("POSITION", &[(ComponentType::F32, Type::Vec3)], "Vec3 of F32")
                    }
                    Checked::Valid(Semantic::Normals) => ("NORMAL", &[(ComponentType::F32, Type::Vec3)], "Vec3 of F32"),
                    Checked::Valid(Semantic::Tangents) => {
                        ("TANGENT", &[(ComponentType::F32, Type::Vec4)], "Vec4 of F32")
                    }
                    Checked::Valid(Semantic::TexCoords(0)) => (
                        "TEXCOORD_0",
                        &[
                            (ComponentType::F32, Type::Vec2),
                            (ComponentType::U8, Type::Vec2),
                            (ComponentType::U16, Type::Vec2),
                        ],
                        "Vec2 of F32, or of U8 or U16 normalized",
                    ),
                    _ => continue,
                };
                let (component, kind, has_view) = kind_of(index.value())?;
                if !allowed.contains(&(component, kind)) {
                    return Err(format!(
                        "{}: {name} (accessor {}) is {kind:?} of {component:?}; glTF requires {requirement}",
                        at(),
                        index.value()
                    ));
                }
                let normalized = root.accessors[index.value()].normalized;
                if name == "TEXCOORD_0" && component != ComponentType::F32 && !normalized {
                    return Err(format!(
                        "{}: TEXCOORD_0 (accessor {}) is {component:?} but not normalized; glTF requires normalized integers",
                        at(),
                        index.value()
                    ));
                }
                if !has_view {
                    return Err(format!("{}: {name} (accessor {}) has no bufferView", at(), index.value()));
                }
            }
            if !prim.attributes.keys().any(|s| matches!(s, Checked::Valid(Semantic::Positions))) {
                return Err(format!("{}: no POSITION attribute", at()));
            }
            if let Some(index) = prim.indices {
                let (component, kind, has_view) = kind_of(index.value())?;
                let ok = matches!(component, ComponentType::U8 | ComponentType::U16 | ComponentType::U32);
                if !ok || kind != Type::Scalar {
                    return Err(format!(
                        "{}: indices (accessor {}) are {kind:?} of {component:?}; glTF requires Scalar of U8, U16 or U32",
                        at(),
                        index.value()
                    ));
                }
                if !has_view {
                    return Err(format!("{}: indices (accessor {}) have no bufferView", at(), index.value()));
                }
            }
        }
    }
    for (v, view) in root.buffer_views.iter().enumerate() {
        let buffer = &root.buffers[view.buffer.value()];
        let end = view.byte_offset.map_or(0, |o| o.0) as u128 + view.byte_length.0 as u128;
        if end > buffer.byte_length.0 as u128 {
            return Err(format!(
                "bufferView {v}: bytes up to {end} of buffer {} which has {}",
                view.buffer.value(),
                buffer.byte_length.0
            ));
        }
    }
    for (a, accessor) in root.accessors.iter().enumerate() {
        let (Checked::Valid(component), Checked::Valid(kind)) = (&accessor.component_type, &accessor.type_) else {
            return Err(format!("accessor {a}: unknown componentType or type"));
        };
        let count = accessor.count.0;
        if count == 0 || count > MAX_MESH_ELEMENTS {
            return Err(format!("accessor {a}: count {count} (must be in 1..={MAX_MESH_ELEMENTS})"));
        }
        if accessor.sparse.is_some() {
            return Err(format!("accessor {a}: sparse accessors are not supported"));
        }
        let element = (component.0.size() * kind.multiplicity()) as u128;
        let Some(view_index) = accessor.buffer_view else {
            continue; // All zeros: refused below where it would be read.
        };
        let view = &root.buffer_views[view_index.value()];
        let stride = match view.byte_stride {
            Some(s) => {
                if (s.0 as u128) < element {
                    return Err(format!(
                        "accessor {a}: bufferView {} has byteStride {} but one {kind:?} of {:?} takes {element} bytes",
                        view_index.value(),
                        s.0,
                        component.0
                    ));
                }
                s.0 as u128
            }
            None => element,
        };
        let offset = accessor.byte_offset.map_or(0, |o| o.0) as u128;
        let needed = offset + stride * (count as u128 - 1) + element;
        if needed > view.byte_length.0 as u128 {
            return Err(format!(
                "accessor {a}: {count} elements need {needed} bytes of bufferView {} which has {}",
                view_index.value(),
                view.byte_length.0
            ));
        }
    }
    Ok(())
}

/// A node's name for messages: `#5 'arm'` or `#5`.
pub fn node_label(root: &json::Root, i: usize) -> String {
    match root.nodes.get(i).and_then(|n| n.name.as_deref()) {
        Some(name) => format!("#{i} '{name}'"),
        None => format!("#{i}"),
    }
}

/// The node graph is a forest (glTF 2.0: "the node hierarchy must be a set of disjoint strict
/// trees"): no node is its own ancestor, none has two parents (or is listed twice), no scene
/// root is another node's child; and the mesh instances reachable from `scene` stay within
/// [`MAX_INSTANCES`].
pub fn check_node_graph(root: &json::Root, scene: usize) -> Result<(), String> {
    let n = root.nodes.len();
    let mut parent: Vec<Option<usize>> = vec![None; n];
    for (p, node) in root.nodes.iter().enumerate() {
        for child in node.children.iter().flatten() {
            let c = child.value();
            if c == p {
                return Err(format!("node {} is its own child", node_label(root, p)));
            }
            if let Some(other) = parent[c] {
                let how = if other == p {
                    "is listed twice by".to_string()
                } else {
                    format!("has two parents: {} and", node_label(root, other))
                };
                return Err(format!(
                    "node {} {how} {} (glTF node graphs are trees)",
                    node_label(root, c),
                    node_label(root, p)
                ));
            }
            parent[c] = Some(p);
        }
    }
    // With at most one parent each, the nodes not reachable from a parentless node lie on
    // (or under) a cycle.
    let mut reached = vec![false; n];
    let mut stack: Vec<usize> = (0..n).filter(|&i| parent[i].is_none()).collect();
    while let Some(i) = stack.pop() {
        reached[i] = true;
        stack.extend(root.nodes[i].children.iter().flatten().map(|c| c.value()));
    }
    if let Some(i) = reached.iter().position(|r| !r) {
        let mut cycle = vec![i];
        let mut at = parent[i];
        while let Some(p) = at.filter(|p| !cycle.contains(p)) {
            cycle.push(p);
            at = parent[p];
        }
        let names: Vec<String> = cycle.iter().rev().map(|&k| node_label(root, k)).collect();
        return Err(format!("the node graph has a cycle: {} (glTF node graphs are trees)", names.join(" → ")));
    }
    let roots = &root.scenes[scene].nodes;
    let mut instances = 0usize;
    let mut seen = vec![false; n];
    for r in roots {
        let r = r.value();
        if let Some(p) = parent[r] {
            return Err(format!(
                "scene {scene}: root node {} is also a child of node {}",
                node_label(root, r),
                node_label(root, p)
            ));
        }
        if seen[r] {
            return Err(format!("scene {scene}: root node {} is listed twice", node_label(root, r)));
        }
        let mut stack = vec![r];
        while let Some(i) = stack.pop() {
            seen[i] = true;
            instances += root.nodes[i].mesh.is_some() as usize;
            stack.extend(root.nodes[i].children.iter().flatten().map(|c| c.value()));
        }
    }
    if instances > MAX_INSTANCES {
        return Err(format!("scene {scene} has {instances} mesh instances (at most {MAX_INSTANCES})"));
    }
    Ok(())
}

/// Every number neelab reads from the JSON against the range the glTF spec gives it.
/// Each image has exactly one source, and one in a buffer view says what it is (the gltf
/// crate's `Image::source` unwraps both: it panicked on an image with neither a `uri` nor a
/// `bufferView`, and on a `bufferView` without `mimeType`); the view exists.
pub fn check_images(root: &json::Root) -> Result<(), String> {
    for (i, image) in root.images.iter().enumerate() {
        let label = match image.name.as_deref() {
            Some(n) => format!("image {i} '{n}'"),
            None => format!("image {i}"),
        };
        match (&image.uri, &image.buffer_view) {
            (Some(_), Some(_)) => return Err(format!("{label}: has both a uri and a bufferView (glTF allows one)")),
            (None, None) => return Err(format!("{label}: has neither a uri nor a bufferView")),
            (None, Some(view)) => {
                match image.mime_type.as_ref().map(|m| m.0.as_str()) {
                    Some("image/png" | "image/jpeg") => {}
                    Some(other) => {
                        return Err(format!(
                            "{label}: mimeType '{other}' (a bufferView image is image/png or image/jpeg)"
                        ))
                    }
                    None => {
                        return Err(format!("{label}: a bufferView image needs a mimeType (image/png or image/jpeg)"))
                    }
                }
                if view.value() >= root.buffer_views.len() {
                    return Err(format!(
                        "{label}: bufferView {} (the file has {})",
                        view.value(),
                        root.buffer_views.len()
                    ));
                }
            }
            (Some(_), None) => {}
        }
    }
    Ok(())
}

pub fn check_values(root: &json::Root) -> Result<(), String> {
    let unit = |what: String, values: &[f32]| -> Result<(), String> {
        match values.iter().find(|v| !(v.is_finite() && (0.0..=1.0).contains(*v))) {
            Some(v) => Err(format!("{what} must be in [0, 1], got {v}")),
            None => Ok(()),
        }
    };
    for (i, m) in root.materials.iter().enumerate() {
        let label = match m.name.as_deref() {
            Some(n) => format!("material {i} '{n}'"),
            None => format!("material {i}"),
        };
        let pbr = &m.pbr_metallic_roughness;
        unit(format!("{label}: baseColorFactor"), &pbr.base_color_factor.0)?;
        unit(format!("{label}: metallicFactor"), &[pbr.metallic_factor.0])?;
        unit(format!("{label}: roughnessFactor"), &[pbr.roughness_factor.0])?;
        unit(format!("{label}: emissiveFactor"), &m.emissive_factor.0)?;
        if let Some(c) = m.alpha_cutoff.map(|c| c.0) {
            if !(c.is_finite() && c >= 0.0) {
                return Err(format!("{label}: alphaCutoff must be finite and >= 0, got {c}"));
            }
        }
        let strength = m.extensions.as_ref().and_then(|e| e.emissive_strength.as_ref()).map(|s| s.emissive_strength.0);
        if let Some(s) = strength {
            if !(s.is_finite() && s >= 0.0) {
                return Err(format!("{label}: KHR_materials_emissive_strength must be finite and >= 0, got {s}"));
            }
            if m.emissive_factor.0.iter().any(|f| !(f * s).is_finite()) {
                return Err(format!("{label}: emissiveFactor × emissiveStrength overflows f32"));
            }
        }
        let ext = m.extensions.as_ref();
        if let Some(t) = ext.and_then(|e| e.transmission.as_ref()) {
            unit(format!("{label}: KHR_materials_transmission transmissionFactor"), &[t.transmission_factor.0])?;
        }
        if let Some(ior) = ext.and_then(|e| e.ior.as_ref()).map(|i| i.ior.0) {
            // The extension allows [1, ∞) (and 0, an old spelling of "no refraction", which
            // nothing here would honour: refused like any other value below 1).
            if !(ior.is_finite() && ior >= 1.0) {
                return Err(format!("{label}: KHR_materials_ior ior must be finite and >= 1, got {ior}"));
            }
        }
        if let Some(v) = ext.and_then(|e| e.volume.as_ref()) {
            unit(format!("{label}: KHR_materials_volume attenuationColor"), &v.attenuation_color.0)?;
            let d = v.attenuation_distance.0;
            // +∞ (the default) means no absorption; otherwise finite and > 0.
            if !(d > 0.0) || d.is_nan() {
                return Err(format!("{label}: KHR_materials_volume attenuationDistance must be > 0, got {d}"));
            }
        }
    }
    for (i, c) in root.cameras.iter().enumerate() {
        if let Some(p) = &c.perspective {
            if !(p.yfov.is_finite() && p.yfov > 0.0 && p.yfov < std::f32::consts::PI) {
                return Err(format!("camera {i}: yfov must be in (0, π) radians, got {}", p.yfov));
            }
            if !(p.znear.is_finite() && p.znear > 0.0) {
                return Err(format!("camera {i}: znear must be finite and > 0, got {}", p.znear));
            }
            if let Some(a) = p.aspect_ratio.filter(|a| !(a.is_finite() && *a > 0.0)) {
                return Err(format!("camera {i}: aspectRatio must be finite and > 0, got {a}"));
            }
        }
    }
    let lights = root.extensions.as_ref().and_then(|e| e.khr_lights_punctual.as_ref()).map(|l| l.lights.as_slice());
    for (i, light) in lights.unwrap_or(&[]).iter().enumerate() {
        let label = format!("KHR_lights_punctual light {i}");
        unit(format!("{label}: color"), &light.color)?;
        if !(light.intensity.is_finite() && light.intensity >= 0.0) {
            return Err(format!("{label}: intensity must be finite and >= 0, got {}", light.intensity));
        }
        if let Some(spot) = &light.spot {
            let (inner, outer) = (spot.inner_cone_angle, spot.outer_cone_angle);
            if !(inner >= 0.0 && inner < outer && outer <= std::f32::consts::FRAC_PI_2) {
                return Err(format!("{label}: need 0 <= innerConeAngle < outerConeAngle <= π/2, got {inner}, {outer}"));
            }
        }
        if let Some(r) = light.range.filter(|r| !(r.is_finite() && *r > 0.0)) {
            return Err(format!("{label}: range must be finite and > 0, got {r}"));
        }
    }
    for (i, node) in root.nodes.iter().enumerate() {
        let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
        let ok = node.matrix.is_none_or(|m| finite(&m))
            && node.translation.is_none_or(|t| finite(&t))
            && node.rotation.as_ref().is_none_or(|r| finite(&r.0))
            && node.scale.is_none_or(|s| finite(&s));
        if !ok {
            return Err(format!("node {}: transform is not finite", node_label(root, i)));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_and_percent_decoding() {
        assert_eq!(decode_base64("aGVsbG8=").unwrap(), b"hello");
        assert_eq!(decode_base64("aGVsbG8").unwrap(), b"hello");
        assert_eq!(decode_base64("AAECAw==").unwrap(), [0, 1, 2, 3]);
        assert!(decode_base64("a").is_err());
        assert!(decode_base64("a$bc").is_err());
        assert_eq!(percent_decode("my%20file.bin"), "my file.bin");
        assert_eq!(percent_decode("100%"), "100%");
        assert_eq!(percent_decode("a%2"), "a%2");
    }

    #[test]
    fn integers_beyond_32_bits_are_refused_by_path() {
        assert!(check_integers_fit_u32(br#"{"textures": [{"source": 4294967295}]}"#).is_ok());
        let e = check_integers_fit_u32(br#"{"textures": [{"sampler": 0}, {"source": 4294967296}]}"#).unwrap_err();
        assert!(e.contains("textures[1].source: 4294967296 does not fit 32 bits"), "{e}");
        let e = check_integers_fit_u32(
            br#"{"meshes": [{"primitives": [{"attributes": {"POSITION": 1e0, "TEXCOORD_0": 18446744073709551615}}]}]}"#,
        )
        .unwrap_err();
        assert!(e.contains("meshes[0].primitives[0].attributes.TEXCOORD_0"), "{e}");
        // User data may hold any number.
        assert!(check_integers_fit_u32(br#"{"nodes": [{"extras": {"id": 123456789012345}}]}"#).is_ok());
    }

    #[test]
    fn glb_container_is_checked() {
        assert!(split_glb(b"glTF").unwrap_err().contains("cut short"));
        let mut glb = b"glTF".to_vec();
        glb.extend(2u32.to_le_bytes());
        glb.extend(1000u32.to_le_bytes());
        assert!(split_glb(&glb).unwrap_err().contains("claims 1000 bytes"));
        let json = b"{}  ";
        let mut glb = b"glTF".to_vec();
        glb.extend(2u32.to_le_bytes());
        glb.extend((12 + 8 + json.len() as u32).to_le_bytes());
        glb.extend((json.len() as u32).to_le_bytes());
        glb.extend(0x4E4F_534Au32.to_le_bytes());
        glb.extend(json);
        assert_eq!(split_glb(&glb).unwrap(), (&json[..], None));
        let n = glb.len();
        glb[12..16].copy_from_slice(&(u32::MAX).to_le_bytes());
        assert!(split_glb(&glb).unwrap_err().contains("only 4 remain"), "{n}");
    }
}
