//! Helpers shared by the integration tests: scene files in temp folders, a device with
//! validation, renders that assert no validation message and no non-finite sample.
#![allow(dead_code)]

use neelab::output::Image;
use neelab::render::{RenderSettings, RenderTotals, Renderer};
use neelab::scene::{ObjWriter, Scene};
use neelab::shaders::ShaderSources;
use neelab::vk::{Device, DeviceOptions};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A device with validation on (tests always validate).
pub fn device() -> Arc<Device> {
    let mut options = DeviceOptions::from_env(None);
    options.validation = true;
    Device::new(&options).expect("a ray-tracing device (lavapipe) is needed for this test")
}

/// Renders to completion; fails on any validation message or non-finite sample.
pub fn render(scene: &Scene, settings: RenderSettings) -> (Image, RenderTotals) {
    let r = render_with_variance(scene, settings);
    (r.mean, r.totals)
}

/// A finished render: per-pixel means and sample variances.
pub struct Rendered {
    pub mean: Image,
    pub variance: Image,
    pub totals: RenderTotals,
}

impl Rendered {
    pub fn estimate(&self) -> neelab::stats::Estimate<'_> {
        neelab::stats::Estimate { mean: &self.mean, variance: &self.variance, spp: self.totals.spp }
    }
}

pub fn render_with_variance(scene: &Scene, settings: RenderSettings) -> Rendered {
    let device = device();
    let mut renderer = Renderer::new(&device, scene, settings, ShaderSources::default()).unwrap();
    while !renderer.is_complete() {
        renderer.render_pass().unwrap();
    }
    let (mean, variance) = renderer.image_with_variance().unwrap();
    let totals = renderer.totals();
    assert_eq!(device.validation_error_count(), 0, "validation: {:?}", device.validation().map(|v| v.messages()));
    assert_eq!(totals.nonfinite_samples, 0, "non-finite samples");
    Rendered { mean, variance, totals }
}

/// z of the whole image against per-pixel expectations, on the green channel (the test scenes
/// are grey; channels of one path are correlated, so they are not summed): Σ(pixel − expected)
/// over pixels divided by its standard error from the per-pixel sample variances.
pub fn image_z(r: &Rendered, expected: &[[f64; 3]]) -> f64 {
    let (mut diff, mut var) = (0.0f64, 0.0f64);
    for ((m, v), e) in r.mean.pixels.iter().zip(&r.variance.pixels).zip(expected) {
        diff += m[1] as f64 - e[1];
        var += v[1] as f64 / r.totals.spp as f64;
    }
    if var > 0.0 {
        diff / var.sqrt()
    } else if diff.abs() < 1e-6 * expected.len() as f64 {
        0.0 // a noise-free estimator (e.g. BSDF sampling in a white furnace) that is exact
    } else {
        f64::INFINITY
    }
}

/// Copies `shaders/` (with `lib/`) into `dst`, for tests that edit shaders.
pub fn copy_shader_folder(dst: &Path) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    for entry in ["", "lib"] {
        std::fs::create_dir_all(dst.join(entry)).unwrap();
        for f in std::fs::read_dir(src.join(entry)).unwrap() {
            let f = f.unwrap().path();
            if f.is_file() {
                std::fs::copy(&f, dst.join(entry).join(f.file_name().unwrap())).unwrap();
            }
        }
    }
}

/// Copies `shaders/` into `dir` with one planted bug: `from` replaced by `to` in `file` (a path
/// inside the shader folder). Panics if `from` is not there, so a plant that no longer applies
/// cannot pass unnoticed.
pub fn plant_in_shader_copy(dir: &Path, file: &str, from: &str, to: &str) {
    copy_shader_folder(dir);
    let path = dir.join(file);
    let text = std::fs::read_to_string(&path).unwrap();
    let planted = text.replace(from, to);
    assert_ne!(text, planted, "the plant must change {file}");
    std::fs::write(&path, planted).unwrap();
}

/// A scene of the golden suite in `assets/scenes/<name>/<name>.toml`.
pub fn suite_scene(name: &str) -> Scene {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("assets/scenes/{name}/{name}.toml"));
    Scene::load(&path).unwrap()
}

/// A closed cube [−1, 1]³ facing inwards, every face Lambert `albedo` emitting `emission`,
/// viewed from its centre. Returns the TOML path.
pub fn closed_box_scene(dir: &Path, albedo: f32, emission: f32) -> PathBuf {
    let mut obj = ObjWriter::default();
    obj.object("box", "wall");
    obj.cube(1.0, true);
    write(dir, "box.obj", &obj.finish("", "box.mtl"));
    write(
        dir,
        "box.mtl",
        &format!("newmtl wall\nKd {albedo} {albedo} {albedo}\nKe {emission} {emission} {emission}\n"),
    );
    write(
        dir,
        "box.toml",
        "[camera]\nfrom = [0.1, 0.2, 0.3]\nto = [0.1, 0.2, -1.0]\nvfov = 90\n\n[[mesh]]\npath = \"box.obj\"\n",
    )
}

