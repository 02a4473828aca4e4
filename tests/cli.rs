//! The command line: bad input gives a clear error naming the file, a non-zero exit, no panic
//! and no output file; good input writes what it promises.
mod common;

use common::write;
use std::path::Path;
use std::process::{Command, Output};

fn neelab(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_neelab")).current_dir(dir).args(args).output().expect("run neelab")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Renders `scene` (relative to `dir`) to out.exr and expects failure naming `names`.
fn expect_failure(dir: &Path, scene: &str, names: &[&str]) {
    let o = neelab(dir, &["render", scene, "-o", "out.exr", "--spp", "1", "--width", "8", "--height", "8", "-q"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{scene}: exit code; stderr: {err}");
    assert!(!err.contains("panicked"), "{scene}: panic: {err}");
    for n in names {
        assert!(err.contains(n), "{scene}: error should mention '{n}': {err}");
    }
    assert!(!dir.join("out.exr").exists(), "{scene}: no output on failure");
    let leftovers: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "temp files left: {leftovers:?}");
}

const TRIANGLE_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";

/// `--invocation-reorder` runs where the device offers VK_NV_ray_tracing_invocation_reorder;
/// elsewhere (lavapipe) it is refused before anything renders: exit 1, the extension named, no
/// output file.
#[test]
fn invocation_reorder_runs_or_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/cornell/cornell.toml");
    let args = ["render", scene.to_str().unwrap(), "-o", "out.exr", "--spp", "1", "--width", "8", "--height", "8"];
    let o = neelab(dir.path(), &[&args[..], &["-q", "--backend", "pipeline", "--invocation-reorder"]].concat());
    let err = stderr(&o);
    assert!(!err.contains("panicked"), "panic: {err}");
    if o.status.success() {
        assert!(dir.path().join("out.exr").exists(), "the device offers it: the image is written");
    } else {
        assert_eq!(o.status.code(), Some(1), "stderr: {err}");
        assert!(err.contains("VK_NV_ray_tracing_invocation_reorder"), "the error names the extension: {err}");
        assert!(!dir.path().join("out.exr").exists(), "no output on failure");
    }
}

#[test]
fn missing_scene_file() {
    let dir = tempfile::tempdir().unwrap();
    expect_failure(dir.path(), "nope.toml", &["nope.toml", "not found"]);
    expect_failure(dir.path(), "nope.obj", &["nope.obj"]);
}

#[test]
fn malformed_toml_names_the_line() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "bad.toml", "[camera]\nfrom = [0, 0, 1]\nto = [0, 0\n");
    expect_failure(dir.path(), "bad.toml", &["bad.toml", "line 3"]);
}

#[test]
fn unknown_toml_key_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "t.obj", TRIANGLE_OBJ);
    write(dir.path(), "typo.toml", "[render]\nsamples = 4\n[[mesh]]\npath = \"t.obj\"\n");
    expect_failure(dir.path(), "typo.toml", &["typo.toml", "samples"]);
    write(
        dir.path(),
        "light.toml",
        "[[light]]\ntype = \"point\"\nposition = [0, 1, 0]\nintensity = [1, 1, 1]\nradius = 2\n",
    );
    expect_failure(dir.path(), "light.toml", &["light.toml", "radius"]);
}

#[test]
fn missing_mesh_and_mtl_files() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "m.toml", "[[mesh]]\npath = \"absent.obj\"\n");
    expect_failure(dir.path(), "m.toml", &["absent.obj", "not found"]);
    write(dir.path(), "withlib.obj", &format!("mtllib gone.mtl\nusemtl x\n{TRIANGLE_OBJ}"));
    expect_failure(dir.path(), "withlib.obj", &["gone.mtl"]);
}

