//! Sample ranges and `neelab merge` (issue 27, docs/cluster.md): a render split into ranges
//! (`first_sample`, `--samples A..B`, `--shard K/N`) and merged equals the one-process render
//! of the same samples to float rounding — every integrator, both samplers, every AOV, ReSTIR
//! with chain-aligned shards, the error estimate — and the merge refuses inputs that are not
//! ranges of one render, naming the file and the field.
mod common;

use common::*;
use neelab::lights::LightSamplerKind;
use neelab::output::merge;
use neelab::output::ranges::{range_channels, range_header};
use neelab::render::aov::{Aov, Normalization};
use neelab::render::{Integrator, RenderSettings, Renderer, RestirMode};
use neelab::sampling::sobol::SamplerKind;
use neelab::scene::Scene;
use neelab::shaders::ShaderSources;
use std::path::{Path, PathBuf};

const SIZE: u32 = 16;

/// A finished render with the channels its range EXR would carry (whole renders too: they are
/// the range 0..spp).
struct RangeRender {
    channels: Vec<(String, Vec<f32>)>,
    header: Vec<(String, String)>,
    error_estimate: Option<f64>,
}

fn render_range(scene: &Scene, settings: &RenderSettings, first: u32, end: u32) -> RangeRender {
    let device = device();
    let s = RenderSettings { first_sample: first, spp: end - first, ..settings.clone() };
    let mut renderer = Renderer::new(&device, scene, s, ShaderSources::default()).unwrap();
    while !renderer.is_complete() {
        renderer.render_pass().unwrap();
    }
    assert_eq!(device.validation_error_count(), 0, "validation: {:?}", device.validation().map(|v| v.messages()));
    RangeRender {
        channels: range_channels(&renderer).unwrap(),
        header: range_header(scene, &renderer, &device.info.name),
        error_estimate: renderer.error_estimate().unwrap().map(|e| e.rel_mse),
    }
}

fn write_range(dir: &Path, name: &str, r: &RangeRender) -> PathBuf {
    let path = dir.join(name);
    let write = neelab::output::exr_channels_writer(SIZE, SIZE, r.channels.clone(), r.header.clone());
    write(&path).unwrap();
    path
}

fn settings(integrator: Integrator, sampler: SamplerKind) -> RenderSettings {
    let mut aovs: Vec<Aov> = Aov::ALL.iter().copied().filter(|a| !a.name().starts_with("restir")).collect();
    aovs.sort();
    RenderSettings {
        width: SIZE,
        height: SIZE,
        integrator,
        sampler,
        seed: 7,
        max_bounces: 4,
        samples_per_pass: Some(3),
        aovs,
        ..RenderSettings::default()
    }
}

