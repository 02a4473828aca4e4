//! Hostile input, second round (issue 25): textures and materials. A generated corpus of
//! images and material fields at and past every limit goes through `neelab info` as a
//! separate process under the first round's memory and time limits (`common::run_limited`):
//! each past a limit must be refused with exit 1 and a message naming the file and the field
//! — no panic, and no caught dependency panic either — and its neighbour just inside the
//! limit must load, so the corpus fails a loader that refuses everything as surely as one that
//! refuses nothing. The valid neighbours render without a non-finite sample. Light power
//! integration of textured emitters (thousands of triangles tiling a texture, a 1×1 texture
//! repeated 1000 times, a masked emitter) loads within the time limit; one image is decoded
//! once whatever its samplers and the spellings of its path.
mod common;

use common::{run_limited, write_png};
use serde_json::{json, Value};
use std::path::Path;

/// A PNG's bytes, with its chunks.
fn png_rgba(w: u32, h: u32, texel: [u8; 4]) -> Vec<u8> {
    let mut bytes = Vec::new();
    use image::ImageEncoder as _;
    let data: Vec<u8> = (0..w * h).flat_map(|_| texel).collect();
    image::codecs::png::PngEncoder::new(&mut bytes).write_image(&data, w, h, image::ExtendedColorType::Rgba8).unwrap();
    bytes
}