/// Mean and standard error of the mean of one channel over all pixels (pixels are i.i.d.
/// when every pixel has the same expectation).
pub fn mean_and_standard_error(image: &Image, channel: usize) -> (f64, f64) {
    let n = image.pixels.len() as f64;
    let mean = image.pixels.iter().map(|p| p[channel] as f64).sum::<f64>() / n;
    let var = image.pixels.iter().map(|p| (p[channel] as f64 - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// Mean of one channel over all pixels and its standard error from the per-pixel sample
/// variances (correct for an image with structure, unlike the spread of pixel values).
pub fn image_mean_and_error(r: &Rendered, channel: usize) -> (f64, f64) {
    let n = r.mean.pixels.len() as f64;
    let mean = r.mean.pixels.iter().map(|p| p[channel] as f64).sum::<f64>() / n;
    let var: f64 = r.variance.pixels.iter().map(|v| v[channel] as f64 / r.totals.spp as f64).sum::<f64>() / (n * n);
    (mean, var.sqrt())
}

/// A GLB file holding glTF `json` and `bin` as its BIN chunk, both padded to 4 bytes.
pub fn glb(json: &serde_json::Value, bin: &[u8]) -> Vec<u8> {
    let mut j = json.to_string().into_bytes();
    j.resize(j.len().next_multiple_of(4), b' ');
    let mut b = bin.to_vec();
    b.resize(b.len().next_multiple_of(4), 0);
    let mut out = b"glTF".to_vec();
    out.extend(2u32.to_le_bytes());
    out.extend(((12 + 8 + j.len() + 8 + b.len()) as u32).to_le_bytes());
    out.extend((j.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(j);
    out.extend((b.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(b);
    out
}

/// Writes an RGBA PNG of `w` × `h` texels (rows top to bottom).
pub fn write_png(dir: &Path, name: &str, w: u32, h: u32, texels: &[[u8; 4]]) {
    let img = image::RgbaImage::from_raw(w, h, texels.iter().flatten().copied().collect()).unwrap();
    img.save(dir.join(name)).unwrap();
}

/// The quad [−1, 1]² at z = 0 facing +z, its uv (0, 0) at the top-left corner (−1, 1) and
/// (1, 1) at the bottom-right, as a glTF with `material` (JSON), `textures`, `images` and
/// `samplers`; `tangent` adds a TANGENT attribute. Seen by the TOML's camera from z = 2 with
/// vfov 2·atan(½), the quad fills the image exactly: pixel (x, y) of an N² image sees
/// uv ((x + ½)/N, (y + ½)/N) at its centre. Returns the TOML path.
pub fn quad_scene(
    dir: &Path,
    material: serde_json::Value,
    extra: serde_json::Value,
    tangent: Option<[f32; 4]>,
    toml_extra: &str,
) -> PathBuf {
    let positions: [[f32; 3]; 4] = [[-1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [1.0, -1.0, 0.0], [-1.0, -1.0, 0.0]];
    let uvs: [[f32; 2]; 4] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    let normals = [[0.0f32, 0.0, 1.0]; 4];
    let indices: [u16; 6] = [0, 3, 2, 0, 2, 1];
    let mut bin: Vec<u8> = Vec::new();
    bin.extend(positions.iter().flatten().flat_map(|f| f.to_le_bytes()));
    bin.extend(uvs.iter().flatten().flat_map(|f| f.to_le_bytes()));
    bin.extend(normals.iter().flatten().flat_map(|f| f.to_le_bytes()));
    let tangent_offset = bin.len();
    if let Some(t) = tangent {
        for _ in 0..4 {
            bin.extend(t.iter().flat_map(|f| f.to_le_bytes()));
        }
    }
    let index_offset = bin.len();
    bin.extend(indices.iter().flat_map(|i| i.to_le_bytes()));
    std::fs::write(dir.join("quad.bin"), &bin).unwrap();
    let mut attributes = json!({"POSITION": 0, "TEXCOORD_0": 1, "NORMAL": 2});
    let mut accessors = vec![
        json!({"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1, -1, 0], "max": [1, 1, 0]}),
        json!({"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"}),
        json!({"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC3"}),
    ];
    let mut views = vec![
        json!({"buffer": 0, "byteOffset": 0, "byteLength": 48}),
        json!({"buffer": 0, "byteOffset": 48, "byteLength": 32}),
        json!({"buffer": 0, "byteOffset": 80, "byteLength": 48}),
    ];
    if tangent.is_some() {
        attributes["TANGENT"] = json!(3);
        accessors.push(json!({"bufferView": 3, "componentType": 5126, "count": 4, "type": "VEC4"}));
        views.push(json!({"buffer": 0, "byteOffset": tangent_offset, "byteLength": 64}));
    }
    let index_accessor = accessors.len();
    accessors.push(json!({"bufferView": views.len(), "componentType": 5123, "count": 6, "type": "SCALAR"}));
    views.push(json!({"buffer": 0, "byteOffset": index_offset, "byteLength": 12}));
    let mut gltf = json!({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "extensionsUsed": ["KHR_texture_transform"],
        "materials": [material],
        "meshes": [{"primitives": [{"attributes": attributes, "indices": index_accessor, "material": 0}]}],
        "accessors": accessors, "bufferViews": views,
        "buffers": [{"byteLength": bin.len(), "uri": "quad.bin"}]
    });
    for (k, v) in extra.as_object().unwrap() {
        gltf[k] = v.clone();
    }
    write(dir, "quad.gltf", &gltf.to_string());
    write(
        dir,
        "quad.toml",
        &format!(
            "[camera]\nfrom = [0, 0, 2]\nto = [0, 0, 0]\nup = [0, 1, 0]\nvfov = {}\n[[mesh]]\npath = \"quad.gltf\"\n{toml_extra}",
            2.0 * 0.5f64.atan().to_degrees()
        ),
    )
}

// --- `neelab` as a process under limits (the hostile-input tests) ---

/// The address space `neelab info` may use (KiB): far below any of the allocations the
/// hostile files used to ask for (51 GB, several GB), far above what a refusal needs.
pub const MEMORY_LIMIT_KIB: u64 = 2 << 20;
pub const TIME_LIMIT: Duration = Duration::from_secs(20);

pub struct Outcome {
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
}

/// Runs `neelab <args>` in `dir` under the memory and time limits.
pub fn run_limited(dir: &Path, args: &[&str]) -> Outcome {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {MEMORY_LIMIT_KIB}; exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_neelab"))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn neelab");
    let start = Instant::now();
    loop {
        if let Some(_status) = child.try_wait().expect("wait") {
            break;
        }
        if start.elapsed() > TIME_LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            panic!("neelab {args:?} ran past {TIME_LIMIT:?} (a hang)");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().expect("output");
    Outcome {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Whether an external tool a test drives is here (`probe` ran and succeeded). Where it is
/// not, the test skips with a line saying so — unless NEELAB_REQUIRE_EXTERNAL_TOOLS=1 (set by
/// `.ci/run`, which installs them all), where a missing tool fails the test instead.
pub fn external_tool(name: &str, probe: &mut Command) -> bool {
    let out = probe.stdout(Stdio::null()).stderr(Stdio::piped()).output();
    if out.as_ref().is_ok_and(|o| o.status.success()) {
        return true;
    }
    let required = std::env::var("NEELAB_REQUIRE_EXTERNAL_TOOLS").is_ok_and(|v| v == "1");
    assert!(!required, "NEELAB_REQUIRE_EXTERNAL_TOOLS=1 but {name} is not usable here: {out:?}");
    eprintln!("skipped: {name} is not usable here ({out:?})");
    false
}

/// The largest relative difference a mean of `n` non-negative f32 terms may show between two
/// summation orders (a render of all samples against a merge of its ranges): each order's sum
/// is within γ_n = nε/(1−nε) of the exact sum (Higham, Accuracy and Stability, 3.1), and a
/// division and the merge's f64 weighting add one rounding each.
pub fn mean_tolerance(n: f64) -> f64 {
    let e = f32::EPSILON as f64 / 2.0;
    2.0 * (n * e / (1.0 - n * e)) + 4.0 * e
}

/// Asserts the EXR at `merged` holds `channels` of the EXR at `whole` (an `spp`-sample render)
/// to float rounding: means to `mean_tolerance`, the variance to 8× that relative to
/// mean² + variance (Welford's rounding follows the running mean's).
pub fn assert_exr_matches(whole: &Path, merged: &Path, channels: &[&str], spp: u32) {
    let (_, _, w) = neelab::output::read_exr_channels(whole).unwrap();
    let (_, _, m) = neelab::output::read_exr_channels(merged).unwrap();
    let get = |list: &[(String, Vec<f32>)], name: &str, file: &Path| {
        list.iter()
            .find(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("no channel {name} in {}", file.display()))
            .1
            .clone()
    };
    let tol = mean_tolerance(spp as f64);
    for name in channels {
        let (a, b) = (get(&w, name, whole), get(&m, name, merged));
        let (layer, suffix) = name.rsplit_once('.').unwrap_or(("", name));
        let mean = (layer == "variance").then(|| get(&w, suffix, whole));
        assert_eq!(a.len(), b.len(), "{name}: sizes");
        for (p, (&x, &y)) in a.iter().zip(&b).enumerate() {
            let allowed = match &mean {
                Some(m) => 8.0 * tol * ((m[p] as f64).powi(2) + x as f64),
                None => tol * (x.abs().max(y.abs()) as f64),
            };
            assert!(
                ((x - y) as f64).abs() <= allowed + f32::MIN_POSITIVE as f64,
                "{name} pixel {p}: {y} in {}, {x} in {} (allowed {allowed:.3e})",
                merged.display(),
                whole.display()
            );
        }
    }
}
