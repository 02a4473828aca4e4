//! `neelab bench SCENE…` (issue 23, docs/benchmarks.md, "neelab bench") on scenes the suite has
//! never seen, made here by hand: an OBJ with its MTL, a glTF, an OBJ of many small lights.
//! Within a `--budget` the run writes the report, the JSON and a plot per scene, picks its
//! reference's estimator by a pilot, writes the winner as a settings file that `neelab render`
//! reads; a merged reference is taken and a reference of the wrong kind refused.
mod common;

use common::*;
use neelab::scene::ObjWriter;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs neelab in `dir`; a bench's reference cache (`--cache`) is inside `dir`, so each test
/// renders its own references and leaves nothing in the user's cache.
fn neelab(dir: &Path, args: &[&str]) -> Output {
    let mut args: Vec<&str> = args.to_vec();
    if args[0] == "bench" {
        args.extend(["--cache", "cache"]);
    }
    Command::new(env!("CARGO_BIN_EXE_neelab")).current_dir(dir).args(&args).output().expect("run neelab")
}

fn ok(o: Output) -> String {
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "neelab failed:\n{text}");
    text
}

/// A room as a bare OBJ + MTL: floor, back wall, a box, a small emitter under the ceiling.
fn room_obj(dir: &Path) -> PathBuf {
    let mut obj = ObjWriter::default();
    obj.object("floor", "white");
    obj.quad([[-2.0, 0.0, -2.0], [2.0, 0.0, -2.0], [2.0, 0.0, 2.0], [-2.0, 0.0, 2.0]], [0.0, 1.0, 0.0]);
    obj.object("wall", "red");
    obj.quad([[-2.0, 0.0, -2.0], [2.0, 0.0, -2.0], [2.0, 3.0, -2.0], [-2.0, 3.0, -2.0]], [0.0, 0.0, 1.0]);
    obj.object("box", "white");
    obj.rotated_box(0.4, -0.5, [0.8, 1.0, 0.8], 20.0);
    obj.object("lamp", "lamp");
    obj.quad([[-0.3, 2.5, -0.3], [0.3, 2.5, -0.3], [0.3, 2.5, 0.3], [-0.3, 2.5, 0.3]], [0.0, -1.0, 0.0]);
    write(dir, "room.obj", &obj.finish("", "room.mtl"));
    write(
        dir,
        "room.mtl",
        "newmtl white\nKd 0.7 0.7 0.7\nnewmtl red\nKd 0.6 0.1 0.1\nnewmtl lamp\nKd 0 0 0\nKe 20 18 15\n",
    );
    dir.join("room.obj")
}

/// 64 small emissive triangles over a floor, their radiance over two decades (four MTL
/// materials), as a bare OBJ.
fn lights_obj(dir: &Path) -> PathBuf {
    let mut obj = ObjWriter::default();
    obj.object("floor", "floor");
    obj.quad([[-4.0, 0.0, -4.0], [4.0, 0.0, -4.0], [4.0, 0.0, 4.0], [-4.0, 0.0, 4.0]], [0.0, 1.0, 0.0]);
    for i in 0..64 {
        let (x, z) = ((i % 8) as f64 - 3.5, (i / 8) as f64 - 3.5);
        obj.object(&format!("l{i}"), &format!("e{}", i % 4));
        let h = 1.0 + 0.1 * (i % 3) as f64;
        obj.triangle([[x - 0.05, h, z - 0.05], [x + 0.05, h, z - 0.05], [x, h, z + 0.05]]);
    }
    let mut mtl = String::from("newmtl floor\nKd 0.5 0.5 0.5\n");
    for k in 0..4 {
        let e = 10f64.powf(k as f64 * 2.0 / 3.0) * 5.0;
        mtl += &format!("newmtl e{k}\nKd 0 0 0\nKe {e} {e} {e}\n");
    }
    write(dir, "lights.mtl", &mtl);
    write(dir, "lights.obj", &obj.finish("", "lights.mtl"));
    dir.join("lights.obj")
}

