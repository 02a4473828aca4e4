//! GLSL sources (`shaders/`) and their compilation to SPIR-V with glslang at run time.
//!
//! Sources are embedded in the binary; `NEELAB_SHADER_DIR` (or `--shader-dir`) reads them
//! from a folder instead, so shaders can be edited and reloaded without rebuilding.
//! `#include "x.glsl"` is expanded here (once per file, with `#line` directives so glslang's
//! messages name the real file and line); `shared_layout.glsl` is generated from
//! `gpu_types`. Feature and integrator choices are `#define`s, so each scene gets SPIR-V
//! with only the code it needs.
#![forbid(unsafe_code)]

use glslang::{
    Compiler, CompilerOptions, ShaderInput, ShaderSource, SourceLanguage, SpirvVersion, Target, VulkanVersion,
};
use std::collections::HashSet;
use std::path::PathBuf;

/// The shader library, embedded at build time.
const EMBEDDED: &[(&str, &str)] = &[
    ("common.glsl", include_str!("../../shaders/common.glsl")),
    ("lib/rng.glsl", include_str!("../../shaders/lib/rng.glsl")),
    ("lib/sampler.glsl", include_str!("../../shaders/lib/sampler.glsl")),
    ("lib/sampling.glsl", include_str!("../../shaders/lib/sampling.glsl")),
    ("lib/bsdf.glsl", include_str!("../../shaders/lib/bsdf.glsl")),
    ("lib/environment.glsl", include_str!("../../shaders/lib/environment.glsl")),
    ("lib/lights.glsl", include_str!("../../shaders/lib/lights.glsl")),
    ("lib/aov.glsl", include_str!("../../shaders/lib/aov.glsl")),
    ("lib/mis.glsl", include_str!("../../shaders/lib/mis.glsl")),
    ("lib/probe.glsl", include_str!("../../shaders/lib/probe.glsl")),
    ("lib/restir.glsl", include_str!("../../shaders/lib/restir.glsl")),
    ("raygen.rgen.glsl", include_str!("../../shaders/raygen.rgen.glsl")),
    ("twin_tests.rgen.glsl", include_str!("../../shaders/twin_tests.rgen.glsl")),
    ("miss_path.rmiss.glsl", include_str!("../../shaders/miss_path.rmiss.glsl")),
    ("miss_shadow.rmiss.glsl", include_str!("../../shaders/miss_shadow.rmiss.glsl")),
    ("closest_hit.rchit.glsl", include_str!("../../shaders/closest_hit.rchit.glsl")),
    ("any_hit.rahit.glsl", include_str!("../../shaders/any_hit.rahit.glsl")),
    ("lib/display.glsl", include_str!("../../shaders/lib/display.glsl")),
    ("lib/hit.glsl", include_str!("../../shaders/lib/hit.glsl")),
    ("lib/textures.glsl", include_str!("../../shaders/lib/textures.glsl")),
    ("lib/trace_bench.glsl", include_str!("../../shaders/lib/trace_bench.glsl")),
    ("trace_bench.rgen.glsl", include_str!("../../shaders/trace_bench.rgen.glsl")),
    ("trace_bench.comp.glsl", include_str!("../../shaders/trace_bench.comp.glsl")),
    ("reorder_bench.comp.glsl", include_str!("../../shaders/reorder_bench.comp.glsl")),
    ("lib/trace_pipeline.glsl", include_str!("../../shaders/lib/trace_pipeline.glsl")),
    ("lib/trace_query.glsl", include_str!("../../shaders/lib/trace_query.glsl")),
    ("lib/trace_software.glsl", include_str!("../../shaders/lib/trace_software.glsl")),
    ("lib/path_events.glsl", include_str!("../../shaders/lib/path_events.glsl")),
    ("lib/integrator.glsl", include_str!("../../shaders/lib/integrator.glsl")),
    ("integrator.comp.glsl", include_str!("../../shaders/integrator.comp.glsl")),
    ("display.vert.glsl", include_str!("../../shaders/display.vert.glsl")),
    ("display.frag.glsl", include_str!("../../shaders/display.frag.glsl")),
    ("display_scalar.comp.glsl", include_str!("../../shaders/display_scalar.comp.glsl")),
];