#[test]
fn nan_and_malformed_obj_name_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "nan.obj", "v 0 0 0\nv NaN 0 0\nv 0 1 0\nf 1 2 3\n");
    expect_failure(dir.path(), "nan.obj", &["nan.obj", "line 2", "non-finite"]);
    write(dir.path(), "inf.obj", "v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n");
    expect_failure(dir.path(), "inf.obj", &["inf.obj", "line 3"]);
    write(dir.path(), "range.obj", "v 0 0 0\nv 1 0 0\nf 1 2 3\n");
    expect_failure(dir.path(), "range.obj", &["range.obj", "line 3", "out of range"]);
    write(dir.path(), "garbage.obj", "v 0 0 x\n");
    expect_failure(dir.path(), "garbage.obj", &["garbage.obj", "line 1", "malformed"]);
}

#[test]
fn malformed_gltf_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "bad.gltf", "{ \"asset\": { \"version\": \"2.0\" }, \"meshes\": [ ");
    expect_failure(dir.path(), "bad.gltf", &["bad.gltf", "glTF"]);
    write(dir.path(), "bad.glb", "not a glb at all");
    expect_failure(dir.path(), "bad.glb", &["bad.glb"]);
}

#[test]
fn nan_in_gltf_positions_names_the_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let positions: [f32; 9] = [0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, 0.0, 1.0, 0.0];
    let bytes: Vec<u8> = positions.iter().flat_map(|f| f.to_le_bytes()).collect();
    std::fs::write(dir.path().join("tri.bin"), &bytes).unwrap();
    let gltf = r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
      "meshes":[{"name":"broken","primitives":[{"attributes":{"POSITION":0}}]}],
      "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}],
      "bufferViews":[{"buffer":0,"byteLength":36}],"buffers":[{"uri":"tri.bin","byteLength":36}]}"#;
    write(dir.path(), "nan.gltf", gltf);
    expect_failure(dir.path(), "nan.gltf", &["nan.gltf", "broken", "not finite"]);
}

#[test]
fn missing_or_malformed_environment_exr() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "e1.toml", "[environment]\npath = \"sky.exr\"\n");
    expect_failure(dir.path(), "e1.toml", &["sky.exr", "not found"]);
    write(dir.path(), "junk.exr", "this is not an EXR file");
    write(dir.path(), "e2.toml", "[environment]\npath = \"junk.exr\"\n");
    expect_failure(dir.path(), "e2.toml", &["junk.exr", "EXR"]);
    exr::prelude::write_rgb_file(dir.path().join("nan.exr"), 2, 1, |x, _| {
        if x == 1 {
            (f32::NAN, 0.0, 0.0)
        } else {
            (1.0, 1.0, 1.0)
        }
    })
    .unwrap();
    write(dir.path(), "e3.toml", "[environment]\npath = \"nan.exr\"\n");
    expect_failure(dir.path(), "e3.toml", &["nan.exr", "texel (1, 0)", "not finite"]);
}

#[test]
fn unsupported_extension_and_bad_values() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "scene.fbx", "whatever");
    expect_failure(dir.path(), "scene.fbx", &["scene.fbx", "unsupported"]);
    write(dir.path(), "cam.toml", "[camera]\nfrom = [0, 0, 1]\nto = [0, 0, 1]\nvfov = 40\n");
    expect_failure(dir.path(), "cam.toml", &["cam.toml", "camera"]);
    write(dir.path(), "vfov.toml", "[camera]\nfrom = [0, 0, 1]\nto = [0, 0, 0]\nvfov = 200\n");
    expect_failure(dir.path(), "vfov.toml", &["vfov.toml", "vfov"]);
}

