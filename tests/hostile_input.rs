//! Hostile input (issue 13): a corpus of generated bad files of every kind the issue found —
//! inputs that made a parsing crate panic, hang, allocate without bound, accept a value out
//! of range or misread silently. Each goes through `neelab info` as a separate process under
//! an address-space limit (`ulimit -v`) and a time limit, and must be refused with exit code
//! 1, a message naming the file and the problem, and no panic.
mod common;

use common::{glb, run_limited};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// A hostile case: files to write, the file to load, the file the message must name and
/// fragments it must contain.
struct Case {
    name: &'static str,
    files: Vec<(String, Vec<u8>)>,
    links: Vec<(String, PathBuf)>,
    fifo: Option<String>,
    entry: String,
    names: String,
    expect: Vec<String>,
}

impl Case {
    fn new(name: &'static str, entry: &str, expect: &[&str]) -> Case {
        Case {
            name,
            files: Vec::new(),
            links: Vec::new(),
            fifo: None,
            entry: entry.into(),
            names: entry.into(),
            expect: expect.iter().map(|s| s.to_string()).collect(),
        }
    }
    fn file(mut self, name: &str, bytes: impl Into<Vec<u8>>) -> Case {
        self.files.push((name.into(), bytes.into()));
        self
    }
    fn link(mut self, name: &str, target: &str) -> Case {
        self.links.push((name.into(), target.into()));
        self
    }
    fn fifo(mut self, name: &str) -> Case {
        self.fifo = Some(name.into());
        self
    }
    fn naming(mut self, file: &str) -> Case {
        self.names = file.into();
        self
    }
}

const TRIANGLE_OBJ: &str = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n";

/// A one-triangle glTF (positions + u16 indices in `t.bin`) with a camera and a light, as a
/// JSON value to mutate; `bin` is the buffer.
fn triangle_gltf() -> (Value, Vec<u8>) {
    let mut bin = Vec::new();
    for v in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
        bin.extend(v.to_le_bytes());
    }
    for i in [0u16, 1, 2, 0] {
        bin.extend(i.to_le_bytes());
    }
    let gltf = json!({
        "asset": {"version": "2.0"},
        "buffers": [{"uri": "t.bin", "byteLength": bin.len()}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 6}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}
        ],
        "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1]}, "emissiveFactor": [1, 1, 1]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "material": 0}]}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.01}}],
        "nodes": [
            {"mesh": 0, "name": "tri"},
            {"camera": 0, "translation": [0, 0, 3], "name": "cam"}
        ],
        "scenes": [{"nodes": [0, 1]}],
        "scene": 0
    });
    (gltf, bin)
}

fn gltf_case(name: &'static str, expect: &[&str], mutate: impl FnOnce(&mut Value)) -> Case {
    let (mut gltf, bin) = triangle_gltf();
    mutate(&mut gltf);
    Case::new(name, "t.gltf", expect).file("t.gltf", gltf.to_string()).file("t.bin", bin)
}

/// A 4×4 uncompressed EXR whose header claims `w`×`h` pixels (its data window patched).
fn exr_claiming(dir: &Path, w: i32, h: i32) -> Vec<u8> {
    use exr::prelude::*;
    let p = dir.join("small.exr");
    let channels = SpecificChannels::rgb(|_: Vec2<usize>| (1.0f32, 1.0f32, 1.0f32));
    let layer = Layer::new((4, 4), LayerAttributes::default(), Encoding::UNCOMPRESSED, channels);
    Image::from_layer(layer).write().to_file(&p).unwrap();
    let mut bytes = std::fs::read(&p).unwrap();
    std::fs::remove_file(&p).unwrap();
    let key = b"dataWindow\0box2i\0";
    let at = bytes.windows(key.len()).position(|w| w == key).expect("dataWindow attribute") + key.len() + 4;
    bytes[at + 8..at + 12].copy_from_slice(&(w - 1).to_le_bytes());
    bytes[at + 12..at + 16].copy_from_slice(&(h - 1).to_le_bytes());
    bytes
}

fn env_toml(exr: &str) -> String {
    format!("[environment]\npath = \"{exr}\"\n")
}

