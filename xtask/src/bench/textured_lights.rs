//! What a scene's textured emitters cost at load (issue 25): building the light list
//! integrates every emissive triangle's texture over its footprint for its power, and that
//! must be bounded by the texels covered, not a fixed grid per triangle. Three scenes that did
//! not load in 20 s before: 2 000 triangles each mapping a 256² emissive texture (a tiled
//! panel), 20 000 triangles on a 1 × 1 texture repeated 1000 times (uv up to 1000), and a
//! masked emitter of 20 000 triangles, each with its own uvs (no two triangles share a mean).
use anyhow::Result;
use neelab::lights::LightList;
use neelab::scene::Scene;
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

fn png(dir: &Path, name: &str, w: u32, h: u32, texel: impl Fn(u32, u32) -> [u8; 4]) -> Result<()> {
    let img = image::RgbaImage::from_fn(w, h, |x, y| image::Rgba(texel(x, y)));
    img.save(dir.join(name))?;
    Ok(())
}

/// An `n` × `n` grid of quads over [0, n]², uv = position × `uv_per_unit` (+ a per-vertex
/// jitter, so no two triangles map the same uvs), with material `e` from `mtl`.
fn grid(dir: &Path, n: usize, uv_per_unit: f64, jitter: bool, mtl: &str) -> Result<std::path::PathBuf> {
    let mut obj = String::from("mtllib m.mtl\nusemtl e\n");
    for j in 0..=n {
        for i in 0..=n {
            let k = (j * (n + 1) + i) as f64;
            let d = if jitter { 0.01 * (k * 0.618).fract() } else { 0.0 };
            let _ = writeln!(obj, "v {i} {j} 0\nvt {} {}", (i as f64 + d) * uv_per_unit, (j as f64 + d) * uv_per_unit);
        }
    }
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i + 1;
            let _ = writeln!(obj, "f {a}/{a} {0}/{0} {1}/{1} {2}/{2}", a + 1, a + n + 2, a + n + 1);
        }
    }
    std::fs::write(dir.join("t.obj"), obj)?;
    std::fs::write(dir.join("m.mtl"), mtl)?;
    Ok(dir.join("t.obj"))
}

/// A 100 × 100 grid of quads (20 000 triangles) over the unit square as a glTF, an emitter
/// whose base-colour texture's alpha masks it (MASK, cutoff 0.5), uv jittered per vertex.
fn masked_gltf(dir: &Path) -> Result<std::path::PathBuf> {
    let (mut positions, mut uvs, mut indices) = (Vec::<f32>::new(), Vec::<f32>::new(), Vec::<u32>::new());
    for j in 0..=100u32 {
        for i in 0..=100u32 {
            let d = 0.001 * ((j * 101 + i) as f32 * 0.618).fract();
            positions.extend([i as f32 / 100.0, j as f32 / 100.0, 0.0]);
            uvs.extend([i as f32 / 100.0 + d, j as f32 / 100.0 + d]);
        }
    }
    for j in 0..100u32 {
        for i in 0..100u32 {
            let a = j * 101 + i;
            indices.extend([a, a + 1, a + 102, a, a + 102, a + 101]);
        }
    }
    let mut bin: Vec<u8> = positions.iter().flat_map(|f| f.to_le_bytes()).collect();
    let uv_at = bin.len();
    bin.extend(uvs.iter().flat_map(|f| f.to_le_bytes()));
    let index_at = bin.len();
    bin.extend(indices.iter().flat_map(|i| i.to_le_bytes()));
    std::fs::write(dir.join("m.bin"), &bin)?;
    let g = json!({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "images": [{"uri": "mask.png"}], "textures": [{"source": 0}],
        "materials": [{"alphaMode": "MASK", "alphaCutoff": 0.5, "emissiveFactor": [1, 1, 1],
                       "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 10201, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 10201, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5125, "count": indices.len(), "type": "SCALAR"}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": uv_at},
            {"buffer": 0, "byteOffset": uv_at, "byteLength": index_at - uv_at},
            {"buffer": 0, "byteOffset": index_at, "byteLength": bin.len() - index_at}
        ],
        "buffers": [{"uri": "m.bin", "byteLength": bin.len()}]
    });
    std::fs::write(dir.join("m.gltf"), g.to_string())?;
    Ok(dir.join("m.gltf"))
}