/// Compares every channel of `merged` with the one-process render `whole`: counts and
/// first-hit layers bit for bit, means to `mean_tolerance`, the variance to Welford's rounding
/// (relative to mean² + variance: its error comes from the running mean's), the MIS audit's
/// maximum exactly.
fn assert_same(label: &str, merged: &merge::Merged, whole: &RangeRender, spp: u32) {
    let tol = mean_tolerance(spp as f64);
    let find = |chs: &[(String, Vec<f32>)], n: &str| chs.iter().find(|(c, _)| c == n).map(|(_, v)| v.clone());
    let names: Vec<&String> = whole.channels.iter().map(|(n, _)| n).collect();
    let merged_names: Vec<&String> = merged.channels.iter().map(|(n, _)| n).collect();
    let (mut a, mut b) = (names.clone(), merged_names.clone());
    a.sort();
    b.sort();
    assert_eq!(a, b, "{label}: the merge has other channels than the one-process render");
    let mean_of = |p: usize, c: &str| find(&whole.channels, c).map_or(0.0, |v| v[p] as f64);
    let mut worst = (0.0f64, String::new());
    for (name, expected) in &whole.channels {
        let got = find(&merged.channels, name).unwrap();
        let (layer, suffix) = name.rsplit_once('.').unwrap_or(("", name));
        let aov = Aov::parse(layer);
        let exact = matches!(layer, "spp" | "nan_inf")
            || suffix == "N"
            || (layer == "mis_audit" && suffix == "G")
            || aov.map(Aov::normalization) == Some(Normalization::FirstSample)
            || (layer == "half0" && suffix == "A");
        for (p, (&e, &g)) in expected.iter().zip(&got).enumerate() {
            if exact {
                assert_eq!(e.to_bits(), g.to_bits(), "{label}: {name} pixel {p}: {g} merged, {e} in one render");
                continue;
            }
            let scale = if layer == "variance" {
                let m = mean_of(p, suffix);
                m * m + e as f64
            } else {
                (e as f64).abs().max(g as f64)
            };
            let allowed = if layer == "variance" { 8.0 * tol * scale } else { tol * scale };
            let diff = (e as f64 - g as f64).abs();
            if scale > 0.0 && diff / scale > worst.0 {
                worst = (diff / scale, name.clone());
            }
            assert!(
                diff <= allowed + f32::MIN_POSITIVE as f64,
                "{label}: {name} pixel {p}: {g} merged, {e} in one render (allowed {allowed:.3e})"
            );
        }
    }
    println!("{label}: worst relative difference {:.2e} ({}), tolerance {tol:.2e}", worst.0, worst.1);
}

/// Renders `ranges` (contiguous, from 0) apart, merges their EXRs, and compares with the one
/// render of all their samples.
fn check_ranges(label: &str, scene: &Scene, s: &RenderSettings, ranges: &[(u32, u32)]) -> merge::Merged {
    let dir = tempfile::tempdir().unwrap();
    let total = ranges.last().unwrap().1;
    let whole = render_range(scene, s, 0, total);
    // Out of order on purpose: a merge does not depend on the order of its inputs.
    let paths: Vec<PathBuf> = ranges
        .iter()
        .rev()
        .map(|&(a, b)| write_range(dir.path(), &format!("{a}-{b}.exr"), &render_range(scene, s, a, b)))
        .collect();
    let merged = merge::merge(&paths).unwrap();
    assert!(merged.missing.is_empty());
    assert_eq!(merged.ranges, vec![(0, total)]);
    assert_same(label, &merged, &whole, total);
    if let Some(whole_estimate) = whole.error_estimate {
        let merged_estimate = merge::estimated_rel_mse(&merged).expect("half0 layers merged");
        let rel = (merged_estimate - whole_estimate).abs() / whole_estimate;
        assert!(rel < 1e-4, "{label}: merged error estimate {merged_estimate:e}, one render's {whole_estimate:e}");
    }
    merged
}

#[test]
fn merged_ranges_equal_one_render_for_every_integrator_and_sampler() {
    let scene = suite_scene("cornell");
    // Uneven ranges, one a single sample, the first not a multiple of the pass size.
    let ranges = [(0, 4), (4, 5), (5, 11)];
    for integrator in Integrator::ALL {
        for sampler in [SamplerKind::Independent, SamplerKind::Sobol] {
            let s = settings(integrator, sampler);
            check_ranges(&format!("{} · {sampler:?}", integrator.name()), &scene, &s, &ranges);
        }
    }
}

#[test]
fn merged_ranges_carry_the_error_estimate() {
    let scene = suite_scene("cornell");
    for sampler in [SamplerKind::Independent, SamplerKind::Sobol] {
        let s = RenderSettings { error_estimate: true, ..settings(Integrator::Mis, sampler) };
        check_ranges(&format!("mis · {sampler:?} · error estimate"), &scene, &s, &[(0, 5), (5, 16)]);
    }
}