#[test]
fn degenerate_triangles_are_dropped_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "deg.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\nf 1 1 3\n");
    let o = neelab(dir.path(), &["info", "deg.obj"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("triangles: 1\n"), "{out}");
    assert!(out.contains("dropped degenerate triangles: 2"), "{out}");
    let o = neelab(dir.path(), &["render", "deg.obj", "--spp", "2", "--width", "8", "--height", "8", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("non-finite samples: 0"));
    assert!(dir.path().join("deg.exr").exists(), "default output name is <scene>.exr");
}

#[test]
fn render_writes_exr_png_and_stats() {
    let dir = tempfile::tempdir().unwrap();
    let o = neelab(
        dir.path(),
        &[
            "render",
            "--spp",
            "2",
            "--width",
            "16",
            "--height",
            "12",
            "-o",
            "c.exr",
            "--png",
            "c.png",
            "--stats-json",
            "s.json",
            "-q",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let img = neelab::output::read_exr(&dir.path().join("c.exr")).unwrap();
    assert_eq!((img.width, img.height), (16, 12));
    assert!(dir.path().join("c.png").exists());
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("s.json")).unwrap()).unwrap();
    for key in ["device", "setup_seconds", "render_seconds", "spp", "samples_per_second", "rays_per_second"] {
        assert!(stats.get(key).is_some(), "stats lack {key}: {stats}");
    }
    assert_eq!(stats["spp"], 2);
    assert!(stats["rays_per_second"].as_f64().unwrap() > 0.0);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.lines().last().unwrap().contains("samples/s"), "summary line: {stdout}");
}

#[test]
fn no_ray_tracing_device_exits_2_with_help() {
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_neelab"))
        .current_dir(dir.path())
        .args(["render", "--spp", "1", "--width", "4", "--height", "4"])
        .env("VK_ICD_FILENAMES", "/nonexistent/icd.json")
        .env("VK_DRIVER_FILES", "/nonexistent/icd.json")
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("mesa-vulkan-drivers") && err.contains("bookworm-backports"), "{err}");
    assert!(!dir.path().join("cornell.exr").exists());
    let o = neelab(dir.path(), &["render", "--device", "no-such-gpu", "--spp", "1", "--width", "4", "--height", "4"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no-such-gpu"));
}

#[test]
fn more_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    // A glTF whose buffer file is missing.
    let gltf = r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
      "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],
      "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}],
      "bufferViews":[{"buffer":0,"byteLength":36}],"buffers":[{"uri":"gone.bin","byteLength":36}]}"#;
    write(dir.path(), "nobuf.gltf", gltf);
    expect_failure(dir.path(), "nobuf.gltf", &["nobuf.gltf"]);
    // A TOML value of the wrong type names the key's line.
    write(dir.path(), "type.toml", "[render]\nwidth = 64\nspp = \"many\"\n");
    expect_failure(dir.path(), "type.toml", &["type.toml", "line 3"]);
    // Environment with both a map and a colour.
    write(dir.path(), "both.toml", "[environment]\npath = \"a.exr\"\ncolor = [1, 1, 1]\n");
    expect_failure(dir.path(), "both.toml", &["both.toml", "exclude"]);
    // A spot light with its cone angles the wrong way round.
    write(dir.path(), "spot.toml", "[[light]]\ntype = \"spot\"\nposition = [0, 1, 0]\ndirection = [0, -1, 0]\nintensity = [1, 1, 1]\ninner_angle = 30\nouter_angle = 10\n");
    expect_failure(dir.path(), "spot.toml", &["spot.toml", "inner_angle"]);
}