fn corpus(dir: &Path) -> Vec<Case> {
    let mtl = |body: &str| format!("newmtl a\n{body}\n");
    let obj = |name: &'static str, body: &str, expect: &[&str]| {
        Case::new(name, "t.obj", expect).file("t.obj", body).file("m.mtl", mtl("Kd 0.5 0.5 0.5"))
    };
    let mtl_case = |name: &'static str, body: &str, expect: &[&str]| {
        Case::new(name, "t.obj", expect).file("t.obj", TRIANGLE_OBJ).file("m.mtl", mtl(body)).naming("m.mtl")
    };
    let toml = |name: &'static str, body: &str, expect: &[&str]| {
        Case::new(name, "s.toml", expect).file("s.toml", body).file("t.obj", TRIANGLE_OBJ).file("m.mtl", mtl("Kd 1"))
    };
    let (gltf_json, bin) = triangle_gltf();
    let mut cases = vec![
        // Panics in the parsing crates.
        mtl_case("mtl colour of two numbers", "Kd 0.5 0.5", &["line 2: Kd needs 1 or 3 numbers, found 2"]),
        mtl_case("mtl colour without numbers", "Ks", &["line 2: Ks needs 1 or 3 numbers, found 0"]),
        // Textures and their attributes.
        gltf_case("TEXCOORD_0 of VEC3", &["TEXCOORD_0 (accessor 0)", "Vec2"], |g| {
            g["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = json!(0);
        }),
        gltf_case("texture image that is /dev/zero", &["texture", "not a regular file"], |g| {
            g["images"] = json!([{"uri": "/dev/zero"}]);
            g["textures"] = json!([{"source": 0}]);
            g["materials"][0]["emissiveTexture"] = json!({"index": 0});
        }),
        gltf_case("texture image that is not an image", &["t.bin", "not a PNG or JPEG"], |g| {
            g["images"] = json!([{"uri": "t.bin"}]);
            g["textures"] = json!([{"source": 0}]);
            g["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0});
        }),
        gltf_case("texture index out of range", &["t.gltf"], |g| {
            g["materials"][0]["emissiveTexture"] = json!({"index": 5});
        }),
        gltf_case("alphaCutoff of -1", &["alphaCutoff must be finite and >= 0"], |g| {
            g["materials"][0]["alphaMode"] = json!("MASK");
            g["materials"][0]["alphaCutoff"] = json!(-1.0);
        }),
        gltf_case("ior below 1", &["ior must be finite and >= 1"], |g| {
            g["materials"][0]["extensions"] = json!({"KHR_materials_ior": {"ior": 0.5}});
        }),
        gltf_case("indices of FLOAT", &["indices (accessor 1)", "U8, U16 or U32"], |g| {
            g["accessors"][1]["componentType"] = json!(5126)
        }),
        gltf_case("indices of SHORT", &["indices (accessor 1)", "U8, U16 or U32"], |g| {
            g["accessors"][1]["componentType"] = json!(5122)
        }),
        gltf_case(
            "POSITION accessor past the list",
            &["attribute POSITION refers to accessor 7 (the file has 2)"],
            |g| g["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(7),
        ),
        gltf_case("byteStride 4 on VEC3 float", &["byteStride 4", "12 bytes"], |g| {
            g["bufferViews"][0]["byteStride"] = json!(4)
        }),
        // Hangs and unbounded memory.
        gltf_case("node its own child", &["node #0 'tri' is its own child"], |g| {
            g["nodes"][0]["children"] = json!([0])
        }),
        gltf_case("cycle through a mesh node", &["cycle", "#0 'tri'", "#2"], |g| {
            g["nodes"][0]["children"] = json!([2]);
            g["nodes"].as_array_mut().unwrap().push(json!({"children": [0]}));
            g["scenes"][0]["nodes"] = json!([1]);
        }),
        gltf_case("24 nodes each listing the next twice", &["is listed twice by"], |g| {
            let mut nodes: Vec<Value> = (0..24).map(|i| json!({"mesh": 0, "children": [i + 1, i + 1]})).collect();
            nodes.push(json!({"mesh": 0}));
            g["nodes"] = Value::Array(nodes);
            g["scenes"][0]["nodes"] = json!([0]);
        }),
        gltf_case("node with two parents", &["has two parents"], |g| {
            g["nodes"] = json!([{"mesh": 0}, {"children": [0]}, {"children": [0]}]);
            g["scenes"][0]["nodes"] = json!([1, 2]);
        }),
        gltf_case("scene root that is also a child", &["root node #0", "also a child of node #1"], |g| {
            g["nodes"][1]["children"] = json!([0]);
        }),
        Case::new("EXR header claiming 65536²", "s.toml", &["claims 65536×65536 pixels"])
            .file("s.toml", env_toml("big.exr"))
            .file("big.exr", exr_claiming(dir, 65536, 65536))
            .naming("big.exr"),
        Case::new("EXR header claiming more than its bytes", "s.toml", &["uncompressed pixels", "but the file has"])
            .file("s.toml", env_toml("big.exr"))
            .file("big.exr", exr_claiming(dir, 4096, 4096))
            .naming("big.exr"),
        Case::new("OBJ that is /dev/zero", "t.obj", &["not a regular file"]).link("t.obj", "/dev/zero"),
        Case::new("MTL that is /dev/zero", "t.obj", &["MTL material library: is not a regular file"])
            .file("t.obj", TRIANGLE_OBJ)
            .link("m.mtl", "/dev/zero")
            .naming("m.mtl"),
        Case::new("scene file that is /dev/zero", "s.toml", &["TOML scene: is not a regular file"])
            .link("s.toml", "/dev/zero"),
        Case::new("glTF buffer that is /dev/zero", "t.gltf", &["glTF buffer 0", "not a regular file"])
            .file("t.gltf", gltf_json.to_string())
            .link("t.bin", "/dev/zero")
            .naming("t.bin"),
        Case::new("EXR that is /dev/zero", "s.toml", &["not a regular file"])
            .file("s.toml", env_toml("z.exr"))
            .link("z.exr", "/dev/zero")
            .naming("z.exr"),
        Case::new("FIFO as scene", "s.toml", &["not a regular file"]).fifo("s.toml"),
        Case::new("FIFO as mesh", "s.toml", &["not a regular file", "referenced by"])
            .file("s.toml", "[[mesh]]\npath = \"t.obj\"\n")
            .fifo("t.obj")
            .naming("t.obj"),
        // Values not validated.
        mtl_case("MTL Kd nan", "Kd nan 0 0", &["line 2: Kd must be in [0, 1], got nan"]),
        mtl_case("MTL Ke inf", "Ke inf 1 1", &["line 2: Ke must be finite and >= 0, got inf"]),
        mtl_case("MTL Kd above 1", "Kd 2 0 0", &["line 2: Kd must be in [0, 1]"]),
        toml(
            "environment colour × scale overflows",
            "[environment]\ncolor = [3e38, 3e38, 3e38]\nscale = 10\n",
            &["overflows f32"],
        ),
        toml("environment scale 0", "[environment]\ncolor = [1, 1, 1]\nscale = 0\n", &["scale must be finite and > 0"]),
        gltf_case("baseColorFactor 1e39", &["baseColorFactor must be in [0, 1], got inf"], |g| {
            g["materials"][0]["pbrMetallicRoughness"]["baseColorFactor"] = json!([1e39, 0.5, 0.5, 1])
        }),
        gltf_case("negative baseColorFactor", &["baseColorFactor must be in [0, 1], got -0.5"], |g| {
            g["materials"][0]["pbrMetallicRoughness"]["baseColorFactor"] = json!([-0.5, 0.5, 0.5, 1])
        }),
        gltf_case("metallicFactor -3", &["metallicFactor must be in [0, 1], got -3"], |g| {
            g["materials"][0]["pbrMetallicRoughness"]["metallicFactor"] = json!(-3)
        }),
        gltf_case("emissiveFactor 1e39", &["emissiveFactor must be in [0, 1], got inf"], |g| {
            g["materials"][0]["emissiveFactor"] = json!([1e39, 1, 1])
        }),
        gltf_case("yfov 0", &["camera 0: yfov must be in (0, π)"], |g| {
            g["cameras"][0]["perspective"]["yfov"] = json!(0)
        }),
        gltf_case("yfov above π", &["camera 0: yfov must be in (0, π)"], |g| {
            g["cameras"][0]["perspective"]["yfov"] = json!(3.5)
        }),
        gltf_case("zero-scale camera node", &["camera on node #1 'cam'", "cannot form a view"], |g| {
            g["nodes"][1]["scale"] = json!([0, 0, 0])
        }),
        gltf_case("light intensity 1e39", &["intensity must be finite and >= 0"], |g| {
            g["extensionsUsed"] = json!(["KHR_lights_punctual"]);
            g["extensions"] = json!({"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 1e39}]}});
            g["nodes"][1]["extensions"] = json!({"KHR_lights_punctual": {"light": 0}});
        }),
        // Silent misreads.
        gltf_case(
            "index accessor past its bufferView",
            &["accessor 1: 4 elements need 8 bytes of bufferView 1 which has 6"],
            |g| g["accessors"][1]["count"] = json!(4),
        ),
        toml(
            "camera vector of four",
            "[camera]\nfrom = [0, 0, 5, 9]\nto = [0, 0, 0]\nvfov = 40\n",
            &["line 2", "expected an array of 3 numbers, found 4"],
        ),
        toml(
            "light vector of two",
            "[[light]]\ntype = \"point\"\nposition = [0, 1]\nintensity = [1, 1, 1]\n",
            &["expected an array of 3 numbers, found 2"],
        ),
        obj(
            "OBJ face index -2^63",
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -9223372036854775808 2 3\n",
            &["line 4", "out of range"],
        ),
        // Messages.
        obj("OBJ short vertex", "v 0 0 0\nv 1 0\n", &["line 2: vertex position needs"]),
        gltf_case(
            "POSITION in range but unreadable",
            &["accessor 0: 3 elements need 36 bytes of bufferView 0 which has 30"],
            |g| g["bufferViews"][0]["byteLength"] = json!(30),
        ),
        Case::new("missing glTF buffer file", "t.gltf", &["buffer 0: file", "gone.bin not found"]).file("t.gltf", {
            let mut g = gltf_json.clone();
            g["buffers"][0]["uri"] = json!("gone.bin");
            g.to_string()
        }),
        Case::new(
            "buffer shorter than byteLength",
            "t.gltf",
            &["buffer 0: byteLength is 44 but its data has 10 bytes"],
        )
        .file("t.gltf", gltf_json.to_string())
        .file("t.bin", vec![0u8; 10]),
        Case::new("GLB chunk past the end", "t.glb", &["GLB: chunk at byte 12 claims"]).file("t.glb", {
            let mut b = glb(&gltf_json, &bin);
            b[12..16].copy_from_slice(&100_000u32.to_le_bytes());
            b
        }),
        Case::new("GLB header longer than the file", "t.glb", &["GLB: the header claims 99999 bytes"]).file("t.glb", {
            let mut b = glb(&gltf_json, &bin);
            b[8..12].copy_from_slice(&99_999u32.to_le_bytes());
            b
        }),
        Case::new("error in a referenced OBJ names the TOML", "s.toml", &["line 1", "referenced by", "s.toml mesh[0]"])
            .file("s.toml", "[[mesh]]\npath = \"t.obj\"\n")
            .file("t.obj", "v 0 0 nan\n")
            .naming("t.obj"),
    ];
    // Nesting deep enough to overflow a recursive parser's stack.
    cases.push(
        Case::new("TOML nested 100k deep", "s.toml", &["recursion"])
            .file("s.toml", format!("a = {}{}\n", "[".repeat(100_000), "]".repeat(100_000))),
    );
    // (Unknown extensions are kept as JSON values, which serde_json reads only to its
    // recursion limit: a clean error, not a stack overflow.)
    cases.push(Case::new("glTF nested 100k deep", "t.gltf", &["recursion limit"]).file(
        "t.gltf",
        format!(
            "{{\"asset\":{{\"version\":\"2.0\"}},\"extensions\":{{\"X\":{}{}}}}}",
            "[".repeat(100_000),
            "]".repeat(100_000)
        ),
    ));
    // The GLB version of the index case: the BIN chunk is buffer 0.
    let mut g = gltf_json.clone();
    g["buffers"][0] = json!({"byteLength": bin.len()});
    g["accessors"][1]["componentType"] = json!(5126);
    cases.push(Case::new("GLB indices of FLOAT", "t.glb", &["U8, U16 or U32"]).file("t.glb", glb(&g, &bin)));
    cases
}

#[test]
fn every_hostile_input_is_refused_with_a_message_naming_the_file() {
    let root = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for (k, case) in corpus(root.path()).into_iter().enumerate() {
        let dir = root.path().join(format!("case{k}"));
        std::fs::create_dir(&dir).unwrap();
        for (name, bytes) in &case.files {
            std::fs::write(dir.join(name), bytes).unwrap();
        }
        for (name, target) in &case.links {
            std::os::unix::fs::symlink(target, dir.join(name)).unwrap();
        }
        if let Some(name) = &case.fifo {
            let ok = Command::new("mkfifo").arg(dir.join(name)).status().map(|s| s.success()).unwrap_or(false);
            assert!(ok, "mkfifo");
        }
        let out = run_limited(&dir, &["info", &case.entry]);
        let mut problems = Vec::new();
        if out.code != Some(1) {
            problems.push(format!("exit code {:?} (want 1)", out.code));
        }
        if out.stderr.contains("panicked") {
            problems.push("panicked".into());
        }
        if !out.stderr.contains(&case.names) {
            problems.push(format!("message does not name {}", case.names));
        }
        for want in &case.expect {
            if !out.stderr.contains(want.as_str()) {
                problems.push(format!("message lacks {want:?}"));
            }
        }
        if !problems.is_empty() {
            failures.push(format!(
                "{}: {}\n    stderr: {}\n    stdout: {}",
                case.name,
                problems.join("; "),
                out.stderr.trim(),
                out.stdout.trim()
            ));
        }
    }
    assert!(failures.is_empty(), "{} hostile inputs mishandled:\n  {}", failures.len(), failures.join("\n  "));
}

/// The accepted forms the checks must not refuse: `Kd 0.5` is grey (the MTL format allows one
/// number), the baseline glTF and GLB load, and so does a data-URI buffer.
#[test]
fn well_formed_neighbours_of_the_corpus_still_load() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("t.obj"), TRIANGLE_OBJ).unwrap();
    std::fs::write(d.join("m.mtl"), "newmtl a\nKd 0.5\nKe 1\n").unwrap();
    let out = run_limited(d, &["info", "t.obj"]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    assert!(out.stdout.contains("base [0.5, 0.5, 0.5] emission [1.0, 1.0, 1.0]"), "{}", out.stdout);

    let (g, bin) = triangle_gltf();
    std::fs::write(d.join("t.gltf"), g.to_string()).unwrap();
    std::fs::write(d.join("t.bin"), &bin).unwrap();
    let out = run_limited(d, &["info", "t.gltf"]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    assert!(out.stdout.contains("triangles: 1"), "{}", out.stdout);

    let mut glb_json = g.clone();
    glb_json["buffers"][0] = json!({"byteLength": bin.len()});
    std::fs::write(d.join("t.glb"), glb(&glb_json, &bin)).unwrap();
    let out = run_limited(d, &["info", "t.glb"]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);

    const B64: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut uri = String::from("data:application/octet-stream;base64,");
    for chunk in bin.chunks(3) {
        let n = chunk.iter().enumerate().fold(0u32, |a, (i, &b)| a | (b as u32) << (16 - 8 * i));
        for k in 0..chunk.len() + 1 {
            uri.push(B64[(n >> (18 - 6 * k) & 63) as usize] as char);
        }
    }
    let mut data_uri = g.clone();
    data_uri["buffers"][0]["uri"] = json!(uri);
    std::fs::write(d.join("u.gltf"), data_uri.to_string()).unwrap();
    let out = run_limited(d, &["info", "u.gltf"]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    assert!(out.stdout.contains("triangles: 1"), "{}", out.stdout);
}

/// A failed run leaves no output behind: `--png` naming a folder is refused before anything
/// is written, and so is an output named twice.
#[test]
fn a_failed_render_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("folder")).unwrap();
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes/cornell/cornell.toml");
    for args in [
        &["render", scene, "--width", "8", "--height", "8", "--spp", "1", "-o", "out.exr", "--png", "folder"][..],
        &[
            "render",
            scene,
            "--width",
            "8",
            "--height",
            "8",
            "--spp",
            "1",
            "-o",
            "out.exr",
            "--stats-json",
            "missing/s.json",
        ][..],
        &["render", scene, "--width", "8", "--height", "8", "--spp", "1", "-o", "out.exr", "--png", "out.exr"][..],
        // `-o` is OpenEXR: an EXR under a .png name is refused, naming --png.
        &["render", scene, "--width", "8", "--height", "8", "--spp", "1", "-o", "out.PNG"][..],
    ] {
        let out = run_limited(d, args);
        assert_eq!(out.code, Some(1), "{args:?}: {}", out.stderr);
        assert!(!out.stderr.contains("panicked"), "{}", out.stderr);
        if args.contains(&"out.PNG") {
            assert!(out.stderr.contains("OpenEXR") && out.stderr.contains("--png out.PNG"), "{}", out.stderr);
        }
        let left: Vec<_> = std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left, ["folder"], "{args:?} left files behind: {left:?}");
    }
}

/// `neelab info | head`: a reader that goes away ends the listing quietly (exit 0).
#[test]
fn info_into_a_closed_pipe_does_not_panic() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_neelab"))
        .arg("info")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}