/// Writes one bench scene into a folder and returns its file.
type SceneMaker = Box<dyn Fn(&Path) -> Result<std::path::PathBuf>>;

/// Scene load and light-list build (where the power integration runs) of each scene, in
/// seconds.
pub fn measure(dir: &Path) -> Result<Value> {
    let mut rows = Vec::new();
    let cases: [(&str, SceneMaker); 3] = [
        (
            "2 000 triangles each mapping a 256² emissive texture",
            Box::new(|d: &Path| {
                png(d, "e.png", 256, 256, |x, y| [(x % 251) as u8, (y * 3 % 256) as u8, 77, 255])?;
                // 1000 quads of a 40 × 25 panel, each mapping the whole texture.
                let mut obj = String::from("mtllib m.mtl\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl e\n");
                for q in 0..1000 {
                    let (x, y) = ((q % 40) as f32, (q / 40) as f32);
                    let _ = writeln!(
                        obj,
                        "v {x} {y} 0\nv {} {y} 0\nv {} {} 0\nv {x} {} 0",
                        x + 1.0,
                        x + 1.0,
                        y + 1.0,
                        y + 1.0
                    );
                    let b = 4 * q + 1;
                    let _ = writeln!(obj, "f {b}/1 {}/2 {}/3 {}/4", b + 1, b + 2, b + 3);
                }
                std::fs::write(d.join("t.obj"), obj)?;
                std::fs::write(d.join("m.mtl"), "newmtl e\nKd 0 0 0\nKe 1 1 1\nmap_Ke e.png\n")?;
                Ok(d.join("t.obj"))
            }),
        ),
        (
            "20 000 triangles on a 1×1 texture repeated 1000×",
            Box::new(|d: &Path| {
                png(d, "one.png", 1, 1, |_, _| [250, 40, 40, 255])?;
                grid(d, 100, 10.0, true, "newmtl e\nKd 0 0 0\nKe 1 1 1\nmap_Ke one.png\n")
            }),
        ),
        (
            "a masked emitter of 20 000 triangles (256² mask)",
            Box::new(|d: &Path| {
                png(d, "mask.png", 256, 256, |x, y| [255, 255, 255, if (x / 8 + y / 8) % 2 == 0 { 255 } else { 0 }])?;
                masked_gltf(d)
            }),
        ),
    ];
    for (k, (name, write)) in cases.iter().enumerate() {
        let sub = dir.join(format!("textured-lights-{k}"));
        std::fs::create_dir_all(&sub)?;
        let path = write(&sub)?;
        let start = Instant::now();
        let scene = Scene::load(&path)?;
        let load = start.elapsed().as_secs_f64();
        let start = Instant::now();
        let lights = LightList::build(&scene);
        let build = start.elapsed().as_secs_f64();
        eprintln!("  {name}: load {load:.3} s, light list (power integration) {build:.3} s");
        rows.push(json!({
            "scene": name,
            "emissive_triangles": scene.emissive_triangle_count(),
            "lights": lights.lights.len(),
            "load_seconds": load,
            "light_list_seconds": build,
        }));
    }
    Ok(Value::Array(rows))
}

/// The report's table.
pub fn markdown(rows: &Value, md: &mut String) {
    let _ = writeln!(
        md,
        "\nTextured emitters at load (their power is integrated over each triangle's texture footprint, at most 32² lookups a triangle on the mip level that fits it):\n\n| scene | emissive triangles | load | light list |\n|---|---:|---:|---:|"
    );
    for r in rows.as_array().into_iter().flatten() {
        let _ = writeln!(
            md,
            "| {} | {} | {:.3} s | {:.3} s |",
            r["scene"].as_str().unwrap_or(""),
            r["emissive_triangles"],
            r["load_seconds"].as_f64().unwrap_or(0.0),
            r["light_list_seconds"].as_f64().unwrap_or(0.0)
        );
    }
}

#[cfg(test)]
mod tests {
    /// The three scenes are what they claim (the times are the bench's to report).
    #[test]
    fn the_scenes_hold_their_emitters() {
        let dir = tempfile::tempdir().unwrap();
        let rows = super::measure(dir.path()).unwrap();
        let counts: Vec<u64> =
            rows.as_array().unwrap().iter().map(|r| r["emissive_triangles"].as_u64().unwrap()).collect();
        assert_eq!(counts, [2000, 20000, 20000]);
    }
}