#[test]
fn bad_settings_and_outputs_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let o = neelab(dir.path(), &["render", "--spp", "0", "-q"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("spp"), "{}", stderr(&o));
    let o =
        neelab(dir.path(), &["render", "--spp", "1", "--width", "8", "--height", "8", "-o", "no/such/dir/x.exr", "-q"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("no/such/dir"), "{}", stderr(&o));
    assert!(!dir.path().join("no").exists());
    let o = neelab(dir.path(), &["render", "--integrator", "magic"]);
    assert_eq!(o.status.code(), Some(2), "clap usage errors exit 2");
}

#[test]
fn info_reports_lights_by_type_and_features() {
    let dir = tempfile::tempdir().unwrap();
    let scene = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/punctual/punctual.toml");
    let o = neelab(dir.path(), &["info", scene.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    for line in [
        "lights: point 1, spot 1, directional 1",
        "NEE light list: 3 (point 1, spot 1, directional 1)",
        "FEATURE_SPOT_LIGHTS",
    ] {
        assert!(out.contains(line), "missing '{line}' in:\n{out}");
    }
}

/// `info` prints the numeric extremes, and warns where a limit is crossed: a lamp 2 above a
/// ground of ±1e9 made of two triangles (whose surface f32 places only to ±656 at its middle),
/// a light lying in that ground, a light of 1e38 (beyond the variance's 2^64) — and none of
/// this for the default box.
#[test]
fn info_reports_numeric_extremes_and_warns_past_the_limits() {
    let dir = tempfile::tempdir().unwrap();
    let default = neelab(dir.path(), &["info"]);
    let out = String::from_utf8_lossy(&default.stdout);
    assert!(out.contains("numeric extremes: extent 3.464e0"), "{out}");
    assert!(out.contains("largest triangle: edge 2.828e0, hit error bound (ray offset) at its centroid"), "{out}");
    assert!(!out.contains("warning:"), "the default box crosses no limit:\n{out}");
    write(dir.path(), "g.mtl", "newmtl a\nKd 0.5 0.5 0.5\n");
    write(
        dir.path(),
        "g.obj",
        "mtllib g.mtl\nusemtl a\nv -1e9 0 -1e9\nv 1e9 0 -1e9\nv 1e9 0 1e9\nv -1e9 0 1e9\nf 1 4 3 2\n",
    );
    write(
        dir.path(),
        "g.toml",
        "[camera]\nfrom = [0.7, 1, -0.4]\nto = [0.7, 0, -0.4]\nup = [0, 0, -1]\nvfov = 10\n[[mesh]]\npath = \"g.obj\"\n\
         [[light]]\ntype = \"point\"\nposition = [1, 2, 3]\nintensity = [1e38, 1e38, 1e38]\n\
         [[light]]\ntype = \"point\"\nposition = [1e8, 0, 5e8]\nintensity = [1, 1, 1]\n",
    );
    let o = neelab(dir.path(), &["info", "g.toml"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    for line in [
        "largest triangle: edge 2.828e9, hit error bound (ray offset) at its centroid 6.557e2",
        "light power: largest 1.257e39, smallest 1.257e1",
        "warning: point light 0 (and 1 more) is",
        "whose surface f32 places only to ±6.557e2 near its middle",
        "warning: a light's emission reaches 1.000e38, beyond 1.845e19",
        "warning: light powers span 1.257e39 to 1.257e1",
        "warning: 2 point/spot light(s) lie in a surface",
    ] {
        assert!(out.contains(line), "missing '{line}' in:\n{out}");
    }
}

#[test]
fn aovs_command_lists_every_layer() {
    let dir = tempfile::tempdir().unwrap();
    let o = neelab(dir.path(), &["aovs"]);
    assert!(o.status.success());
    let out = String::from_utf8_lossy(&o.stdout);
    for aov in neelab::render::Aov::ALL {
        assert!(out.lines().any(|l| l.starts_with(aov.name())), "{} missing", aov.name());
    }
}

/// `neelab` alone renders the default scene where no display is named (and would open the
/// inspector where one is); the inspector refuses bad keys and a missing display clearly.
#[test]
fn no_arguments_without_a_display_renders_and_view_errors_are_clear() {
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_neelab"))
            .current_dir(dir.path())
            .args(args)
            .env_remove("DISPLAY")
            .env_remove("WAYLAND_DISPLAY")
            .output()
            .expect("run neelab")
    };
    let o = run(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.path().join("cornell.exr").is_file());
    let o = run(&["view", "--frames", "1"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("display"), "{}", stderr(&o));
    for (args, needle) in [
        (vec!["view", "--set", "integrater=mis"], "integrater"),
        (vec!["view", "--set", "view=bogus"], "bogus"),
        (vec!["view", "--set", "b.camera_from=1,2,3"], "camera"),
        (vec!["view", "--screenshot", "x.png"], "--frames"),
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
    std::fs::write(dir.path().join("v.toml"), "view = \"nee\"\n").unwrap();
    let o = run(&["render", "--settings", "v.toml", "-q"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("v.toml") && stderr(&o).contains("view"), "{}", stderr(&o));
}