/// ReSTIR's chains are per range: shards aligned to whole chains (`--shard` aligns them) are
/// the one render's chains, so the merge equals it; a range that starts inside a chain starts
/// a new one, and the merge is another (unbiased) estimate — not the same bits.
#[test]
fn restir_shards_of_whole_chains_equal_one_render() {
    let scene = suite_scene("cornell");
    for mode in [RestirMode::Unbiased, RestirMode::Biased] {
        let mut s = settings(Integrator::Mis, SamplerKind::Sobol);
        s.light_sampler = LightSamplerKind::Restir;
        s.restir.mode = mode;
        s.restir.chain = 4;
        s.aovs.extend([Aov::RestirW, Aov::RestirM]);
        s.aovs.sort();
        let shards: Vec<(u32, u32)> = (0..3).map(|k| neelab::cli::shard_range(k, 3, 12, s.restir.chain)).collect();
        assert_eq!(shards, vec![(0, 4), (4, 8), (8, 12)]);
        check_ranges(&format!("restir {mode:?}"), &scene, &s, &shards);
    }
}

#[test]
fn restir_range_inside_a_chain_starts_its_own() {
    let scene = suite_scene("cornell");
    let mut s = settings(Integrator::Mis, SamplerKind::Sobol);
    s.light_sampler = LightSamplerKind::Restir;
    s.restir.chain = 4;
    let whole = render_range(&scene, &s, 0, 8);
    let dir = tempfile::tempdir().unwrap();
    let paths =
        [(0, 2), (2, 8)].map(|(a, b)| write_range(dir.path(), &format!("{a}.exr"), &render_range(&scene, &s, a, b)));
    let merged = merge::merge(&paths).unwrap();
    let r = |chs: &[(String, Vec<f32>)]| chs.iter().find(|(c, _)| c == "R").unwrap().1.clone();
    assert_ne!(r(&merged.channels), r(&whole.channels), "a range inside a chain reproduced the chain it cut");
}

fn small(seed: u32) -> RenderSettings {
    RenderSettings {
        width: SIZE,
        height: SIZE,
        spp: 2,
        seed,
        aovs: vec![Aov::Spp, Aov::Variance],
        ..Default::default()
    }
}