/// A glTF (GLB): a floor quad lit by a tilted emissive quad above it (its front face, the
/// one that emits, turned down), seen by the file's camera from above and in front.
fn lamp_glb(dir: &Path) -> PathBuf {
    let floor: [[f32; 3]; 4] = [[-2.0, 0.0, -2.0], [2.0, 0.0, -2.0], [2.0, 0.0, 2.0], [-2.0, 0.0, 2.0]];
    let lamp: [[f32; 3]; 4] = [[-0.4, 1.6, -0.2], [-0.4, 1.4, 0.4], [0.4, 1.4, 0.4], [0.4, 1.6, -0.2]];
    let indices: [u16; 6] = [0, 2, 1, 0, 3, 2];
    let mut bin = Vec::new();
    for q in [floor, lamp] {
        bin.extend(q.iter().flatten().flat_map(|f| f.to_le_bytes()));
    }
    bin.extend(indices.iter().flat_map(|i| i.to_le_bytes()));
    let accessor = |view: usize, q: &[[f32; 3]; 4]| {
        let min = (0..3).map(|c| q.iter().map(|p| p[c]).fold(f32::INFINITY, f32::min)).collect::<Vec<_>>();
        let max = (0..3).map(|c| q.iter().map(|p| p[c]).fold(f32::NEG_INFINITY, f32::max)).collect::<Vec<_>>();
        json!({"bufferView": view, "componentType": 5126, "count": 4, "type": "VEC3", "min": min, "max": max})
    };
    let gltf = json!({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 1, 2]}],
        // The camera looks down its node's −z: 3 m up and 5 m in front, pitched 30° down.
        "nodes": [{"mesh": 0}, {"mesh": 1},
                  {"camera": 0, "translation": [0, 3, 5], "rotation": [-0.258_819, 0, 0, 0.965_926]}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.01}}],
        "materials": [
            {"pbrMetallicRoughness": {"baseColorFactor": [0.6, 0.6, 0.6, 1], "metallicFactor": 0, "roughnessFactor": 1}},
            {"emissiveFactor": [1, 1, 1], "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 12}},
             "pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1], "metallicFactor": 0}}
        ],
        "extensionsUsed": ["KHR_materials_emissive_strength"],
        "meshes": [
            {"primitives": [{"attributes": {"POSITION": 0}, "indices": 2, "material": 0}]},
            {"primitives": [{"attributes": {"POSITION": 1}, "indices": 2, "material": 1}]}
        ],
        "accessors": [accessor(0, &floor), accessor(1, &lamp),
                      {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 48},
            {"buffer": 0, "byteOffset": 96, "byteLength": 12}
        ],
        "buffers": [{"byteLength": bin.len()}]
    });
    std::fs::write(dir.join("lamp.glb"), glb(&gltf, &bin)).unwrap();
    dir.join("lamp.glb")
}

fn report(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
}

const CONFIGS: &str = "mis · power · area · power,mis · tree";
const BUDGET: f64 = 36.0;

