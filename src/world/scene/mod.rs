//! Scenes: what the renderer draws, loaded from OBJ + MTL, glTF 2.0 (.gltf/.glb) or a TOML
//! scene file that composes them (conventions in docs/scenes.md). No Vulkan here.
#![forbid(unsafe_code)]

pub mod bvh;
mod camera;
mod environment;
mod error;
mod gltf_loader;
mod gltf_validate;
pub mod input;
mod mesh;
pub mod numeric;
mod obj;
mod obj_writer;
mod scene_file;
pub mod tangents;
pub mod texture;

pub use camera::Camera;
pub use environment::{load_environment_exr, EnvironmentMap};
pub use error::SceneError;
pub use mesh::{Mesh, TriangleFilter};
pub use obj_writer::{icosphere, ObjWriter};

use crate::materials::Material;
use glam::{DVec3, Mat4, Vec3};
use std::path::{Path, PathBuf};

/// Where the built-in default scene lives (made by `cargo xtask gen-assets`).
pub const DEFAULT_SCENE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes/cornell/cornell.toml");

/// A scene whose bounds' centre is more than this many diagonals from the world origin is
/// rebased on that centre (`Scene::origin`). Below it, f32 keeps coordinates within ~1e-5 of
/// the scene's size, and scenes keep the coordinates their files give.
pub const REBASE_DISTANCE: f64 = 64.0;

/// One placement of a mesh in the world.
#[derive(Debug, Clone)]
pub struct Instance {
    pub mesh: usize,
    pub transform: Mat4,
}

/// An isotropic point light with radiant intensity `intensity` (W/sr per RGB channel).
#[derive(Debug, Clone, PartialEq)]
pub struct PointLight {
    pub position: Vec3,
    pub intensity: Vec3,
}

/// A glTF spot light: intensity (W/sr) along `direction`, smooth falloff between the inner
/// and outer cone angles (radians) as KHR_lights_punctual defines.
#[derive(Debug, Clone, PartialEq)]
pub struct SpotLight {
    pub position: Vec3,
    pub direction: Vec3,
    pub intensity: Vec3,
    pub inner_cone_angle: f32,
    pub outer_cone_angle: f32,
}

/// A directional light: irradiance (W/m²) arriving along `direction` (the way light travels).
#[derive(Debug, Clone, PartialEq)]
pub struct DirectionalLight {
    pub direction: Vec3,
    pub irradiance: Vec3,
}

/// What surrounds the scene: radiance for rays that escape.
#[derive(Debug, Clone, PartialEq)]
pub enum Environment {
    /// Uniform radiance (black = no environment).
    Color(Vec3),
    /// Lat-long map × scale.
    Map { map: EnvironmentMap, scale: f32 },
}

impl Environment {
    /// Whether it emits anything.
    pub fn has_energy(&self) -> bool {
        match self {
            Environment::Color(c) => c.max_element() > 0.0,
            Environment::Map { map, scale } => *scale > 0.0 && map.texels.iter().any(|t| t.max_element() > 0.0),
        }
    }
}

/// Render settings a scene file may set; the CLI overrides them (`render::RenderSettings`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RenderConfig {
    pub width: Option<u32>,
    pub height: Option<u32>,
    pub spp: Option<u32>,
    pub max_bounces: Option<u32>,
    pub seed: Option<u32>,
}

/// What loading found and left out, for `neelab info` and the logs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoadStats {
    /// Zero-area (or numerically degenerate) triangles dropped at load.
    pub dropped_degenerate_triangles: usize,
    /// Non-triangle glTF primitives (points, lines) skipped.
    pub skipped_primitives: usize,
    /// Things that were read but do not affect the image, in words.
    pub warnings: Vec<String>,
}

#[derive(Debug, Clone)]
pub struct Scene {
    pub name: String,
    pub source: PathBuf,
    pub meshes: Vec<Mesh>,
    pub instances: Vec<Instance>,
    pub materials: Vec<Material>,
    /// Textures the materials refer to (`TextureRef::texture` indexes this).
    pub textures: Vec<texture::Texture>,
    /// The camera of the file; `None` = frame the scene bounds automatically.
    pub camera: Option<Camera>,
    /// Every perspective camera of the model files (name, camera), in the order they were
    /// met; `camera` is the one rendered (the scene file's, or the first of these).
    pub cameras: Vec<(String, Camera)>,
    pub render: RenderConfig,
    pub point_lights: Vec<PointLight>,
    pub spot_lights: Vec<SpotLight>,
    pub directional_lights: Vec<DirectionalLight>,
    pub environment: Environment,
    pub stats: LoadStats,
    /// The world position (f64) of the render origin: vertices (through instance
    /// transforms), camera and lights are all held relative to it, in f32. Zero unless the
    /// first model file's bounds lie farther from the world origin than `REBASE_DISTANCE`
    /// times their own diagonal; then it is their centre, computed from f64 coordinates, so a
    /// scene far from the origin keeps the precision of one at it (docs/next-event-estimation.md, "Precision").
    pub origin: DVec3,
    origin_fixed: bool,
    /// Every image the loaders have decoded (once each, by source and encoding) and the
    /// memory they take, held to `texture::MAX_SCENE_TEXTURE_BYTES`.
    pub texture_cache: texture::TextureCache,
}