/// The generated include with every shared struct and binding index.
pub const SHARED_LAYOUT_INCLUDE: &str = "shared_layout.glsl";

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    RayGen,
    Miss,
    ClosestHit,
    AnyHit,
    Compute,
    Vertex,
    Fragment,
}

#[derive(Debug, thiserror::Error)]
pub enum ShaderError {
    #[error("shader source '{0}' not found")]
    NotFound(String),
    #[error("cannot read shader '{path}': {message}")]
    Io { path: String, message: String },
    #[error("glslang could not start")]
    CompilerUnavailable,
    #[error("compiling {file}:\n{log}")]
    Compile { file: String, log: String },
}

/// The shader sources a renderer compiles from: the embedded copies, or a snapshot of a
/// folder taken when it was read — so every variant compiled later, and a failed reload, use
/// one consistent set of files.
#[derive(Debug, Clone, Default)]
pub struct ShaderSources {
    /// `None`: embedded. Otherwise (path relative to the folder, text) of every `.glsl` file.
    snapshot: Option<Vec<(String, String)>>,
}

impl ShaderSources {
    /// Embedded sources, or the folder named by `NEELAB_SHADER_DIR`.
    pub fn from_env() -> Result<Self, ShaderError> {
        match std::env::var_os("NEELAB_SHADER_DIR") {
            Some(dir) => Self::from_dir(PathBuf::from(dir)),
            None => Ok(Self::default()),
        }
    }

    /// Reads every `.glsl` file under `dir` now.
    pub fn from_dir(dir: impl Into<PathBuf>) -> Result<Self, ShaderError> {
        let root: PathBuf = dir.into();
        let io = |path: &std::path::Path, e: std::io::Error| ShaderError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        };
        let mut files = Vec::new();
        let mut stack = vec![root.clone()];
        while let Some(d) = stack.pop() {
            for entry in std::fs::read_dir(&d).map_err(|e| io(&d, e))? {
                let path = entry.map_err(|e| io(&d, e))?.path();
                if path.is_dir() {
                    stack.push(path);
                } else if path.extension().is_some_and(|e| e == "glsl") {
                    let rel = path.strip_prefix(&root).expect("under root").to_string_lossy().replace('\\', "/");
                    files.push((rel, std::fs::read_to_string(&path).map_err(|e| io(&path, e))?));
                }
            }
        }
        Ok(ShaderSources { snapshot: Some(files) })
    }

    pub fn read(&self, name: &str) -> Result<String, ShaderError> {
        if name == SHARED_LAYOUT_INCLUDE {
            return Ok(crate::gpu_types::glsl_header());
        }
        let found = match &self.snapshot {
            Some(files) => files.iter().find(|(n, _)| n == name).map(|(_, s)| s.clone()),
            None => EMBEDDED.iter().find(|(n, _)| *n == name).map(|(_, s)| s.to_string()),
        };
        found.ok_or_else(|| ShaderError::NotFound(name.into()))
    }

    /// A hash of every source a renderer may compile (and of the shared layout header): what
    /// a cached render's key needs to notice an edited shader.
    pub fn content_hash(&self) -> u64 {
        let mut h = crate::hash::Fnv1a::default();
        let mut eat = |name: &str, text: &str| {
            h.eat(name.as_bytes());
            h.eat(&[0]);
            h.eat(text.as_bytes());
            h.eat(&[0]);
        };
        eat(SHARED_LAYOUT_INCLUDE, &crate::gpu_types::glsl_header());
        let mut files: Vec<(&str, &str)> = match &self.snapshot {
            Some(files) => files.iter().map(|(n, t)| (n.as_str(), t.as_str())).collect(),
            None => EMBEDDED.to_vec(),
        };
        files.sort();
        files.iter().for_each(|(n, t)| eat(n, t));
        h.finish()
    }

    /// `name` with every `#include` expanded (each file once).
    pub fn expand(&self, name: &str) -> Result<String, ShaderError> {
        let mut seen = HashSet::new();
        let mut out = String::new();
        self.expand_into(name, &mut seen, &mut out, true)?;
        Ok(out)
    }

    fn expand_into(
        &self,
        name: &str,
        seen: &mut HashSet<String>,
        out: &mut String,
        top: bool,
    ) -> Result<(), ShaderError> {
        if !seen.insert(name.to_string()) {
            return Ok(());
        }
        let text = self.read(name)?;
        for (i, line) in text.lines().enumerate() {
            let trimmed = line.trim_start();
            if let Some(rest) = trimmed.strip_prefix("#include") {
                let inc = rest.trim().trim_matches(|c| c == '"' || c == '<' || c == '>');
                out.push_str(&format!("#line 1 \"{inc}\"\n"));
                self.expand_into(inc, seen, out, false)?;
                out.push_str(&format!("#line {} \"{name}\"\n", i + 2));
            } else {
                out.push_str(line);
                out.push('\n');
                // After `#version` (which must come first) name the top-level file.
                if top && trimmed.starts_with("#version") {
                    out.push_str("#extension GL_GOOGLE_cpp_style_line_directive : require\n");
                    out.push_str(&format!("#line {} \"{name}\"\n", i + 2));
                }
            }
        }
        Ok(())
    }

    /// Compiles `name` for `stage` with `defines` (name, value) to SPIR-V 1.4 for Vulkan 1.2.
    pub fn compile(&self, name: &str, stage: Stage, defines: &[(String, String)]) -> Result<Vec<u32>, ShaderError> {
        let text = self.expand(name)?;
        compile_glsl(name, &text, stage, defines)
    }
}

