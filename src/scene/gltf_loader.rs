//! glTF 2.0 (.gltf and .glb): node hierarchy and transforms, metallic-roughness factors,
//! emissive factor × KHR_materials_emissive_strength, the first camera, KHR_lights_punctual.
//!
//! Light units: KHR_lights_punctual gives candela (point, spot) and lux (directional); neelab
//! is radiometric, so the numbers are read as W/sr and W/m² (no 683 lm/W factor).
//! Textures are not supported: factors only (a warning names what was ignored).
use super::{Camera, DirectionalLight, Instance, Mesh, PointLight, Scene, SceneError, SpotLight};
use crate::materials::{Material, MaterialKind};
use glam::{DMat4, DVec3, Vec3, Vec4Swizzles};
use std::collections::HashMap;
use std::path::Path;

pub fn load_into(scene: &mut Scene, path: &Path) -> Result<(), SceneError> {
    let gltf::Gltf { document, blob } =
        gltf::Gltf::open(path).map_err(|e| SceneError::new(path, format!("glTF parse error: {e}")))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let buffers = gltf::import_buffers(&document, Some(base), blob)
        .map_err(|e| SceneError::new(path, format!("glTF buffer error: {e}")))?;

    let first_material = scene.materials.len() as u32;
    for m in document.materials() {
        scene.materials.push(convert_material(&m, &mut scene.stats.warnings, path));
    }
    let mut default_material = None;

    let root_scene = document.default_scene().or_else(|| document.scenes().next());
    let Some(root_scene) = root_scene else {
        scene.stats.warnings.push(format!("{}: no glTF scene: nothing to draw", path.display()));
        return Ok(());
    };

    // World transforms are composed in f64. A first pass bounds the mesh instances (from the
    // POSITION accessors' min/max) so the render origin is known before anything is rounded
    // to f32 (Scene::origin).
    let node_matrix =
        |node: &gltf::Node| DMat4::from_cols_array_2d(&node.transform().matrix().map(|c| c.map(f64::from)));
    let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    let mut stack: Vec<(gltf::Node, DMat4)> = root_scene.nodes().map(|n| (n, DMat4::IDENTITY)).collect();
    while let Some((node, parent)) = stack.pop() {
        let world = parent * node_matrix(&node);
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives() {
                let b = prim.bounding_box();
                for corner in 0..8 {
                    let pick = |axis: usize| if corner >> axis & 1 == 0 { b.min[axis] } else { b.max[axis] } as f64;
                    let p = world.transform_point3(DVec3::new(pick(0), pick(1), pick(2)));
                    if p.is_finite() {
                        lo = lo.min(p);
                        hi = hi.max(p);
                    }
                }
            }
        }
        stack.extend(node.children().map(|c| (c, world)));
    }
    scene.establish_origin(lo, hi);
    let to_render = DMat4::from_translation(-scene.origin);

    let mut mesh_map: HashMap<usize, usize> = HashMap::new();
    // Depth-first in document order (the stack holds siblings reversed), so "the first
    // camera" is the first one a reader of the file meets.
    let mut stack: Vec<(gltf::Node, DMat4)> = root_scene.nodes().map(|n| (n, DMat4::IDENTITY)).collect();
    stack.reverse();
    while let Some((node, parent)) = stack.pop() {
        let world_f64 = parent * node_matrix(&node);
        let node_name = node.name().map_or_else(|| format!("#{}", node.index()), |n| format!("'{n}'"));
        if !world_f64.is_finite() {
            return Err(SceneError::new(path, format!("node {node_name}: transform is not finite")));
        }
        // Render coordinates: rebased in f64, then rounded once.
        let world = (to_render * world_f64).as_mat4();
        if let Some(mesh) = node.mesh() {
            let ours = match mesh_map.get(&mesh.index()) {
                Some(&i) => i,
                None => {
                    let m = convert_mesh(&mesh, &buffers, first_material, &mut default_material, scene, path)?;
                    scene.meshes.push(m);
                    mesh_map.insert(mesh.index(), scene.meshes.len() - 1);
                    scene.meshes.len() - 1
                }
            };
            scene.instances.push(Instance { mesh: ours, transform: world });
        }
        if let Some(cam) = node.camera() {
            match cam.projection() {
                gltf::camera::Projection::Perspective(p) => {
                    let from = world.w_axis.xyz();
                    let forward = world.transform_vector3(-Vec3::Z).normalize();
                    let up = world.transform_vector3(Vec3::Y).normalize();
                    let camera = Camera { from, to: from + forward, up, vfov: p.yfov().to_degrees() };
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
            let direction = world.transform_vector3(-Vec3::Z).normalize();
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
        let children: Vec<_> = node.children().map(|c| (c, world_f64)).collect();
        stack.extend(children.into_iter().rev());
    }
    Ok(())
}

fn convert_material(m: &gltf::Material, warnings: &mut Vec<String>, path: &Path) -> Material {
    let pbr = m.pbr_metallic_roughness();
    let name = m.name().map_or_else(|| format!("material#{}", m.index().unwrap_or(0)), str::to_string);
    if pbr.base_color_texture().is_some()
        || pbr.metallic_roughness_texture().is_some()
        || m.emissive_texture().is_some()
    {
        warnings.push(format!("{}: material '{name}': textures are not supported (factors only)", path.display()));
    }
    let base = Vec3::from_slice(&pbr.base_color_factor()[..3]);
    let emission = Vec3::from_array(m.emissive_factor()) * m.emissive_strength().unwrap_or(1.0);
    Material {
        name,
        kind: MaterialKind::MetalRough,
        base_color: base,
        emission,
        specular: Vec3::ZERO,
        roughness: pbr.roughness_factor(),
        metallic: pbr.metallic_factor(),
    }
}

fn convert_mesh(
    mesh: &gltf::Mesh,
    buffers: &[gltf::buffer::Data],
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
        indices: Vec::new(),
        material_ids: Vec::new(),
    };
    for prim in mesh.primitives() {
        let mode = prim.mode();
        if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
            scene.stats.skipped_primitives += 1;
            continue;
        }
        let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
        let where_ = || format!("mesh '{mesh_name}', primitive {}", prim.index());
        let positions: Vec<Vec3> = reader
            .read_positions()
            .ok_or_else(|| SceneError::new(path, format!("{}: no POSITION attribute", where_())))?
            .map(Vec3::from_array)
            .collect();
        if let Some(k) = positions.iter().position(|p| !p.is_finite()) {
            return Err(SceneError::new(
                path,
                format!("{}: position {k} is not finite ({:?})", where_(), positions[k]),
            ));
        }
        let base = out.positions.len() as u32;
        let flat: Vec<u32> = match reader.read_indices() {
            Some(ix) => ix.into_u32().collect(),
            None => (0..positions.len() as u32).collect(),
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
                    name: "gltf-default".into(),
                    kind: MaterialKind::MetalRough,
                    base_color: Vec3::ONE,
                    emission: Vec3::ZERO,
                    specular: Vec3::ZERO,
                    roughness: 1.0,
                    metallic: 1.0,
                });
                (scene.materials.len() - 1) as u32
            }),
        };
        match (reader.read_normals(), out.normals.as_mut()) {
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
        out.positions.extend(positions);
        out.material_ids.extend(std::iter::repeat_n(material, tris.len()));
        out.indices.extend(tris.into_iter().map(|t| t.map(|i| i + base)));
    }
    Ok(out)
}