/// Three unseen scenes within one budget: the report, a plot per scene, the pilot, the
/// budget's accounting, and the winner's settings file read back by `neelab render`.
#[test]
fn bench_of_unseen_scenes_within_a_budget() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scenes = [room_obj(d), lights_obj(d), lamp_glb(d)];
    let names: Vec<&str> = scenes.iter().map(|p| p.file_name().unwrap().to_str().unwrap()).collect();
    let budget = BUDGET.to_string();
    let mut args = vec!["bench"];
    args.extend(&names);
    args.extend([
        "--budget",
        &budget,
        "--size",
        "24",
        "--configs",
        CONFIGS,
        "--write-settings",
        "best.toml",
        "--out",
        "out",
    ]);
    let text = ok(neelab(d, &args));
    let json = report(&d.join("out"));
    let scenes_json = json["scenes"].as_object().unwrap();
    assert_eq!(scenes_json.len(), 3, "{text}");
    for (name, s) in scenes_json {
        assert!(d.join("out").join(format!("{name}.png")).is_file(), "{name}.png");
        let runs = s["runs"].as_array().unwrap();
        // bsdf, mis · power (independent, Sobol and split into N=4 light samples), mis · tree.
        assert_eq!(runs.len(), 5, "{name}: {:?}", runs.iter().map(|r| &r["config"]["label"]).collect::<Vec<_>>());
        for run in runs {
            let spp: Vec<u64> = run["series"].as_array().unwrap().iter().map(|p| p["spp"].as_u64().unwrap()).collect();
            assert!(spp.len() >= 4 && spp[..4] == [1, 2, 4, 8], "{name}: {spp:?}");
        }
        let pilot = &s["reference"]["pilot"]["candidates"];
        assert_eq!(pilot.as_array().unwrap().len(), 2, "{name}: the pilot tried both triangle samplings");
        assert!(s["reference"]["spp"].as_u64().unwrap() >= 16, "{name}");
        assert!(s["budget_seconds"].as_f64().unwrap() > 0.0);
        assert!(s["winner"].as_str().unwrap().contains("wins"), "{name}: {}", s["winner"]);
    }
    // The budget bounds the run: its shares adapt to the machine's speed, and what can run
    // over is the floor of 8 spp per render and one renderer's setup (a few seconds here).
    let seconds = json["seconds"].as_f64().unwrap();
    assert!(seconds <= BUDGET * 1.25 + 10.0, "{seconds} s for a budget of {BUDGET} s");
    let md = std::fs::read_to_string(d.join("out/report.md")).unwrap();
    assert_eq!(md.matches(" s for this scene: compiling its ").count(), 3, "each scene's budget accounted:\n{md}");
    let splitting = " NEE splitting: **mis · power · area · power · N=4** is ";
    assert_eq!(md.matches(splitting).count(), 3, "each scene's splitting against its N = 1 twin:\n{md}");
    // The winner, as a settings file `neelab render` reads.
    let winner = json["winner"]["label"].as_str().expect("a winner over the three scenes");
    let settings = std::fs::read_to_string(d.join("best.toml")).unwrap();
    assert!(settings.contains(winner) && settings.contains("integrator = "), "{settings}");
    ok(neelab(
        d,
        &["render", names[0], "--settings", "best.toml", "--spp", "1", "--width", "8", "--height", "8", "-q"],
    ));
}

/// `--reference`: a merge of sample ranges rendered at the bench's size with independent
/// samples is taken (the report says so); one rendered with Sobol is refused, naming why.
#[test]
fn bench_takes_a_merged_reference_and_refuses_a_wrong_one() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let room = room_obj(d);
    let room = room.file_name().unwrap().to_str().unwrap();
    for (sampler, file) in [("independent", "ref.exr"), ("sobol", "sobol.exr")] {
        for k in 0..2 {
            let shard = format!("{k}/2");
            let out = format!("{sampler}-{k}.exr");
            ok(neelab(
                d,
                &[
                    "render",
                    room,
                    "--width",
                    "24",
                    "--height",
                    "24",
                    "--spp",
                    "64",
                    "--sampler",
                    sampler,
                    "--light-sampler",
                    "tree",
                ]
                .into_iter()
                .chain(["--shard", &shard, "-o", &out, "-q"])
                .collect::<Vec<_>>(),
            ));
        }
        ok(neelab(d, &["merge", &format!("{sampler}-0.exr"), &format!("{sampler}-1.exr"), "-o", file]));
    }
    let common = ["--size", "24", "--max-spp", "8", "--configs", "mis · tree"];
    let args: Vec<&str> = ["bench", room, "--reference", "ref.exr", "--out", "out"].into_iter().chain(common).collect();
    ok(neelab(d, &args));
    let json = report(&d.join("out"));
    let reference = &json["scenes"]["room"]["reference"];
    assert!(reference["file"].as_str().unwrap().ends_with("ref.exr"), "{reference}");
    assert_eq!(reference["samples"], "0..64");
    let args: Vec<&str> =
        ["bench", room, "--reference", "sobol.exr", "--out", "out2"].into_iter().chain(common).collect();
    let o = neelab(d, &args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("sobol.exr") && err.contains("independent"), "{err}");
}