/// Compiles already-expanded GLSL text.
pub fn compile_glsl(
    name: &str,
    text: &str,
    stage: Stage,
    defines: &[(String, String)],
) -> Result<Vec<u32>, ShaderError> {
    let compiler = Compiler::acquire().ok_or(ShaderError::CompilerUnavailable)?;
    let source = ShaderSource::from(text.to_string());
    let options = CompilerOptions {
        source_language: SourceLanguage::GLSL,
        target: Target::Vulkan { version: VulkanVersion::Vulkan1_2, spirv_version: SpirvVersion::SPIRV1_4 },
        ..Default::default()
    };
    let defs: Vec<(&str, Option<&str>)> = defines.iter().map(|(k, v)| (k.as_str(), Some(v.as_str()))).collect();
    let gl_stage = match stage {
        Stage::RayGen => glslang::ShaderStage::RayGeneration,
        Stage::Miss => glslang::ShaderStage::Miss,
        Stage::ClosestHit => glslang::ShaderStage::ClosestHit,
        Stage::AnyHit => glslang::ShaderStage::AnyHit,
        Stage::Compute => glslang::ShaderStage::Compute,
        Stage::Vertex => glslang::ShaderStage::Vertex,
        Stage::Fragment => glslang::ShaderStage::Fragment,
    };
    let err = |e: glslang::error::GlslangError| ShaderError::Compile { file: name.into(), log: e.to_string() };
    let input = ShaderInput::new(&source, gl_stage, &options, Some(&defs[..]), None).map_err(err)?;
    let shader = compiler.create_shader(input).map_err(err)?;
    shader.compile().map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn includes_expand_once_with_line_directives() {
        let s = ShaderSources::default().expand("raygen.rgen.glsl").unwrap();
        assert!(s.contains("struct GpuFrameParams"));
        assert_eq!(s.matches("struct GpuFrameParams").count(), 1);
        assert!(s.contains("#line 1 \"common.glsl\""));
    }

    #[test]
    fn every_shader_file_is_embedded() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
        let mut stack = vec![root.clone()];
        while let Some(dir) = stack.pop() {
            for entry in std::fs::read_dir(dir).unwrap() {
                let path = entry.unwrap().path();
                if path.is_dir() {
                    stack.push(path);
                } else if path.extension().is_some_and(|e| e == "glsl") {
                    let rel = path.strip_prefix(&root).unwrap().to_string_lossy().replace('\\', "/");
                    assert!(EMBEDDED.iter().any(|(n, _)| *n == rel), "{rel} is not in EMBEDDED");
                }
            }
        }
    }

    /// Scene specialisation is real: every feature define, added alone to the integrator of a
    /// diffuse-only scene with triangle lights (the ray-query entry, which holds the closest-hit
    /// code too), adds SPIR-V (so a scene without it does not pay
    /// for it), and AOVs add code only when asked for.
    #[test]
    fn feature_defines_change_the_spirv() {
        let sources = ShaderSources::default();
        let d = |names: &[&str]| names.iter().map(|n| (n.to_string(), "1".to_string())).collect::<Vec<_>>();
        let minimal = d(&["FEATURE_EMISSIVE_TRIANGLES", "INTEGRATOR_MIS"]);
        let small = sources.compile("integrator.comp.glsl", Stage::Compute, &minimal).unwrap();
        for feature in [
            "FEATURE_MIRROR",
            "FEATURE_DIELECTRIC",
            "FEATURE_METAL_ROUGH",
            "FEATURE_VERTEX_NORMALS",
            "FEATURE_ENV_MAP",
            "FEATURE_ENVIRONMENT",
            "FEATURE_POINT_LIGHTS",
            "FEATURE_SPOT_LIGHTS",
            "FEATURE_DIRECTIONAL_LIGHTS",
            "FEATURE_TEXTURES",
            "FEATURE_ALPHA_MASK",
        ] {
            let mut with = minimal.clone();
            with.push((feature.to_string(), "1".to_string()));
            let size = sources.compile("integrator.comp.glsl", Stage::Compute, &with).unwrap().len();
            assert!(size > small.len(), "{feature}: {size} words, {} without it", small.len());
        }
        let mut with_aov = minimal.clone();
        with_aov.extend([("AOV_NEE".to_string(), "0".to_string()), ("AOV_COUNT".to_string(), "1".to_string())]);
        assert!(sources.compile("integrator.comp.glsl", Stage::Compute, &with_aov).unwrap().len() > small.len());
    }

    /// `--invocation-reorder`'s raygen compiles, and only it declares SPV_NV_shader_invocation_reorder's
    /// capability: no other variant asks a device for it.
    #[test]
    fn the_reordering_raygen_compiles_and_only_it_needs_the_capability() {
        const OP_CAPABILITY: u32 = 17;
        const SHADER_INVOCATION_REORDER_NV: u32 = 5383;
        let capabilities = |spirv: &[u32]| -> Vec<u32> {
            let mut out = Vec::new();
            let mut i = 5;
            while i < spirv.len() {
                let (count, op) = ((spirv[i] >> 16) as usize, spirv[i] & 0xFFFF);
                if op == OP_CAPABILITY {
                    out.push(spirv[i + 1]);
                }
                i += count.max(1);
            }
            out
        };
        let sources = ShaderSources::default();
        let mut defines: Vec<(String, String)> =
            ["FEATURE_EMISSIVE_TRIANGLES", "INTEGRATOR_MIS"].iter().map(|n| (n.to_string(), "1".to_string())).collect();
        let plain = sources.compile("raygen.rgen.glsl", Stage::RayGen, &defines).unwrap();
        assert!(!capabilities(&plain).contains(&SHADER_INVOCATION_REORDER_NV));
        defines.push(("SHADER_EXECUTION_REORDER".into(), "1".into()));
        let reordering = sources.compile("raygen.rgen.glsl", Stage::RayGen, &defines).unwrap();
        assert!(
            capabilities(&reordering).contains(&SHADER_INVOCATION_REORDER_NV),
            "capabilities {:?}",
            capabilities(&reordering)
        );
    }

    #[test]
    fn a_syntax_error_names_the_file() {
        let e = compile_glsl("broken.glsl", "#version 460\nvoid main() { nope }\n", Stage::Compute, &[]).unwrap_err();
        assert!(e.to_string().contains("broken.glsl"));
    }
}