impl Scene {
    fn empty(source: &Path) -> Scene {
        Scene {
            name: source.file_stem().map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned()),
            source: source.to_path_buf(),
            meshes: Vec::new(),
            instances: Vec::new(),
            materials: Vec::new(),
            textures: Vec::new(),
            camera: None,
            cameras: Vec::new(),
            render: RenderConfig::default(),
            point_lights: Vec::new(),
            spot_lights: Vec::new(),
            directional_lights: Vec::new(),
            environment: Environment::Color(Vec3::ZERO),
            stats: LoadStats::default(),
            origin: DVec3::ZERO,
            origin_fixed: false,
            texture_cache: texture::TextureCache::default(),
        }
    }

    /// Fixes the render origin from the world bounds of the first geometry loaded (see
    /// `origin`); later calls change nothing.
    fn establish_origin(&mut self, lo: DVec3, hi: DVec3) {
        if self.origin_fixed || !(lo.cmple(hi).all()) {
            return;
        }
        self.origin_fixed = true;
        let centre = 0.5 * (lo + hi);
        if centre.length() > REBASE_DISTANCE * (hi - lo).length() {
            self.origin = centre;
        }
    }

    /// A world position (f64) in render coordinates.
    fn to_render(&self, world: DVec3) -> Vec3 {
        (world - self.origin).as_vec3()
    }

    /// Loads a scene by extension: `.toml`, `.obj`, `.gltf`, `.glb`.
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
        if !path.exists() {
            return Err(SceneError::new(path, "file not found"));
        }
        let mut scene = match ext.as_str() {
            "toml" => scene_file::load(path)?,
            "obj" | "gltf" | "glb" => {
                let mut scene = Scene::empty(path);
                scene.add_model_file(path)?;
                scene
            }
            _ => return Err(SceneError::new(path, "unsupported scene format (expected .toml, .obj, .gltf or .glb)")),
        };
        scene.finish(path)?;
        let nothing = scene.triangle_count() == 0
            && scene.point_lights.is_empty()
            && scene.spot_lights.is_empty()
            && scene.directional_lights.is_empty()
            && !scene.environment.has_energy();
        if nothing {
            let dropped = scene.stats.dropped_degenerate_triangles;
            let why = if dropped > 0 {
                format!("nothing to render: all {dropped} triangles are degenerate (zero area in f32), and there are no lights and no environment")
            } else {
                "nothing to render: no triangles, no lights and no environment".to_string()
            };
            return Err(SceneError::new(path, why));
        }
        Ok(scene)
    }

    /// Loads the built-in default scene.
    pub fn load_default() -> Result<Scene, SceneError> {
        Scene::load(Path::new(DEFAULT_SCENE))
    }

    /// Appends the meshes, materials and (glTF) instances, cameras and lights of a model file.
    /// Returns the range of material indices it added.
    fn add_model_file(&mut self, path: &Path) -> Result<std::ops::Range<usize>, SceneError> {
        let first_material = self.materials.len();
        let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
        match ext.as_str() {
            "obj" => obj::load_into(self, path)?,
            "gltf" | "glb" => gltf_loader::load_into(self, path)?,
            _ => return Err(SceneError::new(path, "unsupported mesh format (expected .obj, .gltf or .glb)")),
        }
        Ok(first_material..self.materials.len())
    }

    /// Checks and completes a freshly loaded scene: drops degenerate triangles, empty meshes.
    fn finish(&mut self, path: &Path) -> Result<(), SceneError> {
        for (m, mesh) in self.meshes.iter_mut().enumerate() {
            self.stats.dropped_degenerate_triangles += mesh.drop_degenerate_triangles();
            let single = mesh.material_ids.iter().filter(|&&k| !self.materials[k as usize].double_sided).count();
            if single > 0 && single < mesh.material_ids.len() {
                self.stats.warnings.push(format!(
                    "{}: mesh {m} '{}' mixes single- and double-sided materials: all of it is rendered double-sided",
                    path.display(),
                    mesh.name
                ));
            }
            // Normal maps need tangent frames: MikkTSpace where the file gave none.
            let normal_mapped = mesh.material_ids.iter().any(|&k| self.materials[k as usize].normal_texture.is_some());
            if normal_mapped && mesh.tangents.is_none() && !tangents::generate(mesh) {
                self.stats.warnings.push(format!(
                    "{}: mesh {m} '{}' has a normal map but no texture coordinates to build tangents from: the map is ignored",
                    path.display(),
                    mesh.name
                ));
            }
            if mesh.indices.len() >= mesh::SPATIAL_SORT_MIN_TRIANGLES {
                mesh.sort_triangles_spatially();
            }
        }
        // Keep instance → mesh indices valid while removing empty meshes.
        let mut remap = vec![usize::MAX; self.meshes.len()];
        let mut kept = Vec::new();
        for (i, mesh) in std::mem::take(&mut self.meshes).into_iter().enumerate() {
            if !mesh.indices.is_empty() {
                remap[i] = kept.len();
                kept.push(mesh);
            }
        }
        self.meshes = kept;
        self.instances.retain_mut(|inst| {
            inst.mesh = remap[inst.mesh];
            inst.mesh != usize::MAX
        });
        for inst in &self.instances {
            if !inst.transform.is_finite() {
                return Err(SceneError::new(
                    path,
                    format!("instance of mesh '{}' has a non-finite transform", self.meshes[inst.mesh].name),
                ));
            }
        }
        Ok(())
    }

    pub fn triangle_count(&self) -> usize {
        self.instances.iter().map(|i| self.meshes[i.mesh].indices.len()).sum()
    }

    /// Triangles (over all instances) whose material emits.
    pub fn emissive_triangle_count(&self) -> usize {
        self.instances
            .iter()
            .map(|i| {
                let m = &self.meshes[i.mesh];
                m.material_ids.iter().filter(|&&id| self.materials[id as usize].is_emissive()).count()
            })
            .sum()
    }

    /// World-space axis-aligned bounds of all instances (a unit box around the origin when empty).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for inst in &self.instances {
            for p in &self.meshes[inst.mesh].positions {
                let w = inst.transform.transform_point3(*p);
                lo = lo.min(w);
                hi = hi.max(w);
            }
        }
        if lo.x > hi.x {
            (Vec3::splat(-1.0), Vec3::splat(1.0))
        } else {
            (lo, hi)
        }
    }

    /// A 64-bit FNV-1a hash of what the scene renders — geometry, placements, materials,
    /// textures' texels, lights, environment — and not of where its files lie: the ranges of
    /// one render, rendered on other machines from copies of the files, carry the same hash
    /// (`neelab merge` checks it). The camera is in the settings, not here.
    pub fn content_hash(&self) -> u64 {
        let mut h = crate::hash::Fnv1a::default();
        let mut eat = |bytes: &[u8]| h.eat(bytes);
        for m in &self.meshes {
            eat(bytemuck::cast_slice(&m.positions));
            eat(bytemuck::cast_slice(&m.indices));
            eat(bytemuck::cast_slice(&m.material_ids));
            if let Some(n) = &m.normals {
                eat(bytemuck::cast_slice(n));
            }
            if let Some(uv) = &m.uvs {
                eat(bytemuck::cast_slice(uv));
            }
        }
        for inst in &self.instances {
            eat(&(inst.mesh as u64).to_le_bytes());
            eat(bytemuck::cast_slice(&inst.transform.to_cols_array()));
        }
        for t in &self.textures {
            eat(bytemuck::cast_slice(&t.levels[0].texels));
            eat(format!("{:?} {:?}", t.encoding, t.sampler).as_bytes());
        }
        // Small and plain: their Debug text is their content.
        eat(format!("{:?}", self.materials).as_bytes());
        eat(format!("{:?} {:?} {:?}", self.point_lights, self.spot_lights, self.directional_lights).as_bytes());
        match &self.environment {
            Environment::Color(c) => eat(format!("color {c:?}").as_bytes()),
            Environment::Map { map, scale } => {
                eat(bytemuck::cast_slice(&map.texels));
                eat(format!("map {}x{} {scale:?}", map.width, map.height).as_bytes());
            }
        }
        eat(&self.origin.x.to_le_bytes());
        eat(&self.origin.y.to_le_bytes());
        eat(&self.origin.z.to_le_bytes());
        h.finish()
    }

    /// The camera to render with: the file's, or one that frames the bounds from +Z.
    pub fn camera_or_default(&self) -> Camera {
        self.camera.clone().unwrap_or_else(|| Camera::framing(self.bounds()))
    }
}