fn message(result: Result<merge::Merged, neelab::output::OutputError>) -> String {
    match result {
        Ok(_) => panic!("the merge accepted inputs it must refuse"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn merge_refuses_inputs_of_other_renders_naming_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let scene = suite_scene("cornell");
    let base = write_range(dir.path(), "base.exr", &render_range(&scene, &small(1), 0, 2));
    let case = |name: &str, scene: &Scene, s: RenderSettings, a: u32, b: u32| {
        write_range(dir.path(), name, &render_range(scene, &s, a, b))
    };
    let other_seed = case("seed.exr", &scene, small(2), 2, 4);
    let e = message(merge::merge(&[base.clone(), other_seed]));
    assert!(e.contains("seed.exr") && e.contains(merge::SEED), "{e}");

    let other_settings = case("bounces.exr", &scene, RenderSettings { max_bounces: 2, ..small(1) }, 2, 4);
    let e = message(merge::merge(&[base.clone(), other_settings]));
    assert!(e.contains("bounces.exr") && e.contains(merge::SETTINGS), "{e}");

    let mut brighter = scene.clone();
    for m in &mut brighter.materials {
        m.emission *= 2.0;
    }
    let other_scene = case("scene.exr", &brighter, small(1), 2, 4);
    let e = message(merge::merge(&[base.clone(), other_scene]));
    assert!(e.contains("scene.exr") && e.contains(merge::SCENE_HASH), "{e}");

    let overlapping = case("overlap.exr", &scene, small(1), 1, 3);
    let e = message(merge::merge(&[base.clone(), overlapping]));
    assert!(e.contains("overlap.exr") && e.contains("overlap"), "{e}");

    let plain = dir.path().join("plain.exr");
    (neelab::output::exr_writer(&neelab::output::Image {
        width: SIZE,
        height: SIZE,
        pixels: vec![[0.5; 3]; (SIZE * SIZE) as usize],
    }))(&plain)
    .unwrap();
    let e = message(merge::merge(&[base.clone(), plain]));
    assert!(e.contains("plain.exr") && e.contains("not a range"), "{e}");

    let relabel = |name: &str, key: &str, value: &str| {
        let mut r = render_range(&scene, &small(1), 2, 4);
        r.header.iter_mut().filter(|(k, _)| k == key).for_each(|(_, v)| *v = value.to_string());
        write_range(dir.path(), name, &r)
    };
    let other_version = relabel("version.exr", merge::VERSION, "0.0.1");
    let e = message(merge::merge(&[base.clone(), other_version]));
    assert!(e.contains("version.exr") && e.contains(merge::VERSION), "{e}");
    // Another device: merged (both estimate the same image), and said.
    let other_device = relabel("device.exr", merge::DEVICE, "another GPU");
    let merged = merge::merge(&[base.clone(), other_device]).unwrap();
    assert_eq!(merged.devices.len(), 2);
    assert!(merged.header.iter().any(|(k, v)| k == merge::DEVICE && v.contains("another GPU")));

    // A gap is reported, not refused: the merge is a render of the samples it holds.
    let later = case("later.exr", &scene, small(1), 4, 6);
    let merged = merge::merge(&[base, later]).unwrap();
    assert_eq!(merged.missing, vec![(2, 4)]);
    assert_eq!(merged.ranges, vec![(0, 2), (4, 6)]);
    let header = merged.header.iter().find(|(k, _)| k == merge::SAMPLES).unwrap();
    assert_eq!(header.1, "0..2,4..6");
}

#[test]
fn the_content_hash_ignores_where_the_files_lie() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let scene_a = Scene::load(&closed_box_scene(a.path(), 0.5, 1.0)).unwrap();
    let scene_b = Scene::load(&closed_box_scene(b.path(), 0.5, 1.0)).unwrap();
    let scene_c = Scene::load(&closed_box_scene(b.path(), 0.5, 1.5)).unwrap();
    assert_eq!(scene_a.content_hash(), scene_b.content_hash());
    assert_ne!(scene_a.content_hash(), scene_c.content_hash());
}

#[test]
fn shards_cover_every_sample_once_in_whole_granules() {
    for total in [1u32, 7, 64, 1000, 4097] {
        for n in 1..=9 {
            for granule in [1u32, 4, 8] {
                let shards: Vec<(u32, u32)> = (0..n).map(|k| neelab::cli::shard_range(k, n, total, granule)).collect();
                assert_eq!(shards[0].0, 0);
                assert_eq!(shards.last().unwrap().1, total);
                for w in shards.windows(2) {
                    assert_eq!(w[0].1, w[1].0, "{total} in {n}: contiguous");
                }
                for &(a, b) in &shards[..shards.len() - 1] {
                    assert!(a % granule == 0 && b % granule == 0 && a <= b, "{total}/{n}/{granule}: {a}..{b}");
                }
                // As even as whole granules allow.
                let sizes: Vec<u32> = shards.iter().map(|(a, b)| b - a).collect();
                let (lo, hi) = (*sizes.iter().min().unwrap(), *sizes.iter().max().unwrap());
                if total >= n * granule {
                    assert!(hi - lo <= 2 * granule, "{total}/{n}/{granule}: {sizes:?}");
                }
            }
        }
    }
}

fn neelab(dir: &Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_neelab")).current_dir(dir).args(args).output().expect("run neelab")
}

fn ok(o: &std::process::Output) -> String {
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "neelab failed: {text}");
    text
}

