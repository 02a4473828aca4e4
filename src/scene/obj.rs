//! OBJ + MTL via tobj: triangulated, one mesh (one BLAS) per file with per-triangle
//! materials, positions read in f64 and rebased on the scene's render origin.
//!
//! Material conventions: `Kd` = Lambert albedo (0.8 grey when absent), `Ke` = emitted radiance
//! (front side), `illum` 3 or 5 = perfect mirror with reflectance `Ks`. `Ks`/`Ns` of other
//! illumination models are read but not rendered (a warning says so).
use super::{Instance, Scene, SceneError};
use crate::materials::Material;
use glam::{DVec3, Mat4, Vec3};
use std::path::Path;

/// Albedo of OBJ faces without a material, or of materials without `Kd`.
pub const DEFAULT_OBJ_ALBEDO: f32 = 0.8;

pub fn load_into(scene: &mut Scene, path: &Path) -> Result<(), SceneError> {
    let text = std::fs::read_to_string(path).map_err(|e| SceneError::new(path, format!("cannot read: {e}")))?;
    validate_obj_text(&text).map_err(|m| SceneError::new(path, m))?;

    let options = tobj::LoadOptions { triangulate: true, single_index: true, ..Default::default() };
    let (models, materials) =
        tobj::load_obj(path, &options).map_err(|e| SceneError::new(path, format!("OBJ parse error: {e}")))?;
    let materials = match materials {
        Ok(m) => m,
        Err(e) => {
            let lib = mtllib_name(&text).unwrap_or_else(|| "material library".into());
            let lib_path = path.parent().unwrap_or(Path::new(".")).join(&lib);
            return Err(SceneError::new(
                &lib_path,
                format!("cannot load material library (referenced by {}): {e}", path.display()),
            ));
        }
    };

    let first_material = scene.materials.len() as u32;
    for m in &materials {
        scene.materials.push(convert_material(m, &mut scene.stats.warnings, path));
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
    let name = path.file_stem().map_or_else(|| "obj".to_string(), |s| s.to_string_lossy().into_owned());
    let mut out = super::Mesh {
        name,
        positions: Vec::new(),
        normals: any_normals.then(Vec::new),
        indices: Vec::new(),
        material_ids: Vec::new(),
    };
    for model in models {
        let mesh = &model.mesh;
        if mesh.indices.is_empty() {
            continue;
        }
        let base = out.positions.len() as u32;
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
        let material = match mesh.material_id {
            Some(id) if id < materials.len() => first_material + id as u32,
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

fn convert_material(m: &tobj::Material, warnings: &mut Vec<String>, path: &Path) -> Material {
    let rgb = |c: Option<[f64; 3]>| c.map(|c| glam::DVec3::from_array(c).as_vec3());
    let kd = rgb(m.diffuse).unwrap_or(Vec3::splat(DEFAULT_OBJ_ALBEDO));
    let ks = rgb(m.specular).unwrap_or(Vec3::ZERO);
    let ke = rgb(m.emissive).unwrap_or(Vec3::ZERO);
    let illum = m.illumination_model.unwrap_or(2);
    let mut material = if illum == 3 || illum == 5 {
        Material::mirror(m.name.clone(), ks)
    } else {
        if ks.max_element() > 0.0 {
            warnings.push(format!(
                "{}: material '{}': Ks/Ns of illum {illum} are not rendered (Lambert with Kd)",
                path.display(),
                m.name
            ));
        }
        Material::lambert(m.name.clone(), kd)
    };
    if m.diffuse_texture.is_some() {
        warnings.push(format!(
            "{}: material '{}': textures are not supported (map_Kd ignored)",
            path.display(),
            m.name
        ));
    }
    material.emission = ke.max(Vec3::ZERO);
    material
}

fn mtllib_name(text: &str) -> Option<String> {
    text.lines().find_map(|l| l.trim().strip_prefix("mtllib").map(|rest| rest.trim().to_string()))
}

/// Checks what tobj would accept silently or report without a line: non-finite or malformed
/// numbers in `v`/`vn`, and face indices out of range. Returns "line N: problem".
fn validate_obj_text(text: &str) -> Result<(), String> {
    let (mut n_v, mut n_vt, mut n_vn) = (0i64, 0i64, 0i64);
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.split('#').next().unwrap_or("").trim();
        let mut words = line.split_whitespace();
        let Some(keyword) = words.next() else {
            continue;
        };
        let numbers = |words: std::str::SplitWhitespace, what: &str, min: usize| -> Result<Vec<f32>, String> {
            let values: Vec<&str> = words.collect();
            if values.len() < min {
                return Err(format!("line {line_no}: {what} needs {min} numbers, found {}", values.len()));
            }
            values
                .iter()
                .map(|w| match w.parse::<f32>() {
                    Ok(x) if x.is_finite() => Ok(x),
                    Ok(_) => Err(format!("line {line_no}: {what} has a non-finite value '{w}'")),
                    Err(_) => Err(format!("line {line_no}: {what} has a malformed number '{w}'")),
                })
                .collect()
        };
        match keyword {
            "v" => {
                numbers(words, "vertex position", 3)?;
                n_v += 1;
            }
            "vn" => {
                numbers(words, "vertex normal", 3)?;
                n_vn += 1;
            }
            "vt" => {
                numbers(words, "texture coordinate", 1)?;
                n_vt += 1;
            }
            "f" => {
                let verts: Vec<&str> = words.collect();
                if verts.len() < 3 {
                    return Err(format!("line {line_no}: face has {} vertices (at least 3 needed)", verts.len()));
                }
                for v in verts {
                    for (k, part) in v.split('/').enumerate() {
                        if part.is_empty() && k > 0 {
                            continue;
                        }
                        let count = [n_v, n_vt, n_vn].get(k).copied().unwrap_or(0);
                        let idx: i64 =
                            part.parse().map_err(|_| format!("line {line_no}: malformed face index '{v}'"))?;
                        let ok = if idx > 0 { idx <= count } else { idx < 0 && -idx <= count };
                        if !ok {
                            return Err(format!(
                                "line {line_no}: face index '{v}' is out of range ({count} defined so far)"
                            ));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::validate_obj_text;

    #[test]
    fn validation_names_the_line() {
        assert!(validate_obj_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").is_ok());
        let e = validate_obj_text("v 0 0 0\nv nan 0 0\n").unwrap_err();
        assert!(e.contains("line 2") && e.contains("non-finite"), "{e}");
        let e = validate_obj_text("v 0 0 0\nv 1 0 0\nf 1 2 3\n").unwrap_err();
        assert!(e.contains("line 3") && e.contains("out of range"), "{e}");
        let e = validate_obj_text("v 0 0 zero\n").unwrap_err();
        assert!(e.contains("malformed"), "{e}");
        assert!(validate_obj_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3/ -2 -1\n").is_ok());
    }
}