fn crc32(data: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &b in data {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0xedb8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

fn chunk(kind: &[u8; 4], data: &[u8]) -> Vec<u8> {
    let mut c = (data.len() as u32).to_be_bytes().to_vec();
    let mut body = kind.to_vec();
    body.extend(data);
    c.extend(&body);
    c.extend(crc32(&body).to_be_bytes());
    c
}

/// An indexed (palette) PNG of 2×2 texels, `depth`-bit, with the given PLTE and tRNS payloads.
fn png_indexed(depth: u8, plte: &[u8], trns: Option<&[u8]>) -> Vec<u8> {
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend(2u32.to_be_bytes());
    ihdr.extend(2u32.to_be_bytes());
    ihdr.extend([depth, 3, 0, 0, 0]);
    out.extend(chunk(b"IHDR", &ihdr));
    out.extend(chunk(b"PLTE", plte));
    if let Some(t) = trns {
        out.extend(chunk(b"tRNS", t));
    }
    // Two rows of filter byte 0 and index 0, zlib-stored (uncompressed deflate block).
    let row_bytes = (2 * depth as usize).div_ceil(8);
    let raw: Vec<u8> = (0..2).flat_map(|_| std::iter::once(0u8).chain(std::iter::repeat_n(0, row_bytes))).collect();
    let mut z = vec![0x78, 0x01, 0x01];
    z.extend((raw.len() as u16).to_le_bytes());
    z.extend((!(raw.len() as u16)).to_le_bytes());
    z.extend(&raw);
    let (mut a, mut b) = (1u32, 0u32);
    for &x in &raw {
        a = (a + x as u32) % 65521;
        b = (b + a) % 65521;
    }
    z.extend(((b << 16) | a).to_be_bytes());
    out.extend(chunk(b"IDAT", &z));
    out.extend(chunk(b"IEND", &[]));
    out
}

/// A unit quad (two triangles, uv (0, 0)…(1, 1)) as a glTF whose material is `material` and
/// whose `images`, `textures` and `samplers` are given; the image files are written beside it.
fn quad_gltf(dir: &Path, material: Value, extra: Value) {
    common::quad_scene(dir, material, extra, None, "");
}

/// One hostile or limit case: what to write, what to load, and the outcome.
struct Case {
    name: String,
    entry: &'static str,
    /// Refused with a message containing these (the file named first), or loads (`None`).
    refused: Option<(String, Vec<String>)>,
    /// A loading case renders without a non-finite sample.
    render: bool,
    /// Lines `info` must print when it loads.
    prints: Vec<String>,
}

fn refuse(name: &str, file: &str, expect: &[&str]) -> Case {
    Case {
        name: name.into(),
        entry: "quad.toml",
        refused: Some((file.into(), expect.iter().map(|s| s.to_string()).collect())),
        render: false,
        prints: Vec::new(),
    }
}

fn load(name: &str, render: bool) -> Case {
    Case { name: name.into(), entry: "quad.toml", refused: None, render, prints: Vec::new() }
}

/// Writes case `k` into `dir` and returns how to judge it.
type Writer = Box<dyn Fn(&Path) -> Case>;

fn emissive_texture(index: Value) -> Value {
    json!({"emissiveFactor": [1, 1, 1], "emissiveTexture": index, "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1]}})
}

fn one_image(uri: &str) -> Value {
    json!({"images": [{"uri": uri}], "textures": [{"source": 0}]})
}

fn corpus() -> Vec<Writer> {
    let mut cases: Vec<Writer> = Vec::new();
    // --- PNGs the png crate panicked on, through glTF and OBJ ---
    let bad_pngs: Vec<(&str, Vec<u8>, &str)> = vec![
        ("PLTE of 700 bytes", png_indexed(8, &[7; 700], None), "PLTE chunk of 700 bytes"),
        ("PLTE of 700 bytes with tRNS", png_indexed(8, &[7; 700], Some(&[1, 2])), "PLTE chunk of 700 bytes"),
        ("PLTE of 50 bytes at 4-bit depth", png_indexed(4, &[7; 50], None), "PLTE chunk of 50 bytes"),
        ("20 palette entries at 4-bit depth", png_indexed(4, &[7; 60], None), "20 palette entries for a 4-bit"),
        ("tRNS longer than the palette", png_indexed(8, &[7; 6], Some(&[1, 2, 3])), "tRNS chunk of 3 bytes"),
    ];
    for (what, bytes, expect) in bad_pngs {
        let b = bytes.clone();
        cases.push(Box::new(move |d: &Path| {
            std::fs::write(d.join("bad.png"), &b).unwrap();
            quad_gltf(d, emissive_texture(json!({"index": 0})), one_image("bad.png"));
            refuse(&format!("glTF: {what}"), "bad.png", &[expect, "emissiveTexture"])
        }));
        let b = bytes.clone();
        cases.push(Box::new(move |d: &Path| {
            std::fs::write(d.join("bad.png"), &b).unwrap();
            std::fs::write(
                d.join("t.obj"),
                "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl a\nf 1/1 2/2 3/3\n",
            )
            .unwrap();
            std::fs::write(d.join("m.mtl"), "newmtl a\nKd 1 1 1\nmap_Kd bad.png\n").unwrap();
            Case { entry: "t.obj", ..refuse(&format!("OBJ map_Kd: {what}"), "bad.png", &[expect, "material 'a'"]) }
        }));
    }
    // The same palette PNG, well formed: loads.
    cases.push(Box::new(|d: &Path| {
        std::fs::write(d.join("ok.png"), png_indexed(4, &[200; 48], Some(&[255; 16]))).unwrap();
        quad_gltf(d, emissive_texture(json!({"index": 0})), one_image("ok.png"));
        load("glTF: a well-formed 4-bit palette PNG with tRNS", true)
    }));
    // --- glTF image sources the gltf crate unwrapped ---
    for (what, image, expect) in [
        ("bufferView image without mimeType", json!({"bufferView": 0}), "needs a mimeType"),
        ("image with neither uri nor bufferView", json!({"name": "nothing"}), "has neither a uri nor a bufferView"),
        (
            "image with uri and bufferView",
            json!({"uri": "t.png", "bufferView": 0, "mimeType": "image/png"}),
            "has both",
        ),
        ("bufferView image of mimeType image/gif", json!({"bufferView": 0, "mimeType": "image/gif"}), "image/gif"),
        ("bufferView image past the views", json!({"bufferView": 9, "mimeType": "image/png"}), "images[0].bufferView"),
    ] {
        cases.push(Box::new(move |d: &Path| {
            quad_gltf(
                d,
                emissive_texture(json!({"index": 0})),
                json!({"images": [image], "textures": [{"source": 0}]}),
            );
            refuse(&format!("glTF: {what}"), "quad.gltf", &[expect])
        }));
    }
    // --- indices beyond u32 (gltf-json truncates them to their low 32 bits) ---
    for (what, extra, material, path) in [
        (
            "texture source 2^32",
            json!({"images": [{"uri": "t.png"}], "textures": [{"source": 4294967296u64}]}),
            json!({"index": 0}),
            "textures[0].source",
        ),
        (
            "sampler 2^32",
            json!({"images": [{"uri": "t.png"}], "samplers": [{}], "textures": [{"source": 0, "sampler": 4294967296u64}]}),
            json!({"index": 0}),
            "textures[0].sampler",
        ),
        (
            "textureInfo index 2^32 + 1",
            one_image("t.png"),
            json!({"index": 4294967297u64}),
            "materials[0].emissiveTexture.index",
        ),
    ] {
        cases.push(Box::new(move |d: &Path| {
            std::fs::write(d.join("t.png"), png_rgba(2, 2, [9, 9, 9, 255])).unwrap();
            quad_gltf(d, emissive_texture(material.clone()), extra.clone());
            refuse(&format!("glTF: {what}"), "quad.gltf", &[path, "does not fit 32 bits"])
        }));
    }
    // --- numbers at and past their limits (each past one has a neighbour inside it) ---
    let transform = |field: &str, v: Value| {
        let mut t = json!({"offset": [0, 0], "rotation": 0, "scale": [1, 1]});
        t[field] = v;
        json!({"index": 0, "extensions": {"KHR_texture_transform": t}})
    };
    for (what, info, past) in [
        ("KHR_texture_transform scale 1e39", transform("scale", json!([1e39, 1])), Some("scale u is not finite")),
        ("KHR_texture_transform scale 3e6", transform("scale", json!([1, 3e6])), Some("scale v is 3e6, beyond")),
        ("KHR_texture_transform scale 1e6", transform("scale", json!([1, 1e6])), None),
        ("KHR_texture_transform offset -1e39", transform("offset", json!([-1e39, 0])), Some("offset u is not finite")),
        ("KHR_texture_transform offset 1e6", transform("offset", json!([1e6, -1e6])), None),
        ("KHR_texture_transform rotation 1e39", transform("rotation", json!(1e39)), Some("rotation is not finite")),
        ("KHR_texture_transform rotation 2e6", transform("rotation", json!(2e6)), Some("rotation is 2e6")),
        ("KHR_texture_transform rotation 1e6", transform("rotation", json!(1e6)), None),
    ] {
        cases.push(Box::new(move |d: &Path| {
            std::fs::write(d.join("t.png"), png_rgba(4, 4, [200, 100, 50, 255])).unwrap();
            quad_gltf(d, emissive_texture(info.clone()), one_image("t.png"));
            match past {
                Some(e) => {
                    refuse(&format!("glTF: {what}"), "quad.gltf", &["emissiveTexture's KHR_texture_transform", e])
                }
                None => load(&format!("glTF: {what}"), true),
            }
        }));
    }
    for (what, scale, past) in [
        ("normalTexture.scale 1e39", json!(1e39), Some("normalTexture.scale is not finite")),
        ("normalTexture.scale -2e6", json!(-2e6), Some("normalTexture.scale is -2e6, beyond")),
        ("normalTexture.scale -1e6", json!(-1e6), None),
    ] {
        cases.push(Box::new(move |d: &Path| {
            std::fs::write(d.join("n.png"), png_rgba(4, 4, [128, 128, 255, 255])).unwrap();
            let material = json!({"normalTexture": {"index": 0, "scale": scale}, "emissiveFactor": [1, 1, 1]});
            common::quad_scene(d, material, one_image("n.png"), Some([1.0, 0.0, 0.0, 1.0]), "");
            match past {
                Some(e) => refuse(&format!("glTF: {what}"), "quad.gltf", &[e]),
                None => load(&format!("glTF: {what}"), true),
            }
        }));
    }
    for (what, colour, distance, past) in [
        ("attenuationDistance 1e-45", 0.5, 1e-45, true),
        ("attenuationDistance 1e-38, attenuationColor 0", 0.0, 1e-38, true),
        ("attenuationDistance 1e-20, attenuationColor 0.5", 0.5, 1e-20, false),
    ] {
        cases.push(Box::new(move |d: &Path| {
            let material = json!({
                "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0},
                "extensions": {
                    "KHR_materials_transmission": {"transmissionFactor": 1},
                    "KHR_materials_volume": {"attenuationColor": [colour, colour, colour], "attenuationDistance": distance}
                }
            });
            let extra = json!({"extensionsUsed": ["KHR_materials_transmission", "KHR_materials_volume", "KHR_texture_transform"]});
            quad_gltf(d, material, extra);
            if past {
                refuse(&format!("glTF: {what}"), "quad.gltf", &["KHR_materials_volume absorption", "exceeds 1e30"])
            } else {
                load(&format!("glTF: {what}"), true)
            }
        }));
    }
    for (what, option, past) in [
        ("MTL map_Ke -o 3e38", "-o 3e38 0", Some("map_Ke -o u is 3e38, beyond")),
        ("MTL map_Ke -s -3e38", "-s -3e38 1", Some("map_Ke -s u is -3e38, beyond")),
        ("MTL map_Ke -s 1e6", "-s 1e6 1e6", None),
        ("MTL map_Ke -bm 2e6", "-bm 2e6", Some("map_Ke -bm is 2e6, beyond")),
    ] {
        cases.push(Box::new(move |d: &Path| {
            std::fs::write(d.join("t.png"), png_rgba(4, 4, [90, 90, 90, 255])).unwrap();
            std::fs::write(
                d.join("t.obj"),
                "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl a\nf 1/1 2/2 3/3\n",
            )
            .unwrap();
            std::fs::write(d.join("m.mtl"), format!("newmtl a\nKd 0.5 0.5 0.5\nKe 1 1 1\nmap_Ke {option} t.png\n"))
                .unwrap();
            std::fs::write(
                d.join("s.toml"),
                "[camera]\nfrom = [0.3, 0.3, 2]\nto = [0.3, 0.3, 0]\nvfov = 30\n[[mesh]]\npath = \"t.obj\"\n",
            )
            .unwrap();
            match past {
                Some(e) => Case { entry: "s.toml", ..refuse(what, "m.mtl", &[e]) },
                None => Case { entry: "s.toml", ..load(what, true) },
            }
        }));
    }
    for (what, v, past) in [("OBJ vt 5e9", "5e9", true), ("OBJ vt -4e9", "-4e9", false)] {
        cases.push(Box::new(move |d: &Path| {
            std::fs::write(
                d.join("t.obj"),
                format!("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt {v} 0\nvt 0 1\nusemtl a\nf 1/1 2/2 3/3\n"),
            )
            .unwrap();
            std::fs::write(d.join("m.mtl"), "newmtl a\nKd 0.5 0.5 0.5\n").unwrap();
            if past {
                Case { entry: "t.obj", ..refuse(what, "t.obj", &["texture coordinate 5e9 is beyond"]) }
            } else {
                Case { entry: "t.obj", ..load(what, false) }
            }
        }));
    }
    // --- one decode per image ---
    cases.push(Box::new(|d: &Path| {
        // Twelve spellings of one file (sub/../t.png, ./t.png, symlinks) in twelve materials.
        std::fs::create_dir_all(d.join("sub")).unwrap();
        std::fs::write(d.join("t.png"), png_rgba(64, 64, [10, 20, 30, 255])).unwrap();
        let mut spellings = vec!["t.png".to_string(), "./t.png".into(), "sub/../t.png".into(), "sub/./../t.png".into()];
        for k in 0..8 {
            let link = format!("link{k}.png");
            std::os::unix::fs::symlink(d.join("t.png"), d.join(&link)).unwrap();
            spellings.push(link);
        }
        let mut obj = String::from("mtllib m.mtl\n");
        let mut mtl = String::new();
        for (k, s) in spellings.iter().enumerate() {
            let (x, v) = (k as f32, 3 * k + 1);
            obj.push_str(&format!("v {x} 0 0\nv {} 0 0\nv {x} 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n", x + 1.0));
            obj.push_str(&format!("usemtl m{k}\nf {v}/{v} {0}/{0} {1}/{1}\n", v + 1, v + 2));
            mtl.push_str(&format!("newmtl m{k}\nKd 1 1 1\nmap_Kd {s}\n"));
        }
        std::fs::write(d.join("t.obj"), obj).unwrap();
        std::fs::write(d.join("m.mtl"), mtl).unwrap();
        // Eleven texture slots (Rust's paths compare `./t.png` equal to `t.png`), one image.
        Case {
            entry: "t.obj",
            prints: vec!["textures: 11 (1 images,".into()],
            ..load("one file under twelve spellings", false)
        }
    }));
    cases.push(Box::new(|d: &Path| {
        // One glTF image read through 18 samplers by 18 materials.
        std::fs::write(d.join("t.png"), png_rgba(64, 64, [10, 20, 30, 255])).unwrap();
        let wraps = [33071, 33648, 10497];
        let samplers: Vec<Value> = (0..18)
            .map(|k| json!({"wrapS": wraps[k % 3], "wrapT": wraps[(k / 3) % 3], "magFilter": if k % 2 == 0 { 9728 } else { 9729 }}))
            .collect();
        let textures: Vec<Value> = (0..18).map(|k| json!({"source": 0, "sampler": k})).collect();
        quad_gltf(d, emissive_texture(json!({"index": 17})), json!({"images": [{"uri": "t.png"}], "samplers": samplers, "textures": textures}));
        // The quad's one material uses texture 17; give the others a material each too.
        let path = d.join("quad.gltf");
        let mut g: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let materials: Vec<Value> = (0..18).map(|k| emissive_texture(json!({"index": k}))).collect();
        g["materials"] = Value::Array(materials);
        let prim = g["meshes"][0]["primitives"][0].clone();
        g["meshes"][0]["primitives"] =
            Value::Array((0..18).map(|k| { let mut p = prim.clone(); p["material"] = json!(k); p }).collect());
        std::fs::write(&path, g.to_string()).unwrap();
        Case { prints: vec!["textures: 18 (1 images,".into()], ..load("one image through 18 samplers", false) }
    }));
    // --- light power of textured emitters: bounded by the texels covered ---
    cases.push(Box::new(|d: &Path| {
        // 2000 triangles (a 10 × 100 panel of quads... as 1000 quads), each mapping a 256² texture.
        write_png(
            d,
            "e.png",
            256,
            256,
            &(0..256 * 256).map(|i| [(i % 251) as u8, (i % 13) as u8 * 19, 77, 255]).collect::<Vec<_>>(),
        );
        let mut obj = String::from("mtllib m.mtl\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl e\n");
        for q in 0..1000 {
            let (x, y) = ((q % 40) as f32, (q / 40) as f32);
            obj.push_str(&format!(
                "v {x} {y} 0\nv {} {y} 0\nv {} {} 0\nv {x} {} 0\n",
                x + 1.0,
                x + 1.0,
                y + 1.0,
                y + 1.0
            ));
            let b = 4 * q + 1;
            obj.push_str(&format!("f {}/1 {}/2 {}/3 {}/4\n", b, b + 1, b + 2, b + 3));
        }
        std::fs::write(d.join("t.obj"), obj).unwrap();
        std::fs::write(d.join("m.mtl"), "newmtl e\nKd 0 0 0\nKe 1 1 1\nmap_Ke e.png\n").unwrap();
        Case {
            entry: "t.obj",
            prints: vec!["emissive triangles: 2000".into()],
            ..load("2000 triangles each mapping a 256² emissive texture", false)
        }
    }));
    cases.push(Box::new(|d: &Path| {
        // 20 000 triangles (a 100 × 100 grid of quads) on a 1×1 texture repeated 1000 times
        // across the grid, through vt (OBJ) and through map_Ke -s.
        write_png(d, "one.png", 1, 1, &[[250, 40, 40, 255]]);
        let mut obj = String::from("mtllib m.mtl\nusemtl e\n");
        for j in 0..=100 {
            for i in 0..=100 {
                obj.push_str(&format!("v {i} {j} 0\nvt {} {}\n", i as f32 * 10.0, j as f32 * 10.0));
            }
        }
        for j in 0..100 {
            for i in 0..100 {
                let a = j * 101 + i + 1;
                obj.push_str(&format!("f {a}/{a} {0}/{0} {1}/{1} {2}/{2}\n", a + 1, a + 102, a + 101));
            }
        }
        std::fs::write(d.join("t.obj"), obj).unwrap();
        std::fs::write(
            d.join("m.mtl"),
            "newmtl e\nKd 0 0 0\nKe 1 1 1\nmap_Ke -s 1 1 t.png\n".replace("t.png", "one.png"),
        )
        .unwrap();
        Case {
            entry: "t.obj",
            prints: vec!["emissive triangles: 20000".into()],
            ..load("20 000 triangles on a 1×1 texture repeated 1000×", false)
        }
    }));
    cases.push(Box::new(|d: &Path| {
        // A masked emitter of 20 000 triangles: a 256² alpha-checkered texture over the grid.
        let texels: Vec<[u8; 4]> = (0..256 * 256).map(|i| [255, 255, 255, if (i % 256 / 8 + i / 256 / 8) % 2 == 0 { 255 } else { 0 }]).collect();
        write_png(d, "mask.png", 256, 256, &texels);
        let mut positions = Vec::new();
        let mut uvs = Vec::new();
        for j in 0..=100 {
            for i in 0..=100 {
                positions.extend([i as f32 / 100.0, j as f32 / 100.0, 0.0]);
                uvs.extend([i as f32 / 100.0, j as f32 / 100.0]);
            }
        }
        let mut indices: Vec<u32> = Vec::new();
        for j in 0..100u32 {
            for i in 0..100u32 {
                let a = j * 101 + i;
                indices.extend([a, a + 1, a + 102, a, a + 102, a + 101]);
            }
        }
        let mut bin: Vec<u8> = positions.iter().flat_map(|f: &f32| f.to_le_bytes()).collect();
        let uv_at = bin.len();
        bin.extend(uvs.iter().flat_map(|f: &f32| f.to_le_bytes()));
        let index_at = bin.len();
        bin.extend(indices.iter().flat_map(|i| i.to_le_bytes()));
        std::fs::write(d.join("m.bin"), &bin).unwrap();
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
        std::fs::write(d.join("m.gltf"), g.to_string()).unwrap();
        Case { entry: "m.gltf", prints: vec!["emissive triangles: 20000".into()], ..load("a masked emitter of 20 000 triangles", false) }
    }));
    cases
}

#[test]
fn texture_and_material_inputs_are_refused_past_their_limits_and_load_within_them() {
    let root = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    let mut rendered = 0;
    for (k, write) in corpus().iter().enumerate() {
        let dir = root.path().join(format!("case{k}"));
        std::fs::create_dir(&dir).unwrap();
        let case = write(&dir);
        let out = run_limited(&dir, &["info", case.entry]);
        let mut problems = Vec::new();
        if out.stderr.contains("panicked") || out.stderr.contains("neelab bug") {
            problems.push("a panic (printed or caught)".to_string());
        }
        match &case.refused {
            Some((file, expect)) => {
                if out.code != Some(1) {
                    problems.push(format!("exit code {:?} (want 1: refused)", out.code));
                }
                if !out.stderr.contains(file.as_str()) {
                    problems.push(format!("message does not name {file}"));
                }
                for want in expect {
                    if !out.stderr.contains(want.as_str()) {
                        problems.push(format!("message lacks {want:?}"));
                    }
                }
            }
            None => {
                if out.code != Some(0) {
                    problems.push(format!("exit code {:?} (want 0: loads)", out.code));
                }
                for want in &case.prints {
                    if !out.stdout.contains(want.as_str()) {
                        problems.push(format!("info lacks {want:?}"));
                    }
                }
                if case.render && out.code == Some(0) {
                    // (Not under the address-space limit: the Vulkan driver reserves more.)
                    let r = std::process::Command::new(env!("CARGO_BIN_EXE_neelab"))
                        .current_dir(&dir)
                        .args(["render", case.entry, "-o", "r.exr", "--spp", "2", "--width", "8", "--height", "8"])
                        .args(["--stats-json", "s.json", "-q"])
                        .output()
                        .expect("run neelab render");
                    let stats = std::fs::read_to_string(dir.join("s.json")).unwrap_or_default();
                    if !r.status.success() || !stats.contains("\"nonfinite_samples\": 0") {
                        problems.push(format!(
                            "render: {}, stats {stats}, stderr {}",
                            r.status,
                            String::from_utf8_lossy(&r.stderr).trim()
                        ));
                    }
                    rendered += 1;
                }
            }
        }
        if !problems.is_empty() {
            let stdout: Vec<&str> =
                out.stdout.lines().filter(|l| l.starts_with("textures") || l.starts_with("emissive")).collect();
            failures.push(format!(
                "{}: {}\n    stderr: {}\n    stdout: {}",
                case.name,
                problems.join("; "),
                out.stderr.trim(),
                stdout.join(" / ")
            ));
        }
    }
    assert!(failures.is_empty(), "{} cases mishandled:\n  {}", failures.len(), failures.join("\n  "));
    assert_eq!(rendered, 7, "the valid neighbours that render");
}