/// The command line's path: `--shard K/N` renders, `neelab merge` of their EXRs, against
/// `neelab render` of all the samples; a missing shard is reported, a mismatched one refused
/// with a non-zero exit and no output.
#[test]
fn cli_shards_merge_into_the_one_process_render() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let common = ["--spp", "7", "--width", "12", "--height", "12", "-q"];
    let render_seed =
        |seed: &str, extra: &[&str]| ok(&neelab(d, &[&["render", "--seed", seed], &common[..], extra].concat()));
    let render = |extra: &[&str]| render_seed("3", extra);
    render(&["-o", "whole.exr", "--aov", "nee,albedo,spp,variance"]);
    for k in 0..3 {
        render(&["--shard", &format!("{k}/3"), "--aov", "nee,albedo", "-o", &format!("shard{k}.exr")]);
    }
    let text =
        ok(&neelab(d, &["merge", "shard0.exr", "shard1.exr", "shard2.exr", "-o", "merged.exr", "--png", "m.png"]));
    assert!(text.contains("samples 0..7"), "{text}");
    assert_exr_matches(
        &d.join("whole.exr"),
        &d.join("merged.exr"),
        &["R", "G", "B", "nee.R", "albedo.G", "spp.R", "variance.B"],
        7,
    );
    let (_, header) = neelab::output::read_exr_with_header(&d.join("merged.exr")).unwrap();
    let get = |k: &str| header.iter().find(|(h, _)| h == k).map(|(_, v)| v.clone()).unwrap_or_default();
    assert_eq!(get(merge::SAMPLES), "0..7");
    assert_eq!(get(merge::MERGED_FROM), "shard0.exr,shard1.exr,shard2.exr");
    assert!(d.join("m.png").exists());

    // A merge is a range itself: merged again with the last shard, it is the same render.
    ok(&neelab(d, &["merge", "shard0.exr", "shard1.exr", "-o", "m01.exr"]));
    ok(&neelab(d, &["merge", "shard2.exr", "m01.exr", "-o", "m012.exr"]));
    assert_exr_matches(
        &d.join("whole.exr"),
        &d.join("m012.exr"),
        &["R", "G", "B", "nee.R", "albedo.G", "spp.R", "variance.B"],
        7,
    );

    // A gap: a warning naming it, and the merge of what is there.
    let text = ok(&neelab(d, &["merge", "shard0.exr", "shard2.exr", "-o", "gap.exr"]));
    assert!(text.contains("warning: samples 2..4 are in none of the inputs"), "{text}");

    // Another seed: refused, nothing written.
    render_seed("4", &["--shard", "1/3", "--aov", "nee,albedo", "-o", "other.exr"]);
    let o = neelab(d, &["merge", "shard0.exr", "other.exr", "-o", "bad.exr"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("other.exr") && err.contains("neelab_seed"), "{err}");
    assert!(!d.join("bad.exr").exists());
    // The inspector's --reference: a merge of another scene is refused before a window opens.
    let glass = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/glass/glass.toml");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_neelab"))
        .current_dir(d)
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .args(["view", glass.to_str().unwrap(), "--reference", "merged.exr", "--frames", "1"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("merged.exr") && err.contains("a reference of another scene"), "{err}");
    // A range with --aov-png: refused before rendering.
    let o = neelab(d, &[&["render"], &common[..], &["--shard", "0/2", "--aov-png", "pngs"]].concat());
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--aov-png with a sample range"));
}

/// The header is plain OpenEXR string attributes: OpenEXR's own Python bindings read them
/// (`pip install OpenEXR`; see `common::external_tool`).
#[test]
fn openexr_python_bindings_read_the_header() {
    if !external_tool("python3 with OpenEXR", std::process::Command::new("python3").args(["-c", "import OpenEXR"])) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let scene = suite_scene("cornell");
    let r = render_range(&scene, &small(5), 3, 5);
    let path = write_range(dir.path(), "range.exr", &r);
    let script = r#"
import sys, OpenEXR
f = OpenEXR.InputFile(sys.argv[1])
h = f.header()
for k in sorted(h):
    if k.startswith("neelab_"):
        v = h[k]
        print(k + "=" + (v.decode() if isinstance(v, bytes) else str(v)).replace("\n", "|"))
"#;
    let o = std::process::Command::new("python3").args(["-c", script]).arg(&path).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let printed = String::from_utf8_lossy(&o.stdout);
    for (k, v) in &r.header {
        let line = format!("{k}={}", v.replace('\n', "|"));
        assert!(printed.lines().any(|l| l == line), "OpenEXR read no '{line}':\n{printed}");
    }
    assert!(printed.contains("neelab_samples=3..5"));
}
